"""Mesh stiffness (issue 2): checks against PHYSICS_FACTS.md section 3, closed forms and scipy quad."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from gearnet.physics import (
    FAULT_NAMES,
    BrokenTooth,
    ChippedTooth,
    GearPair,
    Healthy,
    Pitting,
    RootCrack,
    SurfaceWear,
    make_fault,
    mesh_stiffness,
    tooth_pair_stiffness,
)

N_REF = 7600  # the reference table's resolution: 400 samples per mesh period
PAIR = GearPair()


@pytest.fixture(scope="module")
def healthy():
    return mesh_stiffness("healthy", points_per_rev=N_REF)


def _delta_mean_pct(curve, healthy) -> float:
    return 100.0 * (curve.k_n_per_m.mean() / healthy.k_n_per_m.mean() - 1.0)


def _max_drop_pct(curve, healthy) -> float:
    return 100.0 * np.max((healthy.k_n_per_m - curve.k_n_per_m) / healthy.k_n_per_m)


# ---------------------------------------------------------------- geometry ---------------------


def test_contact_ratio_from_closed_form():
    m, z1, z2, a0 = 3.2e-3, 19, 48, math.radians(20)
    rb1, rb2 = m * z1 / 2 * math.cos(a0), m * z2 / 2 * math.cos(a0)
    ra1, ra2 = m * z1 / 2 + m, m * z2 / 2 + m
    centre = m * (z1 + z2) / 2
    eps = (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - centre * math.sin(a0)) / (
        math.pi * m * math.cos(a0))
    assert PAIR.contact_ratio == pytest.approx(eps, rel=1e-12)
    assert PAIR.contact_ratio == pytest.approx(1.6456, abs=5e-5)
    assert math.degrees(PAIR.mesh_period_rad) == pytest.approx(18.947, abs=1e-3)
    assert PAIR.base_radius_pinion_m == pytest.approx(28.567e-3, abs=1e-6)
    assert PAIR.base_radius_gear_m == pytest.approx(72.168e-3, abs=1e-6)
    assert PAIR.tooth_height_m("pinion") == pytest.approx(5.151e-3, abs=1e-6)


def test_lowest_contact_point_height():
    # PHYSICS_FACTS 7.6: the lowest pinion contact lies 0.08 mm above the base-circle line.
    from gearnet.physics.mesh.geometry import contact_height

    a2 = PAIR.half_base_angle_rad("pinion")
    d = contact_height(PAIR.roll_start_rad - a2, a2, PAIR.base_radius_pinion_m)
    assert float(d) == pytest.approx(0.08e-3, abs=0.005e-3)


# ------------------------------------------------- per-tooth integrals vs quad -------------------


def _paper_healthy_compliances(alpha1, alpha2, E, nu, L):
    """Paper Eqs. (2)-(4) integrands, integrated adaptively by scipy quad."""

    def den(a):
        return math.sin(a) + (alpha2 - a) * math.cos(a)

    def kb(a):
        num = 1.0 + math.cos(alpha1) * ((alpha2 - a) * math.sin(a) - math.cos(a))
        return 3 * num**2 * (alpha2 - a) * math.cos(a) / (2 * E * L * den(a) ** 3)

    def ks(a):
        return 1.2 * (1 + nu) * (alpha2 - a) * math.cos(a) * math.cos(alpha1) ** 2 / (E * L * den(a))

    def ka(a):
        return (alpha2 - a) * math.cos(a) * math.sin(alpha1) ** 2 / (2 * E * L * den(a))

    return [quad(f, -alpha1, alpha2, epsabs=0, epsrel=1e-12, limit=200)[0] for f in (kb, ks, ka)]


@pytest.mark.parametrize("frac", [0.0, 0.13, 0.5, 0.87, 1.0])
def test_healthy_tooth_integrals_match_paper_equations_by_quad(frac):
    phi = PAIR.roll_start_rad + frac * PAIR.engagement_span_rad
    tp = tooth_pair_stiffness("healthy", PAIR, [phi])
    E, nu, L = PAIR.youngs_modulus_pa, PAIR.poisson_ratio, PAIR.face_width_m
    a1p = phi - PAIR.half_base_angle_rad("pinion")
    a1g = float(PAIR.gear_roll_rad(phi)) - PAIR.half_base_angle_rad("gear")
    ref_p = _paper_healthy_compliances(a1p, PAIR.half_base_angle_rad("pinion"), E, nu, L)
    ref_g = _paper_healthy_compliances(a1g, PAIR.half_base_angle_rad("gear"), E, nu, L)
    got_p = [1 / tp.k_b_pinion[0], 1 / tp.k_s_pinion[0], 1 / tp.k_a_pinion[0]]
    got_g = [1 / tp.k_b_gear[0], 1 / tp.k_s_gear[0], 1 / tp.k_a_gear[0]]
    np.testing.assert_allclose(got_p, ref_p, rtol=1e-9)
    np.testing.assert_allclose(got_g, ref_g, rtol=1e-9)
    assert tp.k_h[0] == pytest.approx(math.pi * E * L / (4 * (1 - nu**2)), rel=1e-14)
    total = 1 / tp.k_h[0] + sum(ref_p) + sum(ref_g)
    assert tp.k_pair[0] == pytest.approx(1 / total, rel=1e-9)


def test_crack_tooth_integrals_match_paper_equations_by_quad():
    crack = RootCrack()
    E, nu, L = PAIR.youngs_modulus_pa, PAIR.poisson_ratio, PAIR.face_width_m
    rb, a2 = PAIR.base_radius_pinion_m, PAIR.half_base_angle_rad("pinion")
    q, mu = 2.34e-3, math.pi / 4
    hc = rb * math.sin(a2) - q * math.sin(mu)  # Eq. (11)
    gc = q * math.cos(mu)

    def height(a):
        return rb * (math.cos(a) - (a2 - a) * math.sin(a) - math.cos(a2))

    a_g = brentq(lambda a: height(a) - gc, -0.6, a2)
    for frac in (0.05, 0.5, 0.95):
        phi = PAIR.roll_start_rad + frac * PAIR.engagement_span_rad
        a1 = phi - a2

        def den(a):
            return math.sin(a) + (a2 - a) * math.cos(a)

        def mom(a, a1=a1):
            return 1.0 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a))

        def kb_ok(a):
            return 3 * mom(a) ** 2 * (a2 - a) * math.cos(a) / (2 * E * L * den(a) ** 3)

        def kb_cr(a):  # Eq. (12), cracked part
            return 12 * mom(a) ** 2 * (a2 - a) * math.cos(a) / (E * L * (hc / rb + den(a)) ** 3)

        def ks_ok(a, a1=a1):
            return 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2 / (E * L * den(a))

        def ks_cr(a, a1=a1):  # Eq. (14), cracked part
            return 2.4 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(a1) ** 2 / (E * L * (hc / rb + den(a)))

        split = min(max(a_g, -a1), a2)
        kw = dict(epsabs=0, epsrel=1e-12, limit=200)
        cb = quad(kb_ok, -a1, split, **kw)[0] + quad(kb_cr, split, a2, **kw)[0]
        cs = quad(ks_ok, -a1, split, **kw)[0] + quad(ks_cr, split, a2, **kw)[0]
        tp = tooth_pair_stiffness(crack, PAIR, [phi])
        tp_ok = tooth_pair_stiffness("healthy", PAIR, [phi])
        assert 1 / tp.k_b_pinion[0] == pytest.approx(cb, rel=1e-9)
        assert 1 / tp.k_s_pinion[0] == pytest.approx(cs, rel=1e-9)
        assert tp.k_a_pinion[0] == tp_ok.k_a_pinion[0]  # reading: k_a healthy


@pytest.mark.parametrize("dh", [0.2e-3, 1.0e-3])
def test_wear_tooth_integrals_match_eqs_28_31_by_quad(dh):
    E, nu, L = PAIR.youngs_modulus_pa, PAIR.poisson_ratio, PAIR.face_width_m
    rb, a2 = PAIR.base_radius_pinion_m, PAIR.half_base_angle_rad("pinion")
    for frac in (0.02, 0.5, 1.0):
        phi = PAIR.roll_start_rad + frac * PAIR.engagement_span_rad
        a1 = phi - a2
        g = math.atan(math.tan(a1) + dh / rb)  # Eq. (27), dimensionless reading

        def den(a):
            return math.sin(a) + (a2 - a) * math.cos(a) - dh / rb

        def D(a, a1=a1, g=g):  # Eq. (31) with signs restored (PHYSICS_FACTS 7.8)
            return (math.cos(g) * ((a1 + a2) * math.sin(a1) + math.cos(a1) + (a2 - a) * math.sin(a)
                                   - math.cos(a))
                    + math.sin(g) * (dh / rb + math.sin(a1) - (a1 + a2) * math.cos(a1)))

        kw = dict(epsabs=0, epsrel=1e-12, limit=400)
        cb = quad(lambda a: 3 * D(a) ** 2 * (a2 - a) * math.cos(a) / (2 * E * L * den(a) ** 3),
                  -a1, a2, **kw)[0]
        cs = quad(lambda a, g=g: 1.2 * (1 + nu) * math.cos(g) ** 2 * (a2 - a) * math.cos(a) / (E * L * den(a)),
                  -a1, a2, **kw)[0]
        ca = quad(lambda a, g=g: math.sin(g) ** 2 * (a2 - a) * math.cos(a) / (2 * E * L * den(a)),
                  -a1, a2, **kw)[0]
        tp = tooth_pair_stiffness(SurfaceWear(depth_m=dh), PAIR, [phi])
        assert 1 / tp.k_b_pinion[0] == pytest.approx(cb, rel=1e-9)
        assert 1 / tp.k_s_pinion[0] == pytest.approx(cs, rel=1e-9)
        assert 1 / tp.k_a_pinion[0] == pytest.approx(ca, rel=1e-9)
        ok = tooth_pair_stiffness("healthy", PAIR, [phi])
        assert tp.k_b_gear[0] == ok.k_b_gear[0] and tp.k_h[0] == ok.k_h[0]


def test_pitted_tooth_bending_matches_quad_over_section():
    pit = Pitting(count=6)
    E, L = PAIR.youngs_modulus_pa, PAIR.face_width_m
    rb, a2 = PAIR.base_radius_pinion_m, PAIR.half_base_angle_rad("pinion")
    phi = PAIR.roll_start_rad + 0.7 * PAIR.engagement_span_rad
    a1 = phi - a2

    def integrand(a):
        h = rb * (math.sin(a) + (a2 - a) * math.cos(a))
        x = rb * (math.cos(a) - (a2 - a) * math.sin(a) - math.cos(a2))
        w = 6 * 2 * math.sqrt(max(1e-6 - (x - 0.7e-3) ** 2, 0.0))
        # second moment about the shifted centroid, from first principles
        area = 2 * h * L - w * 1e-3
        first = -w * 1e-3 * (h - 0.5e-3)
        inertia0 = 2 * h**3 * L / 3 - (w * 1e-9 / 12 + w * 1e-3 * (h - 0.5e-3) ** 2)
        inertia = inertia0 - first**2 / area
        m = rb * (1 + math.cos(a1) * ((a2 - a) * math.sin(a) - math.cos(a)))
        return m * m / (E * inertia) * rb * (a2 - a) * math.cos(a)

    from gearnet.physics.mesh.geometry import alpha_at_height

    edges = sorted({-a1, a2, *(alpha_at_height(hh, a2, rb, -(PAIR.roll_end_rad - a2))
                               for hh in (0.0, 0.7e-3, 1.7e-3)) })
    edges = [e for e in edges if -a1 <= e <= a2]
    ref = sum(quad(integrand, lo, hi, epsabs=0, epsrel=1e-11, limit=400)[0]
              for lo, hi in zip(edges, edges[1:], strict=False))
    got = 1 / tooth_pair_stiffness(pit, PAIR, [phi]).k_b_pinion[0]
    assert got == pytest.approx(ref, rel=1e-7)


def test_mid_single_contact_breakdown_matches_reference():
    # PHYSICS_FACTS section 3: breakdown at mid single contact (k = 6.312e8 N/m).
    eps, T = PAIR.contact_ratio, PAIR.mesh_period_rad
    phi = PAIR.roll_start_rad + (eps - 1) * T + 0.5 * (2 - eps) * T
    tp = tooth_pair_stiffness("healthy", PAIR, [phi])
    ref = {"k_pair": 6.312e8, "k_h": 2.856e9, "k_b_pinion": 1.01e11, "k_s_pinion": 3.60e9,
           "k_a_pinion": 1.73e11, "k_b_gear": 4.14e9, "k_s_gear": 1.48e9, "k_a_gear": 4.13e10}
    for name, value in ref.items():
        assert getattr(tp, name)[0] == pytest.approx(value, rel=0.01), name


def test_pitted_section_properties_match_discretised_section():
    pit = Pitting(count=3)
    L, r, dl = PAIR.face_width_m, pit.radius_m, pit.depth_m
    h, x = 2.5e-3, pit.height_m + 0.4e-3
    i_sec, a_sh, a_ax = pit.section(PAIR, np.array([x]), np.array([h]))
    # Discretise the section: thickness coordinate s in [-h, h], face coordinate in [0, L].
    ns = 4000
    s = (np.arange(ns) + 0.5) / ns * 2 * h - h
    lost = 3 * 2 * math.sqrt(r * r - (x - pit.height_m) ** 2)
    width = np.where(s > h - dl, L - lost, L)  # face width of material at each thickness strip
    ds = 2 * h / ns
    area = np.sum(width) * ds
    centroid = np.sum(width * s) * ds / area
    inertia = np.sum(width * (s - centroid) ** 2) * ds + np.sum(width) * ds**3 / 12
    assert a_sh[0] == pytest.approx(area, rel=1e-6)
    assert a_ax[0] == pytest.approx(area, rel=1e-6)
    assert i_sec[0] == pytest.approx(inertia, rel=1e-5)


def test_chip_contact_width_end_conditions():
    chip = ChippedTooth(height_m=2.5e-3, width_m=8e-3)
    dh, L = PAIR.tooth_height_m("pinion"), PAIR.face_width_m
    lc = chip.contact_width(PAIR, np.array([dh - 2.5e-3 - 1e-6, dh - 2.5e-3, dh]))
    np.testing.assert_allclose(lc, [L, L, L - 8e-3], rtol=1e-12)


def test_foundation_term_against_sainsot_closed_form():
    phi = PAIR.roll_start_rad + 0.4 * PAIR.engagement_span_rad
    tp = tooth_pair_stiffness("healthy", PAIR, [phi], foundation=True)
    E, L = PAIR.youngs_modulus_pa, PAIR.face_width_m
    coef = {  # Sainsot et al. 2004, rows L*, M*, P*, Q*: A, B, C, D, E, F
        "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
        "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
        "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
        "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904),
    }
    for which, a1, k_f in (
        ("pinion", phi - PAIR.half_base_angle_rad("pinion"), tp.k_f_pinion[0]),
        ("gear", float(PAIR.gear_roll_rad(phi)) - PAIR.half_base_angle_rad("gear"), tp.k_f_gear[0]),
    ):
        rb, rf = PAIR.base_radius_m(which), PAIR.root_radius_m(which)
        tf = PAIR.root_half_angle_rad(which)
        hf = rf / PAIR.bore_radius_m(which)
        X = {k: A / tf**2 + B * hf**2 + C * hf / tf + D / tf + Ee * hf + F
             for k, (A, B, C, D, Ee, F) in coef.items()}
        uf = rb / math.cos(a1) - rf  # the line of action meets the tooth centreline at r_b / cos(alpha1)
        sf = 2 * rf * tf
        inv = math.cos(a1) ** 2 / (E * L) * (X["L"] * (uf / sf) ** 2 + X["M"] * uf / sf
                                             + X["P"] * (1 + X["Q"] * math.tan(a1) ** 2))
        assert k_f == pytest.approx(1 / inv, rel=1e-10), which
    # the gear's root lies above its base circle: theta_f from the involute at r_f
    rb2, rf2 = PAIR.base_radius_gear_m, PAIR.root_radius_gear_m
    a_f = math.acos(rb2 / rf2)
    expect = math.pi / 96 + (math.tan(math.radians(20)) - math.radians(20)) - (math.tan(a_f) - a_f)
    assert PAIR.root_half_angle_rad("gear") == pytest.approx(expect, rel=1e-12)


# ------------------------------------------------------ PHYSICS_FACTS section 3 ----------------


def test_healthy_levels_match_reference_table(healthy):
    k, c = healthy.k_n_per_m, healthy.pairs_in_contact
    assert set(np.unique(c)) == {1, 2}
    assert k[c == 1].min() == pytest.approx(5.795e8, rel=0.02)
    assert k[c == 1].max() == pytest.approx(6.563e8, rel=0.02)
    assert k[c == 2].min() == pytest.approx(9.511e8, rel=0.02)
    assert k[c == 2].max() == pytest.approx(1.0555e9, rel=0.02)
    assert k.mean() == pytest.approx(8.860e8, rel=0.02)
    # double-contact share of a mesh period is eps - 1
    assert np.mean(c == 2) == pytest.approx(PAIR.contact_ratio - 1, abs=2 / 400)


# (fault, Δmean %, max local drop %) from PHYSICS_FACTS section 3 and its severity sweeps.
TABLE = [
    (BrokenTooth(), -5.26, 100.0),
    (RootCrack(depth_m=2.34e-3), -0.50, 11.16),
    (ChippedTooth(height_m=2.5e-3, width_m=8e-3), -0.14, 5.85),
    (Pitting(count=1), -0.07, 2.67),
    (Pitting(count=1, height_m=1.865e-3), -0.07, 3.36),
    (SurfaceWear(depth_m=0.2e-3), -3.20, 6.10),
    (ChippedTooth(height_m=2.0e-3), -0.10, 5.59),
    (ChippedTooth(height_m=2.25e-3), -0.12, 5.67),
    (ChippedTooth(height_m=3.0e-3), -0.20, 6.43),
    (Pitting(count=3), -0.24, 9.67),
    (Pitting(count=6), -0.72, 28.75),
    (SurfaceWear(depth_m=0.5e-3), -8.87, 16.13),
    (SurfaceWear(depth_m=1.0e-3), -21.22, 35.02),
]


@pytest.mark.parametrize(("fault", "dmean", "drop"), TABLE, ids=[repr(t[0]) for t in TABLE])
def test_fault_changes_match_reference_table(healthy, fault, dmean, drop):
    curve = mesh_stiffness(fault, points_per_rev=N_REF)
    assert _delta_mean_pct(curve, healthy) == pytest.approx(dmean, rel=0.10)
    assert _max_drop_pct(curve, healthy) == pytest.approx(drop, rel=0.10)


def test_reference_min_max_of_default_faults(healthy):
    ref = {"broken": (0.0, 8.3940e8), "crack": (5.5155e8, 8.8162e8), "chipped": (5.7954e8, 8.8476e8),
           "pitting": (5.6406e8, 8.8543e8), "wear": (5.7420e8, 8.5768e8)}
    for name, (kmin, kmean) in ref.items():
        k = mesh_stiffness(name, points_per_rev=N_REF).k_n_per_m
        assert k.min() == pytest.approx(kmin, rel=0.02, abs=1.0), name
        assert k.mean() == pytest.approx(kmean, rel=0.02), name


# ---------------------------------------------------------------- limits -----------------------


@pytest.mark.parametrize("fault", [RootCrack(depth_m=0.0), ChippedTooth(height_m=0.0),
                                   ChippedTooth(width_m=0.0), Pitting(count=0), SurfaceWear(depth_m=0.0)],
                         ids=repr)
def test_zero_severity_reproduces_healthy(healthy, fault):
    k = mesh_stiffness(fault, points_per_rev=N_REF).k_n_per_m
    np.testing.assert_allclose(k, healthy.k_n_per_m, rtol=1e-13, atol=0)


def test_vanishing_crack_converges_to_healthy(healthy):
    k = mesh_stiffness(RootCrack(depth_m=1e-7), points_per_rev=N_REF).k_n_per_m
    np.testing.assert_allclose(k, healthy.k_n_per_m, rtol=1e-6)


def test_broken_tooth_zero_alone_one_pair_when_sharing(healthy):
    broken = mesh_stiffness("broken", points_per_rev=N_REF)
    theta = broken.angle_rad
    T, span = PAIR.mesh_period_rad, PAIR.engagement_span_rad
    in_mesh = theta < span
    alone = in_mesh & (theta >= (PAIR.contact_ratio - 1) * T) & (theta < T)
    assert np.all(broken.k_n_per_m[alone] == 0.0)
    assert np.degrees(np.ptp(theta[alone])) == pytest.approx((2 - PAIR.contact_ratio) * 18.947, abs=0.1)
    # sharing: only the other pair. Before tooth 0's single zone it is tooth 18 (engaged at -T),
    # after it tooth 1 (engaged at +T); compute that pair's stiffness directly.
    share_early = in_mesh & (theta < (PAIR.contact_ratio - 1) * T)
    share_late = in_mesh & (theta >= T)
    for mask, offset in ((share_early, T), (share_late, -T)):
        phi = PAIR.roll_start_rad + theta[mask] + offset
        ref = tooth_pair_stiffness("healthy", PAIR, phi).k_pair
        np.testing.assert_allclose(broken.k_n_per_m[mask], ref, rtol=1e-12)
    np.testing.assert_array_equal(broken.k_n_per_m[~in_mesh], healthy.k_n_per_m[~in_mesh])


@pytest.mark.parametrize("name", ["broken", "crack", "chipped", "pitting"])
def test_fault_is_local_to_faulty_tooth_engagement(healthy, name):
    curve = mesh_stiffness(name, points_per_rev=N_REF)
    changed = curve.k_n_per_m != healthy.k_n_per_m
    assert changed.any()
    assert np.all(curve.angle_rad[changed] < PAIR.engagement_span_rad)


def test_chip_acts_only_near_the_tip(healthy):
    # the chip (b = 2.5 mm from the 5.151 mm tip) is met at the end of the tooth's engagement
    curve = mesh_stiffness("chipped", points_per_rev=N_REF)
    changed = curve.angle_rad[curve.k_n_per_m != healthy.k_n_per_m]
    assert np.degrees(changed.max() - changed.min()) == pytest.approx(10.5, abs=0.2)
    assert np.degrees(changed.max()) == pytest.approx(np.degrees(PAIR.engagement_span_rad), abs=0.1)


def test_wear_changes_every_mesh_period(healthy):
    curve = mesh_stiffness("wear", points_per_rev=N_REF)
    assert np.all(curve.k_n_per_m < healthy.k_n_per_m)


def test_healthy_periodic_over_one_mesh_period():
    n = 19 * 200
    k = mesh_stiffness("healthy", points_per_rev=n).k_n_per_m
    np.testing.assert_array_equal(k, np.roll(k, 200))
    wear = mesh_stiffness("wear", points_per_rev=n).k_n_per_m
    np.testing.assert_array_equal(wear, np.roll(wear, 200))


# ------------------------------------------------------- monotonic severity sweeps ------------


def _assert_monotone(faults):
    curves = [mesh_stiffness(f, points_per_rev=N_REF).k_n_per_m for f in faults]
    healthy = mesh_stiffness("healthy", points_per_rev=N_REF).k_n_per_m
    curves = [healthy, *curves]
    means = [c.mean() for c in curves]
    assert all(b < a for a, b in zip(means, means[1:], strict=False)), means
    for a, b in zip(curves, curves[1:], strict=False):
        assert np.all(b <= a * (1 + 1e-12))


def test_chip_sweep_monotone():
    _assert_monotone([ChippedTooth(height_m=b) for b in (2e-3, 2.25e-3, 2.5e-3, 3e-3)])


def test_pitting_sweep_monotone_with_rows_layout():
    faults = [Pitting(count=n) for n in (3, 6, 9, 12)]
    _assert_monotone(faults)
    assert faults[2].rows(PAIR) == ((0.7e-3, 7), (pytest.approx(2.7e-3), 2))
    assert faults[3].rows(PAIR) == ((0.7e-3, 7), (pytest.approx(2.7e-3), 5))
    # contact width stays positive over the whole flank
    d = np.linspace(0, PAIR.tooth_height_m("pinion"), 2001)
    assert faults[3].contact_width(PAIR, d).min() > 0
    np.testing.assert_allclose(faults[3].contact_width(PAIR, np.array([0.7e-3, 2.7e-3, 1.7e-3])),
                               [16e-3 - 14e-3, 16e-3 - 10e-3, 16e-3], rtol=1e-9)


def test_wear_sweep_monotone():
    _assert_monotone([SurfaceWear(depth_m=d) for d in (0.2e-3, 0.5e-3, 1.0e-3)])


def test_crack_sweep_monotone():
    _assert_monotone([RootCrack(depth_m=q) for q in (0.5e-3, 1e-3, 2.34e-3, 3e-3, 3.9e-3)])


# ----------------------------------------------------------- foundation option -----------------


def test_foundation_lowers_stiffness_and_brings_it_near_iso(healthy):
    found = mesh_stiffness("healthy", points_per_rev=N_REF, foundation=True)
    assert np.all(found.k_n_per_m <= healthy.k_n_per_m)
    assert found.k_n_per_m.mean() < 0.5 * healthy.k_n_per_m.mean()
    # ISO 6336-1 default: c' = 14 N/(mm um), c_gamma_alpha = (0.75 eps + 0.25) c', times b = 16 mm
    iso_mean = (0.75 * PAIR.contact_ratio + 0.25) * 14e9 * PAIR.face_width_m
    assert healthy.k_n_per_m.mean() / iso_mean == pytest.approx(2.66, abs=0.1)  # paper model, ~2.6x
    assert found.k_n_per_m.mean() / iso_mean == pytest.approx(1.0, abs=0.3)


def test_foundation_faults_still_local():
    healthy = mesh_stiffness("healthy", points_per_rev=N_REF, foundation=True)
    crack = mesh_stiffness("crack", points_per_rev=N_REF, foundation=True)
    changed = crack.k_n_per_m != healthy.k_n_per_m
    assert changed.any() and np.all(crack.angle_rad[changed] < PAIR.engagement_span_rad)


# ------------------------------------------------------------- API contract --------------------


def test_api_shapes_cache_and_read_only():
    a = mesh_stiffness("crack")
    assert a.angle_rad.shape == a.k_n_per_m.shape == (3600,)
    np.testing.assert_allclose(a.angle_rad, 2 * np.pi * np.arange(3600) / 3600, rtol=0, atol=1e-15)
    assert mesh_stiffness(RootCrack(), GearPair(), 3600, False) is a
    with pytest.raises(ValueError):
        a.k_n_per_m[0] = 1.0
    assert FAULT_NAMES == ("healthy", "broken", "crack", "chipped", "pitting", "wear")
    assert make_fault("crack", depth_m=2.34e-3) == RootCrack()
    assert isinstance(make_fault("healthy"), Healthy)
    assert a.stats()["min"] == pytest.approx(float(a.k_n_per_m.min()))


def test_other_pair_geometry_works():
    pair = GearPair(module_m=2e-3, teeth_pinion=25, teeth_gear=30, face_width_m=0.02)
    curve = mesh_stiffness("pitting", pair=pair, points_per_rev=2500)
    assert curve.k_n_per_m.min() > 0
    assert pair.contact_ratio > 1.5


# ------------------------------------------------------------- bad input -----------------------


@pytest.mark.parametrize(("call", "needle"), [
    (lambda: make_fault("crack", depth_m=4.0e-3), "depth_m"),
    (lambda: make_fault("crack", depth_m=-1e-3), "depth_m"),
    (lambda: make_fault("crack", angle_rad=0.0), "angle_rad"),
    (lambda: make_fault("chipped", width_m=17e-3), "width_m"),
    (lambda: make_fault("chipped", width_m=16e-3), "width_m"),
    (lambda: make_fault("chipped", height_m=6e-3), "height_m"),
    (lambda: make_fault("pitting", height_m=4.5e-3), "outside the flank"),
    (lambda: make_fault("pitting", count=15), "outside the flank"),
    (lambda: make_fault("pitting", height_m=-2.0e-3), "height_m"),
    (lambda: make_fault("pitting", count=3, per_row=8), "per_row"),
    (lambda: make_fault("pitting", depth_m=1.5e-3, height_m=3.5e-3), "depth_m"),
    (lambda: make_fault("pitting", count=-1), "count"),
    (lambda: make_fault("pitting", radius_m=0.0), "radius_m"),
    (lambda: make_fault("wear", depth_m=1.2e-3), "depth_m"),
    (lambda: make_fault("nope"), "healthy, broken, crack, chipped, pitting, wear"),
    (lambda: make_fault("crack", size=1), "size"),
    (lambda: GearPair(module_m=0.0), "module_m"),
    (lambda: GearPair(module_m=-3e-3), "module_m"),
    (lambda: GearPair(teeth_pinion=0), "teeth_pinion"),
    (lambda: GearPair(teeth_gear=-48), "teeth_gear"),
    (lambda: GearPair(face_width_m=0.0), "face_width_m"),
    (lambda: GearPair(poisson_ratio=0.6), "poisson_ratio"),
    (lambda: mesh_stiffness("healthy", points_per_rev=0), "points_per_rev"),
    (lambda: mesh_stiffness(RootCrack(depth_m=3.95e-3)), "depth_m"),
])
def test_bad_input_raises_value_error_naming_the_field(call, needle):
    with pytest.raises(ValueError, match=needle):
        call()


def test_error_message_gives_value_and_range():
    with pytest.raises(ValueError) as info:
        make_fault("crack", depth_m=4.0e-3)
    msg = str(info.value)
    assert "0.004" in msg and "0.00393" in msg
