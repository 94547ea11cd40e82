"""The measured causes behind the monitor's inspection length (docs/monitoring.md, "Why an
inspection spans the hunting-tooth period"), on noise-free recordings of one grade-6 unit of the
default history set at 69.6 N m and 1200 rpm:

* the TSA change between two recordings that differ only in their start angle, with the TSA as
  ``pulse_tsa`` gives it (from the first sample's angle) and as ``inspection_tsa`` gives it (from
  the tachometer's angle 0);
* the change between two gear alignments (the gear tooth meeting pinion tooth 0 at the start),
  over 0.6 s (12 revolutions) and over 2.45 s (48-revolution hunting-tooth periods);
* the signature of a 1, 2 and 3 mm root crack on the same unit.

Every figure is an energy over the healthy TSA's energy (non-mesh orders > 2 unless said).
Usage: ``python scripts/monitor_signatures.py`` (about 2 minutes on one core).

``--store STORE --unit U`` instead prints, for one unit of a history store, its baseline's speed
range and the TSA change (``tsa_change``, against its load- and speed-conditioned baseline) of
every later healthy inspection, with its speed: how a healthy unit reads outside the speed range
its baseline covered.  The ±2 % case of docs/monitoring.md:
``gearnet simulate data=histories data.speed_jitter=0.02 --out /tmp/h2.h5`` then
``python scripts/monitor_signatures.py --store /tmp/h2.h5 --unit 8``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from gearnet.config import compose, simulation_settings
from gearnet.features.tacho import pulse_tsa, window_revolutions
from gearnet.monitoring.baseline import inspection_tsa
from gearnet.physics.dataset.generator import RunSpec, simulate_runs
from gearnet.physics.life.generator import history_generator_config

ORDERS = np.arange(1025)
MESH = (ORDERS % 19 == 0) & (ORDERS > 0)
NON_MESH = ~MESH & (ORDERS > 2)


def setup(seconds: float):
    data, physics, seed = simulation_settings(compose(["data=histories", f"data.inspection_s={seconds}",
                                                       "data.noise_snr_db=null"]))
    cfg = history_generator_config(data, physics, seed)
    return cfg, cfg.unit_deviations(0, 1)


def run(dv, gear_offset: int, phase: float = 0.3) -> RunSpec:
    ecc = (dv.pinion.runout_m, dv.pinion.runout_phase_rad, dv.gear.runout_m,
           float(np.mod(dv.gear.runout_phase_rad + 2 * np.pi * gear_offset / 48, 2 * np.pi)))
    return RunSpec(0, 0, 1200.0, 69.6, phase, 1, 1, ecc, 1, 1, gear_offset)


def tsas(cfg, runs, aligned: bool = True, period: int = 1) -> np.ndarray:
    recs = simulate_runs(cfg, runs, 0.0, True)
    x = np.stack([r.signals[0, 0] for r in recs])
    pulses = [r.tacho_s[0] for r in recs]
    if aligned:
        return inspection_tsa(x, cfg.fs_hz, pulses, 2048, period_revolutions=period)
    revs = min(window_revolutions(p, x.shape[1], cfg.fs_hz) for p in pulses)
    return pulse_tsa(torch.from_numpy(x[:, None]), cfg.fs_hz, pulses, 1, 2048, revs)[:, 0].numpy()


def change(t: np.ndarray, mask=None) -> float:
    f = np.fft.rfft(t, axis=1)
    d = np.abs(f[1:] - f[0]) ** 2
    d = d if mask is None else d[:, mask]
    return float(d.sum(1).mean() / (np.abs(f[0]) ** 2).sum())


def speed_range(store_path: str, unit: int, n_baseline: int = 10) -> None:
    from gearnet.features.gear_metrics import GearSettings
    from gearnet.monitoring.baseline import baseline_referenced, inspection_features
    from gearnet.physics.life.generator import store_hunting_revolutions
    from gearnet.store import SignalStore

    gear = GearSettings()
    with SignalStore(store_path) as s:
        rows = np.flatnonzero(s.meta("unit_id") == unit)
        feats, tsa = inspection_features(s.read(rows)[:, 0], s.fs_hz, s.ragged("tacho_s", rows), gear,
                                         period_revolutions=store_hunting_revolutions(s))
        speed, load, sev = s.meta("speed_rpm")[rows], s.meta("load_nm")[rows], s.meta("true_severity")[rows]
    ref = baseline_referenced(feats, tsa, n_baseline, gear, np.column_stack([load, speed]))
    base = speed[:n_baseline]
    print(f"unit {unit}: baseline speeds {base.min():.0f}-{base.max():.0f} rpm")
    for k in range(n_baseline, rows.size):
        if sev[k] == 0:
            out = "outside" if not base.min() <= speed[k] <= base.max() else "inside"
            print(f"   inspection {k}: {speed[k]:.0f} rpm ({out}), tsa_change {ref[k, 0]:.2f}")


def main() -> None:
    cfg, dv = setup(0.6)
    phases = [run(dv, 5, 0.3), run(dv, 5, 1.7), run(dv, 5, 4.0)]
    print(f"start angle only, TSA from the first sample: {change(tsas(cfg, phases, aligned=False)):.3f} (all orders)")
    print(f"start angle only, TSA from the pulse:       {change(tsas(cfg, phases)):.4f} (all orders)")
    for seconds, period in ((0.6, 1), (2.45, 48)):
        cfg, dv = setup(seconds)
        healthy = tsas(cfg, [run(dv, 5), run(dv, 20), run(dv, 33)], period=period)
        print(f"{seconds} s ({period}-revolution periods): gear alignment changes the TSA by "
              f"{100 * change(healthy, NON_MESH):.3f} %")
        for depth in (1e-3, 2e-3, 3e-3):
            c = dataclasses.replace(cfg, class_names=("crack",), class_params=({"depth_m": depth},))
            both = np.stack([healthy[0], tsas(c, [run(dv, 5)], period=period)[0]])
            print(f"   crack {depth * 1e3:.0f} mm: signature {100 * change(both, NON_MESH):.3f} %")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--store", default=None)
    ap.add_argument("--unit", type=int, default=8)
    a = ap.parse_args()
    speed_range(a.store, a.unit) if a.store else main()
