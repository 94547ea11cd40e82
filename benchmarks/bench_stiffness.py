"""Mesh-stiffness speed: all six conditions at 3600 points per revolution.

Figures: cold cache (every table recomputed), warm cache (what a dataset run sees after the first
call) and a naive baseline measured in the same run: adaptive ``scipy.integrate.quad`` for each of
the six tooth integrals (bending, shear, axial of pinion and gear, paper Eqs. 2-4) at every contact
point, timed on a subset of contact points and scaled to the number of tooth-pair evaluations that
six conditions x 3600 points need.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import quad

from gearnet.physics import FAULT_NAMES, GearPair, mesh_stiffness
from gearnet.physics.mesh import stiffness as _stiff

POINTS = 3600
SUBSET = 40  # contact points timed for the naive baseline


def _clear() -> None:
    _stiff._mesh_cached.cache_clear()
    _stiff._tooth_table.cache_clear()


def _all_six(foundation: bool = False) -> None:
    for name in FAULT_NAMES:
        mesh_stiffness(name, points_per_rev=POINTS, foundation=foundation)


def _naive_pair(pair: GearPair, phi: float) -> float:
    E, nu, L = pair.youngs_modulus_pa, pair.poisson_ratio, pair.face_width_m
    total = 4 * (1 - nu**2) / (math.pi * E * L)
    for which, roll in (("pinion", phi), ("gear", float(pair.gear_roll_rad(phi)))):
        a2 = pair.half_base_angle_rad(which)
        a1 = roll - a2

        def den(a, a2=a2):
            return math.sin(a) + (a2 - a) * math.cos(a)

        def kb(a, a1=a1, a2=a2):
            m = 1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))
            return 3 * m * m * (a2 - a) * math.cos(a) / (2 * E * L * den(a) ** 3)

        def ks(a, a1=a1, a2=a2):
            return 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2 / (E * L * den(a))

        def ka(a, a1=a1, a2=a2):
            return (a2 - a) * math.cos(a) * math.sin(a1) ** 2 / (2 * E * L * den(a))

        total += sum(quad(f, -a1, a2)[0] for f in (kb, ks, ka))
    return 1.0 / total


def _best(fn, repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    pair = GearPair()

    def cold():
        _clear()
        _all_six()

    cold()  # import / first-call overheads out of the way
    t_cold = _best(cold, 5)
    t_warm = _best(_all_six, 20)

    def cold_found():
        _clear()
        _all_six(foundation=True)

    t_found = _best(cold_found, 3)

    # naive baseline on a subset of contact points, scaled to six conditions x POINTS
    phis = np.linspace(pair.roll_start_rad, pair.roll_end_rad, SUBSET)
    t0 = time.perf_counter()
    naive = np.array([_naive_pair(pair, p) for p in phis])
    t_naive_subset = time.perf_counter() - t0
    pair_evals = int(mesh_stiffness("healthy", points_per_rev=POINTS).pairs_in_contact.sum())
    t_naive = t_naive_subset / SUBSET * pair_evals * len(FAULT_NAMES)
    ours = _stiff.tooth_pair_stiffness("healthy", pair, phis).k_pair
    agree = float(np.max(np.abs(ours / naive - 1)))

    print(f"six conditions x {POINTS} points/rev (Gauss-Legendre, vectorised):")
    print(f"  cold cache            {t_cold * 1e3:9.1f} ms")
    print(f"  cold, with foundation {t_found * 1e3:9.1f} ms")
    print(f"  warm cache            {t_warm * 1e6:9.1f} us")
    print(f"naive baseline (adaptive quad per contact point, {SUBSET} points timed, scaled to "
          f"{pair_evals} pair evaluations x 6 conditions):")
    print(f"  estimated             {t_naive:9.2f} s")
    print(f"  ratio naive / cold    {t_naive / t_cold:9.0f} x")
    print(f"  ratio naive / warm    {t_naive / t_warm:9.0f} x")
    print(f"  max relative difference vectorised vs quad on the subset: {agree:.2e}")


if __name__ == "__main__":
    main()
