"""Noise-free single runs that docs/physics.md quotes, one command each.

``gearnet twin probe speed`` -- the speed a run holds and how periodic it is:
for each drive (``physics.drive=speed_pi``, the default, and ``constant_torque``, the former
balanced torques), a 2 s healthy run on perfect gears (no runout, noise or jitter) at the default
1200 rpm and 11 N m: the mean pinion speed over successive half-seconds (from the simulated
tachometer), the stored speed, and the share of variance a synchronous average keeps at the
stored speed and with the tachometer pulses; then the same with the default speed and load
jitter on (one run, its own set speed and load).

``gearnet twin probe broken 0.1,0.2,...`` -- a tooth broken from the tip: broken
over healthy RMS, kurtosis and crest factor of one 0.5 s run each, noise-, jitter- and runout-free,
at the default operating point, per height-loss fraction.

``gearnet twin probe static-te [LOADS]`` -- what each class of ``data.classes`` does to the
loaded geometry: the largest change of the static transmission error against the healthy gear
(perfect gears, pinion tooth 0 faulty, 190 pinion angles per revolution) at the default load, at
the paper's 11 N m and at the design load (or at the comma-separated ``LOADS`` in N m), and the
band of the flank that carries load.  No dynamics: seconds, not minutes.

Extra Hydra overrides follow the subcommand's arguments (e.g. ``data.load_nm=50``).  The probes
compose nothing themselves: they name their runs as override lists and ask ``settings`` (the
command's composition: overrides -> plain ``(data, physics, seed)``) for the settings.
"""

from __future__ import annotations

import pathlib
import tempfile
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["Settings", "kept_share", "speed", "broken", "static_te", "RIG_LOAD_NM"]

#: the paper's rig load (N m of pinion torque), data=simulated_rig_load
RIG_LOAD_NM = 11.0

#: overrides -> the plain, resolved ``(data, physics, seed)`` of that composition
Settings = Callable[[Sequence[str]], tuple[dict[str, Any], dict[str, Any], Any]]

_QUIET = ["data.iso_grade=null", "data.units_per_class=1", "data.protocol=run", "data.noise_snr_db=null",
          "data.speed_jitter=0.0", "data.load_jitter=0.0", "data.n_jobs=1"]


def _simulate(settings: Settings, overrides: list[str], tmp: str, name: str):
    from gearnet.physics.dataset.generator import generate_from_settings
    from gearnet.store import SignalStore

    path = pathlib.Path(tmp) / f"{name}.h5"
    generate_from_settings(*settings(overrides), path, progress=False)
    return SignalStore(path)


def kept_share(x_angle: np.ndarray, samples_per_rev: int) -> float:
    """Share of the variance of an angle-domain signal that its synchronous average keeps."""
    rev = np.asarray(x_angle, dtype=np.float64).reshape(-1, samples_per_rev)
    return float(1.0 - (rev - rev.mean(0)).var() / rev.var())


def _shares(store, i: int, samples_per_rev: int = 2048) -> tuple[float, float]:
    import torch

    from gearnet.features.angle import resample_to_angle, revolutions_in_window
    from gearnet.features.tacho import (
        pulse_angle_positions,
        resample_at_positions,
        window_revolutions,
    )

    x = torch.from_numpy(store.read([i]).astype(np.float64))
    n = x.shape[-1]
    hz = float(store.meta("speed_rpm")[i]) / 60.0
    revs = revolutions_in_window(n, store.fs_hz, hz)
    stored = kept_share(resample_to_angle(x, store.fs_hz, hz, samples_per_rev, revs).numpy(), samples_per_rev)
    pulses = store.ragged("tacho_s", [i])[0]
    revs = window_revolutions(pulses, n, store.fs_hz)
    pos = torch.from_numpy(pulse_angle_positions(pulses, store.fs_hz, 1, samples_per_rev, revs))[None]
    tacho = kept_share(resample_at_positions(x, pos).numpy(), samples_per_rev)
    return stored, tacho


