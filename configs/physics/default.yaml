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
