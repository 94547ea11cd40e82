"""What ``train.py`` does when a run fails: one line for configuration errors, no empty run folders.

A configuration error (a bad value, a missing file: ``ValueError``, ``KeyError``, ``OSError``,
OmegaConf's and Hydra's instantiation errors) is printed as one line,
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

T = TypeVar("T")

#: what Hydra puts into a run folder before the task function starts
HYDRA_OWN = (".hydra",)
#: what shows that training started (kept for inspection)
TRAINING_OUTPUT = ("checkpoints", "tensorboard", "metrics.json")


def config_error_types() -> tuple[type[BaseException], ...]:
    from hydra.errors import InstantiationException
    from omegaconf.errors import OmegaConfBaseException

    return (ValueError, KeyError, OSError, OmegaConfBaseException, InstantiationException)


def only_hydra_files(folder: pathlib.Path) -> bool:
    """``folder`` holds nothing but what Hydra writes before the task function runs."""
    if not folder.is_dir():
        return True
    return all(p.name in HYDRA_OWN or (p.is_file() and p.suffix == ".log") for p in folder.iterdir())


def one_line(exc: BaseException) -> str:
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
                prog: str = "train.py") -> T:
    """Call ``task()``; on a configuration error clean up (see the module docstring) and exit 2."""
    folder = pathlib.Path(output_dir)
    fresh = only_hydra_files(folder)
    try:
        return task()
    except config_error_types() as exc:
        if fresh:
            remove_failed_run(folder, pathlib.Path(sweep_dir) if sweep_dir else None)
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        from gearnet.training.console import emit

        emit(f"{prog}: error: {one_line(exc)} (HYDRA_FULL_ERROR=1 shows the traceback)", err=True)
        raise SystemExit(2) from None
