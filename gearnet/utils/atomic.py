"""Atomic file outputs: every gearnet writer fills a temporary file and commits it at the end.

The temporary file is ``<name>.tmp-<pid>`` in the target's own folder, so the final step is an
operation within one file system.  :func:`commit` is the one place where a finished output gets
its final name:

* without ``overwrite`` the final name is *created exclusively*: a hard link from the temporary
  file (``os.link`` fails if the name exists), or, on file systems without hard links, an
  ``O_CREAT | O_EXCL`` placeholder that is then replaced.  Of two writers started together for
  the same new output, exactly one wins; the other gets a ``FileExistsError`` naming the output,
  its result is discarded and the winner's file is left as it is.  (A check at the start alone
  is not enough: both writers pass it, and the later rename silently replaced the other's file.)
* with ``overwrite`` the temporary file replaces the target (``os.replace``, atomic on POSIX).

Before anything is written, :func:`check_output` refuses

* an output that is one of the inputs (same resolved path, or the same file through a link),
* an existing output unless ``overwrite`` is given (CLI ``--overwrite``),
* an output path that is a folder, or whose folder cannot be written.

On success the temporary file is committed; on any error (Ctrl-C and SIGTERM included, see
:mod:`gearnet.utils.interrupts`) it is removed and the old target, if any, is left as it was.

Space: :func:`check_free_space` refuses an output whose estimated size exceeds what the folder's
file system has free (or the process's file-size limit, ``ulimit -f``) before any work starts;
writers call it again before each large block, so a disk that fills up meanwhile gives one line
naming the output, not the writing library's failure.

Temporary files of processes that were killed outright (SIGKILL, power loss) cannot remove
themselves.  :func:`remove_stale_temporaries` deletes ``<name>.tmp-<pid>`` files whose process
no longer runs on this machine; every writer calls it before it starts, and reports what it
removed on the ``gearnet.io`` logger.  A file whose pid is alive (the writer may still be at
work) is left alone.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import pathlib
import re
import shutil
import sys
from collections.abc import Iterable, Iterator
from typing import IO

__all__ = [
    "temporary_path", "same_file", "check_output", "pid_running", "remove_stale_temporaries",
    "OutputExistsError", "commit", "OutOfSpaceError", "free_bytes", "check_free_space", "write_failure",
    "discard_h5", "atomic_path", "atomic_text", "output_stream", "save_figure", "write_text",
]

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
        raise FileExistsError(f"{what} {path} already exists; pass --overwrite to replace it")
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


class OutputExistsError(FileExistsError):
    """The final name of an output was taken by another writer while this one was writing."""


def commit(tmp: str | os.PathLike, path: str | os.PathLike, *, overwrite: bool = False,
           what: str = "output") -> pathlib.Path:
    """Give the finished ``tmp`` its final name ``path`` (see the module docstring).

    Without ``overwrite`` the name is created exclusively: if ``path`` exists by now (another
    writer finished first), ``tmp`` is removed and :class:`OutputExistsError` names ``path``.
    With ``overwrite`` ``tmp`` replaces ``path``.  On any failure ``tmp`` is removed and ``path``
    is left as it was.
    """
    tmp, path = pathlib.Path(tmp), pathlib.Path(path)
    try:
        if overwrite:
            os.replace(tmp, path)
        else:
            _create_exclusively(tmp, path)
    except FileExistsError as exc:
        tmp.unlink(missing_ok=True)
        kind = "a folder" if path.is_dir() else "a file"
        raise OutputExistsError(
            f"{what} {path} appeared while this process was writing it ({kind}, e.g. from another "
            f"writer that finished first); this result was discarded and the temporary file was "
            f"removed, {path} is unchanged; pass --overwrite (overwrite=True) to replace it"
        ) from exc
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(f"could not rename the finished output {tmp} to {path} ({exc.strerror or exc}); "
                      f"the temporary file was removed, {path} is unchanged") from exc
    return path


#: errors of os.link on file systems (or mounts) without hard links
_NO_HARD_LINKS = {errno.EPERM, errno.EXDEV, errno.EMLINK, errno.ENOSYS,
                  getattr(errno, "ENOTSUP", errno.EPERM), getattr(errno, "EOPNOTSUPP", errno.EPERM)}


def _create_exclusively(tmp: pathlib.Path, path: pathlib.Path) -> None:
    """``path`` becomes ``tmp``'s content, failing with FileExistsError if ``path`` exists."""
    try:
        os.link(tmp, path)  # atomic: fails with EEXIST if the name is taken
    except FileExistsError:
        raise
    except OSError as exc:
        if exc.errno not in _NO_HARD_LINKS:
            raise
        # no hard links here: reserve the name exclusively, then move the content onto it
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        os.close(fd)
        try:
            os.replace(tmp, path)
        except OSError:
            path.unlink(missing_ok=True)
            raise
        return
    tmp.unlink()


