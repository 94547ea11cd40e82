# 6-DOF gearbox parameters (SI), PHYSICS_FACTS section 1.2, with the physically plausible
# "light" damping (bearing 1.8e3 N s/m, coupling 1 N m s/rad).  The recalled literature values
# (1.8e5 N s/m, 5e5 N m s/rad) are overdamped and extremely stiff: select them with
# physics=recalled.  docs/physics.md explains the choice.
name: light
mass_pinion_kg: 0.96
mass_gear_kg: 2.88
inertia_pinion_kg_m2: 4.3659e-4
inertia_gear_kg_m2: 8.3602e-3
inertia_motor_kg_m2: 0.0021
inertia_load_kg_m2: 0.0105
bearing_stiffness_n_per_m: 6.56e8
bearing_damping_n_s_per_m: 1.8e3
coupling_stiffness_n_m_per_rad: 4.4e4
coupling_damping_n_m_s_per_rad: 1.0
# Mesh damping c_t = mesh_damping_s x k_t (proportional, as the paper says).
mesh_damping_s: 0.6e-5
# Mesh-stiffness table: points per pinion revolution (400 per mesh period for 19 teeth).
stiffness_points_per_rev: 7600
# Solver steps per internal sample (1: 7e-4 relative RMS error vs solve_ivp at 1200 rpm).
substeps: 1
# GearPair overrides (gearnet.physics.GearPair fields, SI); {} = the paper's 19/48 pair.
gear: {}
# ---- tooth contact (gearnet.physics.contact.model, docs/physics.md) ----
# contact: one-way pair-by-pair contact at the true angles, extended/corner contact, backlash
# (default); linear: the paper's linear parametric mesh k_t(theta_nominal) (delta + mu delta').
mesh: contact
# Normal backlash j_bn (µm): ISO/TR 10064-2 minimum (2/3)(0.06 + 0.0005 a + 0.03 m) mm = 0.14 mm.
backlash_um: 140.0
# Design load (N m of pinion torque): the pair's rating in the manner of ISO 6336 at stated
# material limits and factors (case-carburised MQ steel, grade-6 industrial design factors;
# gearnet.physics.mesh.rating.rate_pair: contact-limited at 139.2 N m; docs/physics.md "Design
# load").  The tip relief below is designed for it; data.load_nm is the load a run works at.
design_load_nm: 139.2
# Tip relief on both members: none | linear | parabolic; amount at the tip (µm); length as a
# fraction of the active profile.  Designed for the design load (gearnet.physics.contact.relief,
# docs/physics.md "Tip relief"; tests/test_relief.py checks these values against the rule):
# amount C_a = delta_1 + f_pe = 8.10 µm (the single-pair deflection at 139.2 N m as this model
# computes it) + 8.55 µm (f_pt cos(alpha) of the grade-6 gear) = 16.65 µm; long relief, from the
# tip to the highest point of single-pair contact: (eps_a - 1) / eps_a = 0.3923 of the profile.
tip_relief_kind: linear
tip_relief_um: 16.65
tip_relief_length: 0.3923
# Dormand-Prince 5 steps of the compiled contact solver per internal sample (a step across which
# a pair touches or unloads is redone by halving, down to 1/256 of the step).
contact_substeps: 1
# ---- the drive (gearnet.physics.dynamics.drive, docs/physics.md "The drive"): contact mesh only ----
# speed_pi: a speed-controlled DC/servo drive, PI speed loop tuned by the symmetric optimum
# around a first-order torque loop, with a torque limit; the brake holds the load torque
# M2 = M1 R_b2 / R_b1.  constant_torque: the former balanced constant torques (the gearbox then
# coasts down, -0.14 %/s, paying the mesh and bearing losses from its kinetic energy).
# The linear mesh conserves the rigid-body momentum exactly and has no drive states.
drive: speed_pi
# Speed-loop crossover (Hz): an industrial DC or vector drive with encoder feedback; far below the
# first torsional mode (376 Hz).  Torque-loop time constant 1 / (2 x 2 pi x bandwidth) = 4 ms.
drive_bandwidth_hz: 20.0
# Torque limit of the motor (N m): a drive sized for the pair, 1.5 x the design load (its peak
# torque at 150 % current), so that it holds any load up to the design load with +-10 % jitter.
drive_torque_limit_nm: 210.0