def speed(extra: Sequence[str], settings: Settings) -> str:
    """The table of the ``speed`` probe (module docstring).

    Parameters
    ----------
    extra : sequence of str
        Hydra overrides added to every run.
    settings : callable
        Overrides -> plain ``(data, physics, seed)`` (:data:`Settings`).

    Returns
    -------
    str
        A Markdown table.
    """
    from gearnet.physics.dataset.generator import GeneratorConfig, build_plan

    base = ["~data.classes", "+data.classes={healthy:{}}", "data.segments_per_class=1", "data.segment_s=2.0",
            "data.run_s=2.0"]
    lines = ["| drive | jitter | set speed (rpm) | mean speed in successive 0.5 s, relative to it | "
             "stored speed (rpm) | TSA keeps, at the stored speed | TSA keeps, with the tachometer |",
             "|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for drive, jitter in (("speed_pi", False), ("constant_torque", False), ("speed_pi", True)):
            ov = base + [o for o in _QUIET if not (jitter and "jitter" in o)] + [f"physics.drive={drive}", *extra]
            s = _simulate(settings, ov, tmp, f"{drive}{int(jitter)}")
            gen = GeneratorConfig.from_config(*settings(ov))  # the run's set speed, from the plan
            set_rpm = build_plan(gen)[0].speed_rpm
            p = s.ragged("tacho_s", [0])[0]
            inside = p[(p >= 0) & (p <= 2.0)]
            halves = []
            for a in (0.0, 0.5, 1.0, 1.5):
                q = inside[(inside >= a) & (inside < a + 0.5)]
                halves.append((q.size - 1) / (q[-1] - q[0]) * 60.0 / set_rpm - 1.0)
            stored, tacho = _shares(s, 0)
            lines.append(f"| {drive} | {'on' if jitter else 'off'} | {set_rpm:.3f} | "
                         + ", ".join(f"{h:+.2e}" for h in halves)
                         + f" | {float(s.meta('speed_rpm')[0]):.3f} | {stored:.4f} | {tacho:.4f} |")
            s.close()
    return "\n".join(lines)


def broken(fractions: Sequence[float], extra: Sequence[str], settings: Settings) -> str:
    """The table of the ``broken`` probe (module docstring).

    Parameters
    ----------
    fractions : sequence of float
        Height-loss fractions of the broken tooth [-].
    extra : sequence of str
        Hydra overrides added to every run.
    settings : callable
        Overrides -> plain ``(data, physics, seed)`` (:data:`Settings`).

    Returns
    -------
    str
        A Markdown table.
    """
    import scipy.stats

    base = ["data.segments_per_class=1", "data.segment_s=0.5", "data.run_s=0.5", *_QUIET, *extra]
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for f in [None, *fractions]:
            cls = "{healthy:{}}" if f is None else f"{{broken:{{loss_fraction:{f},loss_mode:height}}}}"
            s = _simulate(settings, [*base, "~data.classes", f"+data.classes={cls}"], tmp, f"b{f}")
            x = s.read(0)[0].astype(np.float64)
            rms = float(np.sqrt(np.mean(x**2)))
            rows[f] = (rms, float(scipy.stats.kurtosis(x, fisher=False)), float(np.abs(x).max()) / rms)
            s.close()
    from gearnet.physics.mesh.faults import make_fault
    from gearnet.physics.mesh.geometry import GearPair

    pair, h = GearPair(), rows[None]
    lines = ["| height loss | mm off the tip | RMS / healthy | kurtosis / healthy | crest factor / healthy "
             "| kurtosis |",
             "|---|---|---|---|---|---|", f"| 0 (healthy) | 0 | 1 | 1 | 1 | {h[1]:.2f} |"]
    for f in fractions:
        r = rows[f]
        mm = make_fault("broken", loss_fraction=f, loss_mode="height").height_loss_m(pair) * 1e3
        lines.append(f"| {f:g} | {mm:.2f} | {r[0] / h[0]:.3f} | {r[1] / h[1]:.3f} | {r[2] / h[2]:.3f} | {r[1]:.2f} |")
    return "\n".join(lines)


def static_te(loads: Sequence[float] | None, extra: Sequence[str], settings: Settings) -> str:
    """The table of the ``static-te`` probe (module docstring).

    Parameters
    ----------
    loads : sequence of float or None
        Pinion torques [N m]; None: ``data.load_nm``, :data:`RIG_LOAD_NM` and
        ``physics.design_load_nm`` (when set).
    extra : sequence of str
        Hydra overrides.
    settings : callable
        Overrides -> plain ``(data, physics, seed)`` (:data:`Settings`).

    Returns
    -------
    str
        A Markdown table: per class and load the static TE change [µm] and the solver's
        tolerance, then the loaded band of the healthy tooth per load.
    """
    from gearnet.physics.contact.static import (
        SOLVER_TOLERANCE_M,
        engagement_angles_rad,
        loaded_band_m,
        static_te_change_m,
    )
    from gearnet.physics.dataset.generator import GeneratorConfig

    cfg = GeneratorConfig.from_config(*settings(list(extra)))
    if cfg.contact.mesh != "contact":
        raise ValueError(f"physics.mesh = {cfg.contact.mesh!r}: the static TE probe needs physics.mesh=contact")
    if loads is None:
        loads = [cfg.load_nm, RIG_LOAD_NM] + ([cfg.design_load_nm] if cfg.design_load_nm else [])
        loads = list(dict.fromkeys(float(v) for v in loads))
    models = dict(zip(cfg.class_names, cfg.contact_models(), strict=True))
    healthy = models.get("healthy")
    if healthy is None:
        from gearnet.physics.contact.model import ContactModel, contact_tables
        from gearnet.physics.mesh.faults import make_fault

        healthy = ContactModel(cfg.model(), contact_tables(make_fault("healthy"), cfg.pair(), cfg.contact), cfg.drive)
    angles = engagement_angles_rad(healthy)
    design = cfg.design_load_nm

    def head(load):
        share = f" ({load / design:.0%} of design)" if design else ""
        return f"{load:g} N m{share}"

    lines = [f"Static TE change against the healthy gear [µm] (perfect gears, {cfg.contact.tip_relief_kind} relief "
             f"{cfg.contact.tip_relief_um:g} µm over {cfg.contact.tip_relief_length:g} of the profile; "
             f"solver tolerance {SOLVER_TOLERANCE_M * 1e6:.0e} µm):", "",
             "| class | severity | " + " | ".join(head(v) for v in loads) + " |",
             "|---|---|" + "---|" * len(loads)]
    for (name, cm), fault in zip(models.items(), cfg.faults(), strict=True):
        if name == "healthy":
            continue
        cells = [f"{static_te_change_m(cm, healthy, v, angles) * 1e6:.3f}" for v in loads]
        sev = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in fault.severity().items())
        lines.append(f"| {name} | {sev} | " + " | ".join(cells) + " |")
    pair = cfg.pair()
    lines += ["", "Loaded band of the healthy pinion tooth (contact height above the base-circle line, mm; "
              f"tooth height {pair.tooth_height_m('pinion') * 1e3:.2f} mm):", "",
              "| load | lowest | highest |", "|---|---|---|"]
    for v in loads:
        lo, hi = loaded_band_m(healthy, pair, v)
        lines.append(f"| {head(v)} | {lo * 1e3:.2f} | {hi * 1e3:.2f} |")
    return "\n".join(lines)