class OutOfSpaceError(OSError):
    """An output that does not fit the free space (or the file-size limit) of its folder."""


def free_bytes(path: str | os.PathLike) -> tuple[int, str]:
    """``(bytes, why)``: what may still be written at ``path``: the free space of the file system
    of its nearest existing folder, or the process's file-size limit (``ulimit -f``) if lower."""
    probe = pathlib.Path(path).parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    why = f"free on the file system of {probe}"
    try:
        import resource
    except ImportError:  # pragma: no cover - no resource module (Windows)
        return int(free), why
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if soft not in (resource.RLIM_INFINITY, -1) and soft < free:
        free, why = int(soft), "allowed per file by this process's file-size limit (ulimit -f)"
    return int(free), why


def _mb(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def check_free_space(path: str | os.PathLike, n_bytes: float, *, what: str = "output",
                     written: int = 0, detail: str = "") -> None:
    """Refuse to write about ``n_bytes`` more to ``path`` (of which ``written`` bytes are already
    on disk) when they do not fit (see :func:`free_bytes`); one line naming the output and
    ``detail`` (how the size was estimated)."""
    free, why = free_bytes(path)
    if "file-size limit" in why:
        free -= int(written)
    if n_bytes > free:
        more = " more" if written else ""
        raise OutOfSpaceError(
            f"{what} {path} needs about {_mb(n_bytes)}{more}{f' ({detail})' if detail else ''}, but only "
            f"{_mb(max(free, 0))} is {why}; nothing was written to it (free space, choose another "
            "folder, or write less)"
        )


def write_failure(what: str, exc: BaseException, progress: str) -> OSError:
    """One line for an output whose writing failed (a full disk, a file-size limit, an I/O error)
    after ``progress`` (e.g. "120 segments"); the caller has removed its temporary file."""
    code = getattr(exc, "errno", None)
    if code == errno.ENOSPC:
        why = "the disk is full"
    elif code == errno.EFBIG:
        why = "the file grew beyond the file-size limit of this process (ulimit -f)"
    else:
        why = " ".join(str(exc).split("(")[0].split()) or type(exc).__name__
    return OSError(f"{what}: writing failed after {progress} ({why}); nothing was written to it (an "
                   "existing file is unchanged) and the temporary file was removed")


def discard_h5(file, tmp: str | os.PathLike, handles=None) -> None:
    """Close an h5py file that is being thrown away, and delete it (``tmp``).

    HDF5 flushes its caches when a file is closed; into a full disk that fails in every object's
    finaliser (a hundred lines of tracebacks) and could crash the interpreter (exit 139).  The
    file's descriptor is therefore pointed at ``/dev/null`` first, so the close writes nowhere,
    and the finalisers' complaints about this discarded file are not printed.  ``handles``: open
    dataset handles of the file (a dict or list), released once the descriptor is redirected.
    """
    try:
        fd = file.id.get_vfd_handle()
        null = os.open(os.devnull, os.O_RDWR)
        try:
            os.dup2(null, fd)
        finally:
            os.close(null)
    except Exception:  # noqa: BLE001 - already closed, or a driver without a descriptor
        pass
    pathlib.Path(tmp).unlink(missing_ok=True)
    hook = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: None
    try:
        if handles is not None:
            handles.clear()
        file.close()
    except Exception:  # noqa: BLE001 - the file is discarded: its close errors do not matter
        pass
    finally:
        sys.unraisablehook = hook
        pathlib.Path(tmp).unlink(missing_ok=True)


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
    commit(tmp, path, overwrite=overwrite, what=what)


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
