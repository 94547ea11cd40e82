"""The store step: the signal store an experiment trains on, made first where it is missing.

A simulated store named by ``data.path`` is generated when missing and never replaced by
something else silently: one made with other settings is refused where the path was derived
from the config (the file was about to be generated), and used as it is, with a warning, where
the user named it.  A SpectraQuest or PHM 2009 store is imported on first use.  Messages go to the
``gearnet.train`` logger; nothing here prints.
"""

from __future__ import annotations

import logging
import pathlib

from gearnet.store import SignalStore

from .settings import DataSettings

__all__ = ["open_store", "check_simulated_store", "simulate_command", "store_setting_differences"]

log = logging.getLogger("gearnet.train")

#: generator settings that do not change the signals (same seed => bit-identical for any n_jobs)
_NOT_SIGNAL_SETTINGS = ("n_jobs", "batch_runs")


def simulate_command(data: DataSettings) -> str:
    """The ``gearnet simulate`` command that makes ``data``'s store.

    Parameters
    ----------
    data : DataSettings

    Returns
    -------
    str
    """
    return f"gearnet simulate --out {data.path}" + "".join(f" {o}" for o in data.overrides)


def open_store(data: DataSettings) -> pathlib.Path:
    """The path of ``data``'s store, generating (``simulated``) or importing (``spectraquest``,
    ``phm2009``) it first when it is missing.

    Parameters
    ----------
    data : DataSettings

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileNotFoundError
        A missing store that is not to be made (``data.kind=store``, ``generate_if_missing=false``).
    ValueError
        A simulated store made with other settings (:func:`check_simulated_store`).
    """
    if data.kind == "simulated":
        path = pathlib.Path(str(data.path))
        if path.exists():
            check_simulated_store(data, path)
            return path
        command = simulate_command(data)
        if not data.generate_if_missing:
            raise FileNotFoundError(f"data.path {path} does not exist; generate it with:\n  {command}")
        from gearnet.physics.dataset.generator import generate_from_settings
        from gearnet.utils.interrupts import exit_on_termination

        log.info("data.path %s does not exist: generating the simulated dataset (same as `%s`)", path, command)
        with exit_on_termination():  # SIGTERM: the partial file is removed, workers stopped
            generate_from_settings(data.group, data.physics, data.seed, path, progress=True)
        return path
    if data.kind == "histories":
        path = pathlib.Path(str(data.path))
        if path.exists():
            return path
        if not data.generate_if_missing:
            raise FileNotFoundError(f"data.path {path} does not exist; generate it with:\n  {simulate_command(data)}")
        from gearnet.physics.life.generator import generate_histories
        from gearnet.utils.interrupts import exit_on_termination

        log.info("data.path %s does not exist: simulating the degradation histories (same as `%s`)", path,
                 simulate_command(data))
        with exit_on_termination():
            generate_histories(data.group, data.physics, data.seed, path, progress=True)
        return path
    if data.kind == "spectraquest":
        from gearnet.io.spectraquest import ensure_store

        return pathlib.Path(ensure_store(data.group))
    if data.kind == "phm2009":
        from gearnet.io import phm2009

        return pathlib.Path(phm2009.ensure_store(phm2009.PHM2009Settings.from_mapping(data.group)))
    path = pathlib.Path(str(data.path))
    if not path.exists():
        raise FileNotFoundError(f"data.path {path} does not exist (data.kind=store never generates)")
    return path


def check_simulated_store(data: DataSettings, path: pathlib.Path) -> None:
    """Refuse an existing simulated store made with other settings than ``data`` asks for.

    With ``data.path_named`` (the user named the file) it is used as it is, with a warning; its
    own settings are recorded in the run folder (``store_config.yaml``).  Refused only when the
    path was derived from the config, i.e. the file was about to be generated.

    Parameters
    ----------
    data : DataSettings
    path : pathlib.Path
        The existing store.

    Raises
    ------
    ValueError
        The store holds no generator settings, or other ones, and its path was not named.
    """
    named = data.path_named
    details = store_setting_differences(data.group, data.physics, data.seed, path)
    if details is None and named:
        return
    if details is None:
        raise ValueError(f"data.path {path} holds no generator settings (config_yaml); it was not "
                         "written by gearnet simulate: use data=store data.path=... to train on it as is")
    if not details:
        return
    if named:
        log.warning("data.path %s was generated with other settings than this run's config (%s); training on "
                    "it as it is (its settings: store_config.yaml in the run folder)", path, details)
        return
    raise ValueError(
        f"data.path {path} was generated with other settings than this run asks for ({details}); "
        f"choose another file (e.g. data.name=...), regenerate it with `gearnet simulate --overwrite "
        f"--out {path} ...`, or train on it as is with data=store data.path={path}"
    )


def store_setting_differences(data: dict, physics: dict, seed, path: pathlib.Path) -> str | None:
    """How the simulated store at ``path`` was made otherwise than ``(data, physics, seed)`` asks.

    Parameters
    ----------
    data, physics : dict
        Plain ``data`` and ``physics`` groups (:func:`gearnet.config.simulation_settings`).
    seed : int or None
        The dataset's seed.
    path : pathlib.Path
        The existing store.

    Returns
    -------
    str or None
        ``""`` where the settings that shape the signals agree; ``"key: file X, config Y; ..."``
        (at most six keys) where they do not; None where the store records no generator settings.
    """
    import yaml

    from gearnet.physics.dataset.generator import GeneratorConfig

    wanted = yaml.safe_load(yaml.safe_dump(GeneratorConfig.from_config(data, physics, seed).resolved()))
    attrs = SignalStore(path, verify=False).attrs  # attributes only; a reader verifies
    stored = (yaml.safe_load(attrs.get("config_yaml", "")) or {}).get("generator")
    if stored is None:
        return None
    differ = sorted(k for k in set(wanted) | set(stored)
                    if k not in _NOT_SIGNAL_SETTINGS and wanted.get(k) != stored.get(k))
    return "; ".join(f"{k}: file {stored.get(k)!r}, config {wanted.get(k)!r}" for k in differ[:6])
