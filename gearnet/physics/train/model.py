"""The gear train's equations of motion: its Python right-hand side (the reference), statics and
``solve_ivp`` run.

Degrees of freedom of a train of ``N`` stages (``3 N + 3``)::

    q = [y_p1, y_g1, ..., y_pN, y_gN,  u_0, ..., u_N,  u_m, u_b]

``y_pk``, ``y_gk`` (m): the pinion and the gear of stage ``k`` on their bearings, along the
stage's line of action; ``u_i`` (rad): the rotation of shaft ``i`` (taken rigid with its gears)
from its nominal rotation ``r_i (phase + Omega t)``, ``r_i = prod_{k <= i} R_b1k / R_b2k`` its
nominal speed over the input's; ``u_m``, ``u_b``: the motor and the brake.  The state is
``[q, q', z, T_m]`` (``6 N + 8`` entries): the drive of :mod:`gearnet.physics.dynamics.drive`
on the motor.  One stage gives the 6-DOF contact model's ``[y1, y2, u1, u2, um, ub]``.

Each mesh ``k`` is the one-way contact model of the single pair
(:meth:`gearnet.physics.contact.model.ContactModel.mesh_forces`, reused, not copied) seen at its
own pinion speed ``Omega_k = r_{k-1} Omega`` and phase ``r_{k-1} phase + mesh_phase_k``, with
its local coordinates ``(y_pk, y_gk, u_{k-1}, u_k)``: its pairs' forces act on its two bearings'
DOFs and its two shafts.  Bearings: ``k_r y + c_r y'`` per gear (its shaft's values);
couplings ``k_c``, ``c_c`` between motor and input shaft and between output shaft and brake;
motor torque ``T_m`` on ``u_m``; brake ``M_1 / r_N`` on ``u_b`` (``M_1 = load_nm`` on the input
shaft).

* :class:`TrainModel` - the model (:meth:`~TrainModel.rhs`, :meth:`~TrainModel.static_state`,
  bearing forces, shaft angles); built by :meth:`TrainModel.from_settings` or, for the single
  pair, :meth:`TrainModel.from_contact`.
* :func:`simulate_train_reference` - ``solve_ivp`` of :meth:`TrainModel.rhs`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..contact.model import ContactModel, contact_tables
from ..dynamics.drive import DriveGains, drive_derivatives, drive_initial_states, rigid_drive_gains
from ..dynamics.model import GearboxModel, GearboxParams
from ..mesh.faults import make_fault
from .settings import TrainSettings

__all__ = ["TrainModel", "simulate_train_reference"]


class TrainModel:
    """A gear train with one-way contact at every mesh; the Python (reference) implementation.

    Arguments its methods share: ``t`` (s), ``x`` (state, :attr:`n_state` entries), ``omega``
    (the input shaft's set speed, rad/s), ``load_nm`` (``M_1``, the input-shaft torque, N m),
    ``phase`` (the input shaft's angle at t = 0, rad), ``ecc`` (``[N, 4]``: each stage's
    ``(e1 m, phi1, e2 m, phi2)``; None: the model's), ``gear_offset`` (``[N]`` ints: each stage's
    gear tooth at mesh 0; None: zeros).
    """

    def __init__(self, meshes: Sequence[ContactModel], *, masses_kg, shaft_inertias_kg_m2,
                 bearing_stiffness_n_per_m, bearing_damping_n_s_per_m, inertia_motor_kg_m2: float,
                 inertia_load_kg_m2: float, coupling_stiffness_n_m_per_rad: float,
                 coupling_damping_n_m_s_per_rad: float, drive: DriveGains, ecc=None, mesh_phase_rad=None):
        self.meshes = list(meshes)
        n = self.n_stages = len(self.meshes)
        self.n_dof = 3 * n + 3
        self.n_state = 2 * self.n_dof + 2
        self.um, self.ub = 3 * n + 1, 3 * n + 2
        self.z, self.tm = 2 * self.n_dof, 2 * self.n_dof + 1
        speeds = [1.0]
        for cm in self.meshes:
            speeds.append(speeds[-1] * cm.ratio)
        self.speeds = np.array(speeds)  #: nominal speed of each shaft over the input's
        self.masses_kg = np.asarray(masses_kg, dtype=float).reshape(2 * n)
        self.shaft_inertias_kg_m2 = np.asarray(shaft_inertias_kg_m2, dtype=float).reshape(n + 1)
        self.kr = np.asarray(bearing_stiffness_n_per_m, dtype=float).reshape(2 * n)
        self.cr = np.asarray(bearing_damping_n_s_per_m, dtype=float).reshape(2 * n)
        self.kc, self.cc = float(coupling_stiffness_n_m_per_rad), float(coupling_damping_n_m_s_per_rad)
        self.mass = np.concatenate([self.masses_kg, self.shaft_inertias_kg_m2,
                                    [inertia_motor_kg_m2, inertia_load_kg_m2]])
        self.minv = 1.0 / self.mass
        self.k0 = self._structure(self.kr, self.kc)
        self.c0 = self._structure(self.cr, self.cc)
        self.drive = drive
        self.ecc = np.zeros((n, 4)) if ecc is None else np.asarray(ecc, dtype=float).reshape(n, 4)
        self.mesh_phase = np.zeros(n) if mesh_phase_rad is None else np.asarray(mesh_phase_rad, float).reshape(n)

    # -- construction --------------------------------------------------------------------------
    def _structure(self, bearing: np.ndarray, coupling: float) -> np.ndarray:
        n = self.n_stages
        m = np.zeros((self.n_dof, self.n_dof))
        m[np.arange(2 * n), np.arange(2 * n)] = bearing
        for i, j in ((2 * n, self.um), (3 * n, self.ub)):  # motor-input and output-brake couplings
            m[i, i] += coupling
            m[j, j] += coupling
            m[i, j] -= coupling
            m[j, i] -= coupling
        return m

    @classmethod
    def from_contact(cm_cls, cm: ContactModel) -> TrainModel:
        """The one-stage train of a single pair's contact model (its masses, inertias, bearings,
        couplings and drive): the same equations as ``cm`` (tests/test_gear_train.py)."""
        p = cm.model.params
        return cm_cls([cm], masses_kg=[p.mass_pinion_kg, p.mass_gear_kg],
                      shaft_inertias_kg_m2=[p.inertia_pinion_kg_m2, p.inertia_gear_kg_m2],
                      bearing_stiffness_n_per_m=[p.bearing_stiffness_n_per_m] * 2,
                      bearing_damping_n_s_per_m=[p.bearing_damping_n_s_per_m] * 2,
                      inertia_motor_kg_m2=p.inertia_motor_kg_m2, inertia_load_kg_m2=p.inertia_load_kg_m2,
                      coupling_stiffness_n_m_per_rad=p.coupling_stiffness_n_m_per_rad,
                      coupling_damping_n_m_s_per_rad=p.coupling_damping_n_m_s_per_rad, drive=cm.drive)

    @classmethod
    def from_settings(cls, settings: TrainSettings, rng: np.random.Generator | None = None) -> TrainModel:
        """The train of ``settings``: each stage's tables (its fault on its pinion, its contact
        settings, with ``iso_grade`` its gears' deviations drawn from ``rng``), masses from the
        geometry where not given, each shaft's inertia the sum of its gears' (where not given),
        the drive tuned for the rigid train seen at the motor."""
        from ..mesh.deviations import draw_unit_deviations

        n, rho = settings.n_stages, settings.density_kg_per_m3
        if settings.iso_grade is not None and rng is None:
            raise ValueError(f"physics.train.iso_grade = {settings.iso_grade}: drawing the gears' deviations "
                             f"needs a random generator (rng)")
        pairs = [st.pair() for st in settings.stages]
        masses, inertia = [], np.zeros(n + 1)
        for i, (st, pair) in enumerate(zip(settings.stages, pairs, strict=True)):
            masses += [st.mass_pinion_kg if st.mass_pinion_kg is not None else pair.disc_mass_kg("pinion", rho),
                       st.mass_gear_kg if st.mass_gear_kg is not None else pair.disc_mass_kg("gear", rho)]
            inertia[i] += pair.disc_inertia_kg_m2("pinion", rho)
            inertia[i + 1] += pair.disc_inertia_kg_m2("gear", rho)
        inertia = np.array([sh.inertia_kg_m2 if sh.inertia_kg_m2 is not None else j
                            for sh, j in zip(settings.shafts, inertia, strict=True)])
        kr = [settings.shafts[i + m].bearing_stiffness_n_per_m for i in range(n) for m in (0, 1)]
        cr = [settings.shafts[i + m].bearing_damping_n_s_per_m for i in range(n) for m in (0, 1)]
        ratios = [p.base_radius_pinion_m / p.base_radius_gear_m for p in pairs]
        speeds = np.cumprod([1.0, *ratios])
        j_rigid = (settings.inertia_motor_kg_m2 + float(np.sum(inertia * speeds**2))
                   + settings.inertia_load_kg_m2 * speeds[-1] ** 2)
        drive = rigid_drive_gains(settings.drive, j_rigid)
        meshes = []
        for i, (st, pair) in enumerate(zip(settings.stages, pairs, strict=True)):
            fault = make_fault("healthy" if st.fault == "eccentricity" else st.fault, pair=pair,
                               **({} if st.fault == "eccentricity" else dict(st.fault_params)))
            dev = None if settings.iso_grade is None else draw_unit_deviations(
                pair, settings.iso_grade, rng, key="physics.train.iso_grade")
            params = GearboxParams(mass_pinion_kg=masses[2 * i], mass_gear_kg=masses[2 * i + 1],
                                   inertia_pinion_kg_m2=inertia[i], inertia_gear_kg_m2=inertia[i + 1],
                                   bearing_stiffness_n_per_m=0.5 * (kr[2 * i] + kr[2 * i + 1]),
                                   mesh_damping_s=settings.mesh_damping_s)
            meshes.append(ContactModel(GearboxModel(params, pair),
                                       contact_tables(fault, pair, settings.stage_contact(i), dev), drive))
        return cls(meshes, masses_kg=masses, shaft_inertias_kg_m2=inertia, bearing_stiffness_n_per_m=kr,
                   bearing_damping_n_s_per_m=cr, inertia_motor_kg_m2=settings.inertia_motor_kg_m2,
                   inertia_load_kg_m2=settings.inertia_load_kg_m2,
                   coupling_stiffness_n_m_per_rad=settings.coupling_stiffness_n_m_per_rad,
                   coupling_damping_n_m_s_per_rad=settings.coupling_damping_n_m_s_per_rad, drive=drive,
                   ecc=[st.runout() for st in settings.stages],
                   mesh_phase_rad=[st.mesh_phase_rad for st in settings.stages])

    # -- indices -------------------------------------------------------------------------------
    def mesh_dofs(self, k: int) -> list[int]:
        """The DOFs of mesh ``k`` in the order of the single pair's ``(y1, y2, u1, u2)``."""
        n = self.n_stages
        return [2 * k, 2 * k + 1, 2 * n + k, 2 * n + k + 1]

    def _local(self, x: np.ndarray, k: int) -> np.ndarray:
        idx = self.mesh_dofs(k)
        xl = np.zeros(12)
        xl[:4] = x[idx]
        xl[6:10] = x[[self.n_dof + i for i in idx]]
        return xl

    def _runs(self, ecc, gear_offset):
        ecc = self.ecc if ecc is None else np.asarray(ecc, dtype=float).reshape(self.n_stages, 4)
        goff = np.zeros(self.n_stages, np.int64) if gear_offset is None else np.asarray(gear_offset).reshape(-1)
        return ecc, goff

    # -- the right-hand side (reference) ---------------------------------------------------------
    def generalized_force(self, t, x, omega, load_nm, phase, ecc=None, gear_offset=None):
        """``(gen [n_dof], forces)``: generalised forces on ``q`` (bearings, couplings, motor and
        brake, every mesh's pairs; N, N m) and per mesh ``(F [z1], F_back)`` [N]."""
        nd = self.n_dof
        ecc, goff = self._runs(ecc, gear_offset)
        q, v = x[:nd], x[nd:2 * nd]
        gen = -(self.k0 @ q) - (self.c0 @ v)
        gen[self.um] += x[self.tm]  # the motor's torque: a state of the drive
        gen[self.ub] -= load_nm / self.speeds[-1]  # the brake
        forces = []
        for k, cm in enumerate(self.meshes):
            g, f, fb = cm.mesh_forces(t, self._local(x, k), omega * self.speeds[k],
                                      phase * self.speeds[k] + self.mesh_phase[k], tuple(ecc[k]), int(goff[k]))
            gen[self.mesh_dofs(k)] += g
            forces.append((f, fb))
        return gen, forces

    def rhs(self, t, x, omega, load_nm, phase, ecc=None, gear_offset=None) -> np.ndarray:
        """``dx/dt [n_state]``: velocities, ``M^-1`` times :meth:`generalized_force`, the drive's
        integrator and motor-torque rates."""
        gen, _ = self.generalized_force(t, x, omega, load_nm, phase, ecc, gear_offset)
        dz, dtm, _ = drive_derivatives(self.drive, x, at=(self.n_dof + self.um, self.z, self.tm))
        return np.concatenate([x[self.n_dof:2 * self.n_dof], gen * self.minv, [dz, dtm]])

    def bearing_forces(self, x: np.ndarray) -> np.ndarray:
        """Force of each gear's bearing on the housing along its line of action [N]
        (``k_r y + c_r y'``), ``[..., 2 N]`` (pinion, gear of each stage) from states ``[..., n_state]``."""
        n2 = 2 * self.n_stages
        return self.kr * x[..., :n2] + self.cr * x[..., self.n_dof:self.n_dof + n2]

    def shaft_angles(self, t, x, omega, phase) -> np.ndarray:
        """True angle of each shaft [rad], ``r_i (phase + omega t) + u_i``, ``[..., N + 1]``."""
        n = self.n_stages
        t = np.asarray(t, dtype=float)[..., None]
        return self.speeds * (phase + omega * t) + x[..., 2 * n:3 * n + 1]

    def mesh_deflections(self, x: np.ndarray) -> np.ndarray:
        """Each mesh's deflection ``delta = R_b1 u_p - R_b2 u_g - y_p + y_g`` [m], ``[..., N]``."""
        out = []
        for k, cm in enumerate(self.meshes):
            yp, yg, up, ug = self.mesh_dofs(k)
            out.append(cm.rb1 * x[..., up] - cm.rb2 * x[..., ug] - x[..., yp] + x[..., yg])
        return np.stack(out, axis=-1)

    def energy_terms(self, t, x, omega, load_nm, phase, ecc=None, gear_offset=None):
        """``(energy J, p_in W, p_diss W)``: kinetic (absolute speeds) plus strain energy of the
        bearings, couplings, every mesh's pairs and back flank; the power of the motor and the
        brake; the power dissipated by bearings, couplings and mesh damping (the generalised
        forces derive from this energy: tests/test_gear_train.py holds the balance)."""
        nd = self.n_dof
        ecc, goff = self._runs(ecc, gear_offset)
        q, v = x[:nd], x[nd:2 * nd]
        nominal = np.zeros(nd)
        nominal[2 * self.n_stages:3 * self.n_stages + 1] = self.speeds
        nominal[self.um], nominal[self.ub] = 1.0, self.speeds[-1]
        speeds = omega * nominal + v
        energy = 0.5 * float(np.sum(self.mass * speeds**2)) + 0.5 * float(q @ self.k0 @ q)
        p_in = float(x[self.tm]) * speeds[self.um] - load_nm / self.speeds[-1] * speeds[self.ub]
        p_diss = float(v @ self.c0 @ v)
        for k, cm in enumerate(self.meshes):
            f, fb, pr = cm.pair_forces(t, self._local(x, k), omega * self.speeds[k],
                                       phase * self.speeds[k] + self.mesh_phase[k], tuple(ecc[k]), int(goff[k]))
            pos = pr.d > 0
            ds = np.where(pos, pr.d, 0.0)
            energy += 0.5 * float(np.sum(np.where(pos, pr.k * ds**2, 0.0)))
            p_diss += float(np.sum(np.where(pos, f - pr.k * ds, 0.0) * pr.dd))
            db = -pr.delta_e - cm.tables.backlash_m
            if db > 0:
                energy += 0.5 * cm.tables.k_back * db * db
                p_diss += (fb - cm.tables.k_back * db) * (-pr.ddelta)
        return energy, p_in, p_diss

    # -- linear analysis -----------------------------------------------------------------------
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies (Hz, ascending; the first the rigid-body 0) of the train
        linearised at each mesh's mean stiffness (its back-flank stiffness, the mean pair
        stiffness times the contact ratio)."""
        import scipy.linalg

        k = self.k0.copy()
        for m, cm in enumerate(self.meshes):
            w = np.zeros(self.n_dof)
            w[self.mesh_dofs(m)] = [-1.0, 1.0, cm.rb1, -cm.rb2]
            k += cm.tables.k_back * np.outer(w, w)
        lam = scipy.linalg.eigh(k, np.diag(self.mass), eigvals_only=True)
        return np.sqrt(np.clip(lam, 0.0, None)) / (2.0 * math.pi)

    def substeps_for(self, fs_hz: float, samples_per_mode: float = 10.0) -> int:
        """Fast-path steps per sample at ``fs_hz`` that hold ``samples_per_mode`` steps per period
        of the highest natural frequency (the single pair's rule: its 102.4 kHz holds 10.6 of its
        9.7 kHz mode; light gears on a train's input shaft raise it, docs/physics.md)."""
        return max(1, math.ceil(samples_per_mode * float(self.natural_frequencies_hz()[-1]) / fs_hz - 1e-9))

    def internal_factor_for(self, fs_out_hz: float, samples_per_mode: float = 10.0) -> int:
        """The least internal rate, as a whole multiple of an output rate ``fs_out_hz``, that holds
        ``samples_per_mode`` steps per period of the highest natural frequency at one step per
        sample (the generator's ``fs_internal = oversample x fs``; at least 2)."""
        need = samples_per_mode * float(self.natural_frequencies_hz()[-1]) / fs_out_hz
        return max(2, math.ceil(need - 1e-9))

    # -- statics -------------------------------------------------------------------------------
    def static_state(self, phase_rad: float, load_nm: float, gear_offset=None, ecc=None,
                     start: np.ndarray | None = None) -> np.ndarray:
        """A static state ``[q, 0, z, T_m]`` with the input shaft at ``phase_rad`` (``u_0 = 0``):
        Newton's method (central-difference Jacobian) on the train's own generalised forces
        (:meth:`generalized_force` at rest, ``T_m = M_1``) with the input shaft held: the motor
        puts ``M_1`` in, every shaft balances, and the brake takes what the meshes pass on (as
        the single pair's static state: with tip relief the torque ratio of a mesh is its
        instantaneous speed ratio, not ``R_b2 / R_b1``; docs/physics.md, "Gear trains").
        ``start``: the first iterate of ``q`` (default: each mesh's single-pair static solution at
        its nominal torque ``M_1 / r_{k-1}``, the other meshes rigid)."""
        nd, n = self.n_dof, self.n_stages
        x = np.zeros(self.n_state)
        x[self.z:] = drive_initial_states(self.drive, load_nm)
        q = self._static_start(phase_rad, load_nm, gear_offset, ecc) if start is None else np.array(start, float)
        q[2 * n] = 0.0
        scale = np.concatenate([np.full(2 * n, 1e-6), 1e-6 / self._radii(), [1e-4, 1e-4]])
        free = [i for i in range(nd) if i != 2 * n]
        balanced = [i for i in range(nd) if i != self.ub]

        def residual(qf):
            x[:nd] = 0.0
            x[free] = qf
            gen, _ = self.generalized_force(0.0, x, 0.0, load_nm, phase_rad, ecc, gear_offset)
            # the brake reacts what the meshes pass on; every other DOF balances
            return gen[balanced] / max(abs(load_nm), 1e-3)

        qf = q[free]
        sc = scale[free]
        r = residual(qf)
        for _ in range(60):
            jac = np.empty((qf.size, qf.size))
            for j in range(qf.size):
                h = 1e-4 * sc[j]
                e = np.zeros(qf.size)
                e[j] = h
                jac[:, j] = (residual(qf + e) - residual(qf - e)) / (2 * h)
            step = np.linalg.solve(jac, -r)
            lam = 1.0
            while True:  # backtracking: contact that opens or closes makes the forces kinked
                r_new = residual(qf + lam * step)
                if np.linalg.norm(r_new) < np.linalg.norm(r) or lam < 1e-4:
                    break
                lam *= 0.5
            qf = qf + lam * step
            r = r_new
            if np.all(np.abs(lam * step) < 1e-12 * sc) or np.linalg.norm(r) < 1e-12:
                break
        else:
            raise RuntimeError(f"TrainModel.static_state: no equilibrium found (residual {np.linalg.norm(r):.3g})")
        x[:nd] = 0.0
        x[free] = qf
        x[nd:2 * nd] = 0.0
        return x.copy()

    def _radii(self) -> np.ndarray:
        """A base radius of each shaft (its first gear's) [m]: the scale of its rotation."""
        r = [cm.rb1 for cm in self.meshes] + [self.meshes[-1].rb2]
        return np.array(r)

    def _static_start(self, phase_rad, load_nm, gear_offset, ecc) -> np.ndarray:
        """Each mesh's single-pair static deflection at its nominal torque, bearings and couplings
        in equilibrium with its nominal force: the first Newton iterate of :meth:`static_state`."""
        n = self.n_stages
        ecc, goff = self._runs(ecc, gear_offset)
        q = np.zeros(self.n_dof)
        for k, cm in enumerate(self.meshes):
            torque = load_nm / self.speeds[k]
            th = phase_rad * self.speeds[k] + self.mesh_phase[k] + q[2 * n + k]
            delta = cm.static_deflection(th, torque, int(goff[k]), tuple(ecc[k]))
            f = torque / cm.rb1
            q[2 * k], q[2 * k + 1] = f / self.kr[2 * k], -f / self.kr[2 * k + 1]
            q[2 * n + k + 1] = (cm.rb1 * q[2 * n + k] - q[2 * k] + q[2 * k + 1] - delta) / cm.rb2
        q[self.um] = q[2 * n] + load_nm / self.kc
        q[self.ub] = q[3 * n] - load_nm / self.speeds[-1] / self.kc
        return q


def simulate_train_reference(tm: TrainModel, *, speed_rpm: float, load_nm: float, phase_rad: float,
                             n_samples: int, fs_hz: float, ecc=None, gear_offset=None, method: str = "Radau",
                             rtol: float = 1e-9, atol=None, max_step: float | None = None,
                             x0: np.ndarray | None = None, naive: bool = False) -> np.ndarray:
    """Integrate :meth:`TrainModel.rhs` with ``scipy.integrate.solve_ivp``; the states at
    ``t = n / fs_hz``, ``[n_samples, n_state]``.  Tight reference: Radau, ``rtol=1e-9``, ``atol``
    1e-14 m / 1e-12 rad, 1e-9 / 1e-7 for their rates, ``max_step`` a quarter sample (as the single
    pair's).  ``naive=True``: BDF at scipy's default tolerances (the benchmark's baseline)."""
    import scipy.integrate

    omega = 2 * math.pi * speed_rpm / 60.0
    if x0 is None:
        x0 = tm.static_state(phase_rad, load_nm, gear_offset, ecc)
    x0 = np.asarray(x0, dtype=float).reshape(tm.n_state)
    t_eval = np.arange(n_samples) / fs_hz

    def f(t, x):
        return tm.rhs(t, x, omega, load_nm, phase_rad, ecc, gear_offset)

    if naive:
        sol = scipy.integrate.solve_ivp(f, (0.0, t_eval[-1]), x0, method="BDF", t_eval=t_eval)
    else:
        if atol is None:
            n = tm.n_stages
            q = np.concatenate([np.full(2 * n, 1e-14), np.full(n + 3, 1e-12)])
            atol = np.concatenate([q, np.where(q < 1e-13, 1e-9, 1e-7), [1e-12, 1e-9]])
        sol = scipy.integrate.solve_ivp(f, (0.0, t_eval[-1]), x0, method=method, t_eval=t_eval, rtol=rtol,
                                        atol=atol, max_step=max_step if max_step else 0.25 / fs_hz)
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol.y.T
