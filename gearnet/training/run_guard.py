"""What ``train.py`` does when a run fails: one line for configuration errors, no empty run folders.

A configuration error (a bad value, a missing file: ``ValueError``, ``KeyError``, ``OSError``,
and the types the caller adds: ``train.py`` adds OmegaConf's and Hydra's errors, which this
module does not import) is printed as one line,
``train.py: error: <message naming the key and what was expected>``, and the process exits with
status 2; Hydra's traceback appears only with ``HYDRA_FULL_ERROR=1``.  Any other exception is a
bug and keeps its traceback.

A run that fails before training leaves no run folder: the folder Hydra made for it is removed
when it held only Hydra's own files (``.hydra/``, ``*.log``) when the run began and no training
output (``checkpoints/``, ``tensorboard/``, ``metrics.json``) when it failed.  A folder the user
pointed the run at and that already held other files is never removed.  In a sweep the sweep
folder goes too when nothing but ``multirun.yaml`` is left in it.
"""

from __future__ import annotations

import os
import pathlib
import shutil
from collections.abc import Callable
from typing import TypeVar

__all__ = ["HYDRA_OWN", "TRAINING_OUTPUT", "CONFIG_ERRORS", "only_hydra_files", "one_line", "remove_failed_run",
           "run_guarded"]

T = TypeVar("T")

#: what Hydra puts into a run folder before the task function starts
HYDRA_OWN = (".hydra",)
#: what shows that training started (kept for inspection)
TRAINING_OUTPUT = ("checkpoints", "tensorboard", "metrics.json")


#: the exceptions that are configuration errors (the caller may add more)
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ValueError, KeyError, OSError)


def only_hydra_files(folder: pathlib.Path) -> bool:
    """``folder`` holds nothing but what Hydra writes before the task function runs."""
    if not folder.is_dir():
        return True
    return all(p.name in HYDRA_OWN or (p.is_file() and p.suffix == ".log") for p in folder.iterdir())


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (a KeyError's own text, not its repr).

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str
        Its message with every run of white space made one space (its type's name if empty).
    """
    text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
    return " ".join(str(text).split()) or type(exc).__name__


def remove_failed_run(folder: pathlib.Path, sweep_dir: pathlib.Path | None = None) -> bool:
    """Remove the folder of a run that failed before training; True when it was removed."""
    if not folder.is_dir() or any((folder / name).exists() for name in TRAINING_OUTPUT):
        return False
    shutil.rmtree(folder, ignore_errors=True)
    if sweep_dir is not None and sweep_dir.is_dir() and sweep_dir.resolve() != folder.resolve():
        left = [p.name for p in sweep_dir.iterdir()]
        if set(left) <= {"multirun.yaml"}:
            shutil.rmtree(sweep_dir, ignore_errors=True)
    return not folder.exists()


def run_guarded(task: Callable[[], T], output_dir: str | os.PathLike, sweep_dir: str | os.PathLike | None = None,
                prog: str = "train.py", errors: tuple[type[BaseException], ...] = CONFIG_ERRORS) -> T:
    """Call ``task()``; on a configuration error clean up (see the module docstring) and exit 2.

    Parameters
    ----------
    task : callable
        The run, without arguments.
    output_dir : str or os.PathLike
        The run folder Hydra made.
    sweep_dir : str, os.PathLike or None
        The sweep folder of a multirun.
    prog : str
        The program named in the message.
    errors : tuple of exception types
        What counts as a configuration error (:data:`CONFIG_ERRORS` and the caller's).

    Returns
    -------
    object
        What ``task`` returns.

    Raises
    ------
    SystemExit
        Status 2 after a configuration error (unless ``HYDRA_FULL_ERROR=1``, which re-raises it).
    """
    folder = pathlib.Path(output_dir)
    fresh = only_hydra_files(folder)
    try:
        return task()
    except errors as exc:
        if fresh:
            remove_failed_run(folder, pathlib.Path(sweep_dir) if sweep_dir else None)
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        from gearnet.training.console import emit

        emit(f"{prog}: error: {one_line(exc)} (HYDRA_FULL_ERROR=1 shows the traceback)", err=True)
        raise SystemExit(2) from None
