"""Atomic file outputs: every gearnet writer fills a temporary file and renames it at the end.

The temporary file is ``<name>.tmp-<pid>`` in the target's own folder (so the final
:func:`os.replace` is a rename within one file system, atomic on POSIX).  Before anything is
written, :func:`check_output` refuses

* an output that is one of the inputs (same resolved path, or the same file through a link),
* an existing output unless ``overwrite`` is given (CLI ``--overwrite``),
* an output path that is a folder, or whose folder cannot be written.

On success the temporary file replaces the target; on any error (Ctrl-C and SIGTERM included,
see :mod:`gearnet.utils.interrupts`) it is removed and the old target, if any, is left as it was.

Temporary files of processes that were killed outright (SIGKILL, power loss) cannot remove
themselves.  :func:`remove_stale_temporaries` deletes ``<name>.tmp-<pid>`` files whose process
no longer runs on this machine; every writer calls it before it starts, and reports what it
removed on the ``gearnet.io`` logger.  A file whose pid is alive (the writer may still be at
work) is left alone.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pathlib
import re
from collections.abc import Iterable, Iterator
from typing import IO

log = logging.getLogger("gearnet.io")

TMP_SUFFIX = ".tmp-"


def temporary_path(path: str | os.PathLike, pid: int | None = None) -> pathlib.Path:
    """``<path>.tmp-<pid>``: the temporary file a writer fills before the final rename."""
    path = pathlib.Path(path)
    return path.with_name(f"{path.name}{TMP_SUFFIX}{os.getpid() if pid is None else int(pid)}")


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True if ``a`` and ``b`` name the same file (resolved paths, or one inode through links)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist
        return False


def check_output(
    path: str | os.PathLike,
    *,
    inputs: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
    what: str = "output",
) -> pathlib.Path:
    """Refuse an output that is an input, exists (without ``overwrite``), is a folder or is unwritable.

    ``what`` names the output in messages (e.g. ``"--out"``).  Returns the path.
    """
    path = pathlib.Path(path)
    for item in inputs:
        if same_file(path, item):
            raise ValueError(
                f"{what} {path} is also an input ({item}): writing it would destroy that input; "
                "choose another output file"
            )
    if path.is_dir():
        raise IsADirectoryError(f"{what} {path} is a folder: expected a file path")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{what} {path} already exists; pass --overwrite (overwrite=True) to replace it")
    probe = path.parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise PermissionError(f"{what} {path}: folder {probe} is not writable")
    return path


def pid_running(pid: int) -> bool:
    """Whether a process with this id runs on this machine (signal 0 probe)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def remove_stale_temporaries(path: str | os.PathLike) -> list[pathlib.Path]:
    """Delete ``<path>.tmp-<pid>`` files left by processes that no longer run; returns them."""
    path = pathlib.Path(path)
    folder = path.parent
    if not folder.is_dir():
        return []
    pattern = re.compile(re.escape(path.name + TMP_SUFFIX) + r"(\d+)")
    removed = []
    for candidate in folder.iterdir():
        m = pattern.fullmatch(candidate.name)
        if m is None:
            continue
        pid = int(m.group(1))
        if pid == os.getpid() or pid_running(pid):
            continue
        try:
            if candidate.is_dir():
                continue
            size = candidate.stat().st_size
            candidate.unlink()
        except OSError as exc:
            log.warning("could not remove %s, left by process %d which no longer runs: %s", candidate, pid, exc)
            continue
        log.warning("removed %s (%.1f MB), an unfinished output of process %d, which no longer runs",
                    candidate, size / 1e6, pid)
        removed.append(candidate)
    return removed


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> pathlib.Path:
    """Rename ``tmp`` onto ``path``; if that fails, remove ``tmp`` and raise a message naming both."""
    tmp, path = pathlib.Path(tmp), pathlib.Path(path)
    try:
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(f"could not rename the finished output {tmp} to {path} ({exc.strerror or exc}); "
                      f"the temporary file was removed, {path} is unchanged") from exc
    return path


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike,
    *,
    inputs: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
    what: str = "output",
) -> Iterator[pathlib.Path]:
    """Yield the temporary path to fill; rename it to ``path`` on success, delete it on error."""
    path = check_output(path, inputs=inputs, overwrite=overwrite, what=what)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    tmp = temporary_path(path)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if not tmp.exists():
        raise FileNotFoundError(f"the writer of {path} produced no file {tmp}")
    commit(tmp, path)


@contextlib.contextmanager
def atomic_text(
    path: str | os.PathLike,
    *,
    inputs: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
    what: str = "output",
    encoding: str = "utf-8",
    newline: str | None = None,
) -> Iterator[IO[str]]:
    """A text file handle on the temporary file; renamed to ``path`` when the block ends cleanly."""
    with atomic_path(path, inputs=inputs, overwrite=overwrite, what=what) as tmp, \
            open(tmp, "w", encoding=encoding, newline=newline) as fh:
        yield fh


@contextlib.contextmanager
def output_stream(
    path: str | os.PathLike | None,
    *,
    inputs: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
    what: str = "--out",
    default: IO[str] | None = None,
) -> Iterator[IO[str]]:
    """:func:`atomic_text` on ``path``, or ``default`` (e.g. ``sys.stdout``, left open) when None."""
    if path is None:
        yield default
        return
    with atomic_text(path, inputs=inputs, overwrite=overwrite, what=what) as fh:
        yield fh


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> pathlib.Path:
    """``fig.savefig`` through a temporary file (format from the suffix); replaces an existing figure."""
    path = pathlib.Path(path)
    fmt = savefig_kwargs.pop("format", None) or (path.suffix.lstrip(".").lower() or "png")
    with atomic_path(path, overwrite=True, what="figure") as tmp:
        fig.savefig(tmp, format=fmt, **savefig_kwargs)
    return path


def write_text(path: str | os.PathLike, text: str, *, overwrite: bool = True, encoding: str = "utf-8") -> pathlib.Path:
    """Write ``text`` through a temporary file in the target folder (see :func:`atomic_text`)."""
    with atomic_text(path, overwrite=overwrite, encoding=encoding) as fh:
        fh.write(text)
    return pathlib.Path(path)
