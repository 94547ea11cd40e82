"""The speed-controlled drive (gearnet.physics.dynamics.drive) in the contact model: tuning against the
closed form of the symmetric optimum, the mean speed held over a 2 s run (the constant-torque
model coasts down), the torque limit in the compiled path and the reference alike, and the
energy balance with the drive's torque as a state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearnet.physics.contact.fast import simulate_contact_batch
from gearnet.physics.contact.model import (
    ContactModel,
    ContactSettings,
    contact_tables,
    simulate_contact_reference,
)
from gearnet.physics.dynamics.drive import TM, DriveSettings, drive_gains, drive_state_matrix
from gearnet.physics.dynamics.model import GearboxModel
from gearnet.physics.mesh.faults import make_fault
from gearnet.physics.mesh.geometry import GearPair

PAIR = GearPair()
FS = 102400.0


def _model(fault="healthy", **drive) -> ContactModel:
    return ContactModel(GearboxModel(), contact_tables(make_fault(fault), PAIR, ContactSettings()),
                        DriveSettings(**drive))


def test_symmetric_optimum_gains_and_closed_loop_poles():
    """Hand-worked: J = I_m + I_1 + (I_2 + I_b) (19/48 * r)^2 reflected to the motor; K_p = J w_c,
    K_i = K_p w_c / 2, T_sigma = 1 / (2 w_c).  The rigid loop's characteristic polynomial
    T_sigma J T_n s^3 + J T_n s^2 + K_p T_n s + K_p (T_n = K_p / K_i) has its roots at -w_c and
    w_c exp(+-j 120 deg) (a = 2); the full 14-state model with the flexible gearbox has its drive
    poles within 2 % of them, and every mode decays."""
    model = GearboxModel()
    p = model.params
    g = drive_gains(DriveSettings(drive_bandwidth_hz=20.0), model)
    j = p.inertia_motor_kg_m2 + p.inertia_pinion_kg_m2 + (p.inertia_gear_kg_m2 + p.inertia_load_kg_m2) * model.ratio**2
    wc = 2 * math.pi * 20.0
    assert g.inertia_kg_m2 == pytest.approx(j, rel=1e-12)
    assert g.kp == pytest.approx(j * wc, rel=1e-12)
    assert g.ki == pytest.approx(j * wc**2 / 2, rel=1e-12)
    assert g.tau_s == pytest.approx(1.0 / (2 * wc), rel=1e-12)
    tn = g.kp / g.ki
    roots = np.roots([g.tau_s * j * tn, j * tn, g.kp * tn, g.kp])
    np.testing.assert_allclose(np.sort(np.abs(roots)), wc, rtol=1e-9)
    np.testing.assert_allclose(np.sort(np.degrees(np.angle(roots))), [-120.0, 120.0, 180.0], atol=1e-6)
    lam = np.linalg.eigvals(drive_state_matrix(model, 4.5e8, g))
    for r in roots:
        assert np.min(np.abs(lam - r)) < 0.02 * wc
    assert np.all(lam.real[np.abs(lam) > 1.0] < 0)


@pytest.mark.parametrize("drive", ["speed_pi", "constant_torque"])
def test_mean_speed_over_a_2s_run(drive):
    """The speed-held model turns at its set speed: over 2 s after settling the mean pinion speed
    equals it within 1e-5 relative.  The constant, balanced torques of the former model pay the
    mesh, bearing and coupling losses from kinetic energy and coast down (~ -0.14 %/s)."""
    cm = _model(drive=drive)
    n = int(2.2 * FS)
    out = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.3], fs_hz=FS,
                                 n_steps=n, angles=(0, 256, n // 256))
    u1 = out.angles[0, :, 0]
    i0, i1 = int(0.2 * FS) // 256, int(2.2 * FS) // 256 - 1
    omega = 2 * math.pi * 20.0
    rel = (u1[i1] - u1[i0]) / ((i1 - i0) * 256 / FS) / omega  # (mean speed - set speed) / set speed
    if drive == "speed_pi":
        assert abs(rel) < 1e-5
    else:
        assert rel < -1e-3


def test_torque_limit_in_the_fast_path_and_the_reference():
    """With a torque limit below the load (5 N m against 11 N m) the motor torque falls to the
    limit through the torque loop's lag, the integrator stops and the gearbox decelerates; the
    compiled path follows solve_ivp through the saturation."""
    cm = _model(drive_torque_limit_nm=5.0)
    n = int(0.02 * FS)
    ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=0.2,
                                     n_samples=n, fs_hz=FS, method="LSODA", rtol=1e-10)
    fast = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.2], fs_hz=FS,
                                  n_steps=n, substeps=2, states=True).states[0]
    tau = cm.drive.tau_s
    t = np.arange(n) / FS
    np.testing.assert_allclose(ref[:, TM], 5.0 + 6.0 * np.exp(-t / tau), rtol=1e-6)
    assert np.ptp(ref[:, 12]) == 0.0  # the integrator holds while saturated
    assert ref[-1, 10] < -0.1  # decelerating (rad/s below the set speed)
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(fast - ref).max(axis=0) <= 2e-3 * scale)


def test_energy_balance_with_the_drive_acting():
    """E(t) - E(0) = work of the motor (the drive's torque state) and the brake - dissipation,
    while the drive pulls a run that starts 2 rad/s above its set speed back to it."""
    cm = _model("broken")
    fs, n, phase = 4 * FS, int(0.03 * 4 * FS), 0.05
    x0 = cm.static_state(phase, 11.0)
    x0[6 + 2:6 + 6] += 2.0 * np.array([1.0, cm.ratio, 1.0, cm.ratio])  # all shafts faster
    out = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[phase], fs_hz=fs,
                                 n_steps=n, states=True, x0=x0[None])
    x = out.states[0]
    t = np.arange(n) / fs
    terms = [cm.energy_terms(ti, xi, 2 * np.pi * 20.0, 11.0, phase) for ti, xi in zip(t, x, strict=True)]
    e = np.array([d.energy for d in terms])
    p_in = np.array([d.p_in for d in terms])
    p_diss = np.array([d.p_diss for d in terms])
    trap = lambda p: np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) / fs)])  # noqa: E731
    resid = (e - e[0]) - trap(p_in - p_diss)
    assert np.ptp(x[:, TM]) > 1.0  # the drive acts (N m; K_p x 2 rad/s = 1.4 N m)
    assert abs(e[-1] - e[0]) > 0.1  # it removes kinetic energy (J)
    assert np.abs(resid).max() < 1e-2 * trap(p_diss)[-1]


def test_bad_drive_settings():
    for kw, match in (({"drive": "servo"}, "physics.drive"),
                      ({"drive_bandwidth_hz": 0.0}, "drive_bandwidth_hz"),
                      ({"drive_bandwidth_hz": 5000.0}, "drive_bandwidth_hz"),
                      ({"drive_torque_limit_nm": -1.0}, "drive_torque_limit_nm")):
        with pytest.raises(ValueError, match=match):
            DriveSettings(**kw)


def test_a_load_the_drive_cannot_hold_is_refused_before_simulating():
    """A load above the drive's torque limit (210 N m: 1.5 x the 139.2 N m design load) used to
    fail deep in the tachometer code ("the angle must increase"); it is one line naming both keys,
    before anything runs.  The default load (half the design load) and the design load itself,
    each with +-10 % jitter, are held."""
    from gearnet.config import compose, simulation_settings
    from gearnet.physics.dataset.settings import GeneratorConfig

    def config(*overrides):
        return GeneratorConfig.from_config(*simulation_settings(compose(list(overrides))))

    with pytest.raises(ValueError, match=r"^data\.load_nm = 200 N m \(up to 220 N m with data\.load_jitter = 0\.1\) "
                                         r"is more than the drive can hold: its torque limit is "
                                         r"physics\.drive_torque_limit_nm = 210 N m"):
        config("data.load_nm=200")
    with pytest.raises(ValueError, match=r"up to 50 N m with data\.load_jitter = 0\)"):
        config("data.load_nm=50", "data.load_jitter=0", "physics.drive_torque_limit_nm=50")  # no headroom left
    assert config("data.load_nm=200", "physics.drive_torque_limit_nm=250").load_nm == 200.0
    assert config().load_nm == 69.6 and config("data.load_nm=139.2").load_nm == 139.2
    assert config("data.load_nm=250", "physics.drive=constant_torque").load_nm == 250.0  # no torque limit
