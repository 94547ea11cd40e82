"""6-DOF dynamics: model matrices, stiffness table integrals, fast solver vs solve_ivp, FIR."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

from gearnet.physics import FAULT_NAMES, GearPair, mesh_stiffness
from gearnet.physics.dynamics.fast import FastSolver, prefix_products
from gearnet.physics.dynamics.model import (
    GearboxModel,
    GearboxParams,
    StiffnessTable,
    quantize_phase,
    simulate_reference,
)
from gearnet.physics.sensing.acquisition import (
    antialias_decimate,
    design_antialias_fir,
    triangle_average,
)

FS_INT = 102400.0
RECALLED = GearboxParams(bearing_damping_n_s_per_m=1.8e5, coupling_damping_n_m_s_per_rad=5e5)


def rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


@pytest.fixture(scope="module")
def model():
    return GearboxModel()


@pytest.fixture(scope="module")
def solver(model):
    return FastSolver(model, FS_INT, 1.2e9)


@pytest.fixture(scope="module")
def tables():
    return {f: StiffnessTable.from_curve(mesh_stiffness(f, points_per_rev=7600)) for f in FAULT_NAMES}


def test_natural_frequencies_match_reference_table(model):
    # PHYSICS_FACTS section 4 (independent implementation), k_t = mean 8.860e8 N/m
    f = model.natural_frequencies_hz(8.860e8)
    assert f[0] == pytest.approx(0.0, abs=1e-3)
    np.testing.assert_allclose(f[1:], [376.0, 1043.0, 2303.2, 3590.4, 9699.5], rtol=2e-4)


def test_light_damping_eigenvalues_match_reference(model):
    lam = model.eigenvalues(8.860e8)
    osc = np.sort(np.abs(lam.imag[lam.imag > 1.0]) / (2 * np.pi))
    np.testing.assert_allclose(osc, [375.9, 1041.9, 2301.1, 3586.1, 9532.3], rtol=5e-4)


def test_energy_consistent_and_stable(model):
    for k in (0.0, 5e8, 1.1e9):
        kk = model.stiffness_matrix(k)
        np.testing.assert_allclose(kk, kk.T)
        # rigid-body rotation: no stiffness, damping or net torque
        np.testing.assert_allclose(kk @ model.rigid_mode, 0.0, atol=1e-6)
        np.testing.assert_allclose(model.damping_matrix(k) @ model.rigid_mode, 0.0, atol=1e-9)
        assert model.force_vector(11.0) @ model.rigid_mode == pytest.approx(0.0, abs=1e-12)
        assert np.max(model.eigenvalues(k).real) < 1e-3  # (double) rigid-body zeros at k = 0
    # the other sign reading of the y-equations (m1: -F, m2: +F) is unstable (section 4, 7.9):
    # Re lambda = +3.16e3 1/s at 3671 Hz with the recalled damping
    rec = GearboxModel(RECALLED)
    k = 8.860e8
    flip = np.diag([-1.0, -1.0, 1.0, 1.0, 1.0, 1.0])
    kk = rec.k0 + k * flip @ rec.ww
    cc = rec.c0 + RECALLED.mesh_damping_s * k * flip @ rec.ww
    minv = np.linalg.inv(rec.mass)
    a = np.block([[np.zeros((6, 6)), np.eye(6)], [-minv @ kk, -minv @ cc]])
    lam = scipy.linalg.eigvals(a)
    top = lam[np.argmax(lam.real)]
    assert top.real == pytest.approx(3.16e3, rel=0.02)
    assert abs(top.imag) / (2 * np.pi) == pytest.approx(3671.0, rel=0.01)


def test_static_state_closed_form(model):
    k, torque = 8.0e8, 11.0
    x = model.static_state(k, torque)
    q = x[:6]
    delta = q @ model.w
    r1 = GearPair().base_radius_pinion_m
    assert k * delta == pytest.approx(torque / r1, rel=1e-10)  # mesh force carries M1
    assert q[4] - q[2] == pytest.approx(torque / 4.4e4, rel=1e-10)  # motor coupling twist
    assert q[0] == pytest.approx(torque / r1 / 6.56e8, rel=1e-10)  # bearing deflection
    assert q[2] == pytest.approx(0.0, abs=1e-15)  # pinion at its nominal angle


def test_stiffness_table_integrals_vs_quad(tables):
    t = tables["broken"]
    f = lambda s: np.interp(np.mod(s, 2 * np.pi), t.angle, t.k)  # noqa: E731
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 2 * np.pi, 6)
    a[0] = 2 * np.pi - 4e-4  # wraps
    d = 1.23e-3
    kbar, j2 = t.step_stats(a, d)
    for ai, kb, jj in zip(a, kbar, j2, strict=True):
        wrapped = t.angle + 2 * np.pi
        pts = np.sort(np.concatenate([t.angle[(t.angle > ai) & (t.angle < ai + d)],
                                      wrapped[(wrapped > ai) & (wrapped < ai + d)]]))
        ref = scipy.integrate.quad(f, ai, ai + d, points=pts if pts.size else None, epsabs=0, epsrel=1e-12)[0] / d
        assert kb == pytest.approx(ref, rel=1e-9)
        # j2 = 1/2 int int_{s2 < s1} (k(s2) - k(s1))
        inner = lambda s1, ai=ai: scipy.integrate.quad(lambda s2: f(s2) - f(s1), ai, s1, limit=200)[0]  # noqa: E731
        ref2 = 0.5 * scipy.integrate.quad(inner, ai, ai + d, limit=200)[0]
        assert jj == pytest.approx(ref2, rel=2e-3, abs=1e-3 * abs(kb) * d**2)
    assert t.mean_over(np.array([0.3]), 2 * np.pi - 1e-9)[0] == pytest.approx(t.k_mean, rel=1e-8)


@pytest.mark.parametrize("params", [GearboxParams(), RECALLED], ids=["light", "recalled"])
def test_step_matrix_polynomial_matches_one_step_ode(params):
    """Phi(k) x from the polynomial vs solve_ivp over one step h (constant k) at tight tolerance."""
    m = GearboxModel(params)
    s = FastSolver(m, FS_INT, 1.2e9)
    rng = np.random.default_rng(2)
    method = "DOP853" if params.coupling_damping_n_m_s_per_rad < 10 else "Radau"
    for ki in (0.0, 3.3e8, 8.9e8, 1.19e9):
        x = np.concatenate([m.static_state(max(ki, 1e8), 1.0)[:6], rng.normal(0, 1, 6) * 6e-5])
        a, b = m.state_matrix(ki), m.input_vector(1.0)
        jac = {"jac": lambda t, y, a=a: a} if method == "Radau" else {}
        ref = scipy.integrate.solve_ivp(lambda t, y, a=a, b=b: a @ y + b, (0, s.h), x,
                                        method=method, rtol=1e-13, atol=1e-22, **jac).y[:, -1]
        got = (s.step_matrix(ki)[0] @ np.concatenate([x, [1.0]]))[:12]
        for blk in (slice(0, 6), slice(6, 12)):
            assert np.linalg.norm(got[blk] - ref[blk]) < 1e-4 * np.linalg.norm(ref[blk])


def _compare(model, solver, table, phase, dur_s, rtol=1e-10, solvers=()):
    """Relative RMS errors of the fast path vs LSODA: point y1'' decimated / at the internal
    rate, and the triangle-averaged y1'' (the generator's output) decimated; the reference
    sees the same model (k_t at the nominal angle) and the same read-outs of its states."""
    ph = quantize_phase(phase, 1200.0, FS_INT)
    n = int(dur_s * FS_INT)
    ref, xr = simulate_reference(model, table, speed_rpm=1200.0, load_nm=11.0, phase_rad=ph,
                                 n_samples=n + 1, fs_internal_hz=FS_INT, rtol=rtol,
                                 return_states=True)
    taps = design_antialias_fir(4, triangle=True)
    e = slice(40, -40)
    tri_ref = antialias_decimate(triangle_average(xr[:, 0], 1 / FS_INT), 4, taps)[e]
    out = []
    for s in (solver, *solvers):
        o = s.simulate(table, speed_rpm=1200.0, load_nm=11.0, phase_rad=[ph], n_steps=n + 1,
                       outputs=("accel", "pinion_y"))
        fast = o.accel[0]
        tri = antialias_decimate(triangle_average(o.pinion_y[0], 1 / FS_INT), 4, taps)[e]
        out.append((rel_rms(antialias_decimate(fast, 4)[e], antialias_decimate(ref, 4)[e]),
                    rel_rms(fast, ref), rel_rms(tri, tri_ref)))
    return out if solvers else out[0]


@pytest.mark.parametrize("fault", ["healthy", "broken"])
def test_fast_matches_reference_short(model, solver, tables, fault):
    # broken tooth enters mesh at angle 0: start 0.25 rad before it so the span contains it
    coarse = FastSolver(model, FS_INT, 1.2e9, kink_substeps=1)
    (err_dec, err_int, err_tri), (c_dec, _, _) = _compare(
        model, solver, tables[fault], 2 * np.pi - 0.25, 0.02, solvers=(coarse,))
    assert err_dec < 1e-3
    assert err_int < 1e-3
    # with the steps across tooth-pair entries/exits sub-stepped (default 8): measured 4e-6 / 1e-6
    assert max(err_dec, err_int, err_tri) < 3e-5
    # ... which is where nearly all the error of plain Magnus steps sat (measured 7e-4 / 4e-4)
    assert c_dec > 10 * err_dec


@pytest.mark.slow
@pytest.mark.parametrize("fault", ["healthy", "broken"])
def test_fast_matches_reference_0p1s(model, solver, tables, fault):
    err_dec, _, err_tri = _compare(model, solver, tables[fault], 2 * np.pi - 0.25, 0.1)
    assert err_dec < 1e-3
    assert max(err_dec, err_tri) < 3e-5


def test_prefix_products_match_loop():
    rng = np.random.default_rng(5)
    for n_p in (1, 7, 37, 64):
        a = rng.normal(0, 0.4, (n_p, 5, 5))
        q = prefix_products(a)
        ref = np.eye(5)
        for i in range(n_p):
            np.testing.assert_allclose(q[i], ref, rtol=1e-12, atol=1e-12)
            ref = a[i] @ ref
        np.testing.assert_allclose(q[n_p], ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("n_steps", "record_from"), [(3000, 100), (23000, 11000), (6000, 0),
                                                    (14 * 5120, 64000)])
def test_periodic_path_equals_lockstep(solver, tables, n_steps, record_from):
    """One-revolution maps + read-outs (5120 steps per revolution at 1200 rpm) vs stepping."""
    t = tables["broken"]
    phases = [0.1, 0.25, 2.0, 5.5, 2 * np.pi - 1e-4]  # 0.25 rad: missing tooth out of mesh
    loads = [11.0, 5.0, 20.0, 3.0, 11.0]
    outs = ("accel", "deflection", "pinion_y", "states")
    kw = dict(speed_rpm=1200.0, load_nm=loads, phase_rad=phases, n_steps=n_steps,
              record_from=record_from, outputs=outs)
    per = solver.simulate(t, method="periodic", **kw)
    step = solver.simulate(t, method="lockstep", **kw)
    auto = solver.simulate(t, **kw)
    for name in outs:
        p, s, a = getattr(per, name), getattr(step, name), getattr(auto, name)
        scale = np.abs(s).max(axis=1, keepdims=True)
        assert np.all(np.abs(p - s) <= 1e-9 * scale), name
        np.testing.assert_array_equal(a, p)
    assert per.bearing_states is None  # not asked for


def test_non_integer_period_falls_back_to_lockstep(solver, tables):
    kw = dict(speed_rpm=1234.5, load_nm=11.0, phase_rad=[0.3, 4.0], n_steps=2000)
    with pytest.raises(ValueError, match="whole number of steps per revolution"):
        solver.simulate(tables["healthy"], method="periodic", **kw)
    np.testing.assert_array_equal(solver.simulate(tables["healthy"], **kw).accel,
                                  solver.simulate(tables["healthy"], method="lockstep", **kw).accel)
    with pytest.raises(ValueError, match="method = 'rk4'"):
        solver.simulate(tables["healthy"], method="rk4", **kw)


def test_broken_start_out_of_mesh_settles(model, solver, tables):
    """A run that starts with the missing tooth in single contact (k_t = 0, no static
    equilibrium) starts from the equilibrium at mean k_t and settles like any other."""
    t = tables["broken"]
    zero = t.angle[:-1][t.k[:-1] == 0.0]
    phase = float(zero.mean())
    assert t.at(phase) == 0.0 and t.start_stiffness(phase) == pytest.approx(t.k_mean)
    with pytest.raises(ValueError, match="k_n_per_m = 0.0"):
        model.static_state(0.0)
    n_rev = int(FS_INT / 20)
    out = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[phase, 1.5],
                          n_steps=6 * n_rev, record_from=4 * n_rev, outputs=("accel", "states"))
    assert np.all(np.isfinite(out.states))
    # the mean pinion speed stays nominal (the impact itself swings it by ~1 % of Omega)
    assert np.abs(out.states[:, -n_rev:, 8].mean(axis=1)).max() < 1e-5 * 2 * np.pi * 20
    a = out.accel
    assert rel_rms(a[0, n_rev:], a[0, :n_rev]) < 1e-4  # periodic steady state
    # the two runs are the same periodic response shifted by their phase difference
    shift = int(round((1.5 - quantize_phase(phase, 1200.0, FS_INT)) / (2 * np.pi) * n_rev))
    assert rel_rms(np.roll(a[1], shift)[n_rev // 2:], a[0][n_rev // 2:]) < 1e-4


def test_triangle_average_closed_form():
    """tri-weighted mean of (sin w t)'' = -w^2 sinc^2(f h) sin(w t_n) exactly."""
    h = 1 / FS_INT
    t = np.arange(400) * h
    for f_hz in (380.0, 9000.0, 40000.0):
        w = 2 * np.pi * f_hz
        got = triangle_average(np.sin(w * t), h)
        ref = -(w**2) * np.sinc(f_hz * h) ** 2 * np.sin(w * t[1:-1])
        np.testing.assert_allclose(got, ref, rtol=1e-6, atol=1e-9 * w**2)


def test_triangle_compensated_fir():
    """sinc^2 pre-filter x FIR: flat to 1e-3 up to 10 kHz, -85 dB where it folds into the band."""
    taps = design_antialias_fir(4, triangle=True)
    assert taps.size % 2 == 1 and taps.size == design_antialias_fir(4).size + 2
    w, h = scipy.signal.freqz(taps, worN=16384, fs=FS_INT)
    mag = np.abs(h) * np.sinc(w / FS_INT) ** 2
    assert np.all(np.abs(mag[w <= 10000.0] - 1) < 1e-3)
    assert np.all(mag[w >= 25600.0 - 10000.0] < 10 ** (-85 / 20))
    # uncompensated, the droop at 10 kHz would be 3 %
    assert 1 - np.sinc(10000.0 / FS_INT) ** 2 == pytest.approx(0.031, abs=1e-3)


def test_healthy_output_has_only_mesh_harmonics(model, solver, tables):
    """The healthy k_t repeats every mesh period, so the steady response does: in one revolution
    (1280 samples, 20 Hz bins) every line that is not a mesh harmonic is an artefact.  The
    point-sampled y1'' folds its ~100 kHz content (k_t steps) onto shaft harmonics; the
    triangle-averaged output has double zeros there."""
    t = tables["healthy"]
    n_rev = int(FS_INT / 20)
    rec0 = 3 * n_rev
    out = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.7],
                          n_steps=rec0 + 3 * n_rev + 1, record_from=rec0 - 1,
                          outputs=("accel", "pinion_y"))
    taps_p, taps_t = design_antialias_fir(4), design_antialias_fir(4, triangle=True)
    point = antialias_decimate(out.accel[0, 1:-1], 4, taps_p)
    tri = antialias_decimate(triangle_average(out.pinion_y[0], 1 / FS_INT), 4, taps_t)
    f = np.fft.rfftfreq(1280, 1 / 25600.0)
    mesh = np.abs(f / 380.0 - np.round(f / 380.0)) < 1e-9
    low, band = (f > 0) & (f <= 2000.0), (f > 0) & (f <= 10000.0)
    ratios = []
    for x in (point, tri):
        spec = np.abs(np.fft.rfft(x[1280:2560]))
        ratios.append((spec[low & ~mesh].max() / spec[np.argmin(np.abs(f - 380.0))],
                       spec[band & ~mesh].max() / spec[band].max()))
    # point samples: the 180/200 Hz lines are as high as the mesh line (measured 0 dB)
    assert ratios[0][0] > 0.1
    # triangle average: measured -65 dB below the mesh line up to 2 kHz and -77 dB below the
    # strongest line (near 9.7 kHz) anywhere up to 10 kHz
    assert ratios[1][0] < 1e-3
    assert ratios[1][1] < 1e-3


def test_lockstep_batch_equals_single_runs(solver, tables):
    t = tables["crack"]
    phases = [0.1, 2.0, 5.5]
    loads = [11.0, 5.0, 20.0]
    batch = solver.simulate(t, speed_rpm=1200.0, load_nm=loads, phase_rad=phases, n_steps=3000,
                            record_from=100, outputs=("accel", "deflection"))
    for i, (p, ld) in enumerate(zip(phases, loads, strict=True)):
        one = solver.simulate(t, speed_rpm=1200.0, load_nm=ld, phase_rad=[p], n_steps=3000,
                              record_from=100, outputs=("accel", "deflection"))
        np.testing.assert_allclose(batch.accel[i], one.accel[0], rtol=1e-10, atol=1e-9)
        np.testing.assert_allclose(batch.deflection[i], one.deflection[0], rtol=1e-10)


def test_steady_state_speed_and_static_deflection(model, solver, tables):
    t = tables["healthy"]
    settle = model.settling_time_s(t.k_mean)
    n_rev = int(FS_INT / 20)
    rec0 = int(np.ceil(settle * FS_INT / n_rev)) * n_rev
    out = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.0], n_steps=rec0 + 2 * n_rev,
                          record_from=rec0, outputs=("accel", "deflection", "states"))
    a = out.accel[0]
    # steady state: the second revolution repeats the first
    assert rel_rms(a[n_rev:], a[:n_rev]) < 1e-4
    # the mean speeds stay nominal: pinion speed deviation averages to ~0 over a revolution
    omega = 2 * np.pi * 20
    assert abs(np.mean(out.states[0, :n_rev, 8])) < 1e-7 * omega
    # mean dynamic mesh deflection vs static deflection load / (R_b1 mean k_t)
    force = 11.0 / GearPair().base_radius_pinion_m
    static = force / t.k_mean
    mean_delta = np.mean(out.deflection[0])
    # quasi-static prediction: delta(t) = F / k_t(t), so its mean is F mean(1/k_t) (Jensen)
    assert mean_delta == pytest.approx(force * np.mean(1.0 / t.k[:-1]), rel=0.01)
    # against load / (R_b1 mean k_t) the difference is that Jensen gap, 5.6 % for this k_t
    assert mean_delta == pytest.approx(static, rel=0.06)


def test_antialias_fir_meets_spec():
    taps = design_antialias_fir(4)
    assert taps.size % 2 == 1
    w, h = scipy.signal.freqz(taps, worN=8192, fs=FS_INT)
    mag = np.abs(h)
    assert np.all(np.abs(mag[w <= 10000.0] - 1) < 1e-3)  # pass band to 10 kHz (= fs/2.56)
    assert np.all(mag[w >= 25600.0 - 10000.0] < 10 ** (-85 / 20))  # folds into the pass band
    # decimation keeps a 5 kHz tone exactly, aligned with the input samples
    n = np.arange(8192)
    x = np.sin(2 * np.pi * 5000.0 * n / FS_INT)
    y = antialias_decimate(x, 4, taps)
    np.testing.assert_allclose(y[100:-100], x[::4][100:-100], atol=1e-3)


def test_params_reject_non_finite_and_negative():
    with pytest.raises(ValueError, match="bearing_stiffness_n_per_m"):
        GearboxParams(bearing_stiffness_n_per_m=float("nan"))
    with pytest.raises(ValueError, match="mass_pinion_kg"):
        GearboxParams(mass_pinion_kg=-1.0)
    with pytest.raises(ValueError, match="coupling_damping"):
        GearboxParams(coupling_damping_n_m_s_per_rad=float("inf"))
    assert GearboxParams(bearing_damping_n_s_per_m=0.0).bearing_damping_n_s_per_m == 0.0


def test_settling_time_from_slowest_mode(model):
    # slowest decaying mode of the light set: 375.9 Hz, zeta 0.026 -> |Re| ~ 62 1/s (section 4)
    t = model.settling_time_s(8.86e8, time_constants=1.0)
    assert 1 / t == pytest.approx(61.5, rel=0.05)
    rec = GearboxModel(RECALLED)
    assert rec.settling_time_s(8.86e8, 1.0) < 1e-3  # recalled set settles in < 1 ms
