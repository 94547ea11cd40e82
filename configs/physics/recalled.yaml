# The damping values as recalled from Wu, Zuo & Parey (2008) / Bartelmus (2001): overdamped
# bearings (zeta ~ 3.6) and locked-dashpot couplings (eigenvalues to ~1.4e9 1/s).  Extremely stiff;
# the exponential solver stays stable but needs 8 substeps for < 1e-3 error (docs/physics.md).
defaults:
  - default
  - _self_
name: recalled
bearing_damping_n_s_per_m: 1.8e5
coupling_damping_n_m_s_per_rad: 5.0e5
substeps: 8
