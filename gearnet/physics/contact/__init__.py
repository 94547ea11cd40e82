"""One-way, pair-by-pair tooth contact at the true angles: the default mesh of the simulator.

* :mod:`.model` - the contact model (:class:`~.model.ContactModel`, its settings and tables:
  extended/corner contact, tip relief, backlash, partial breakage, deviations) and its reference
  solver (``solve_ivp``);
* :mod:`.geometry` - corner-contact gaps of a tooth pair;
* :mod:`.fast` - the fast path's entry point and tables (numba, Dormand-Prince 5, up to 8 lanes);
* :mod:`.kernel` - the compiled kernel of the fast path.

Floor 3 of :mod:`gearnet.physics`: imports :mod:`..mesh`, :mod:`..sensing` and :mod:`..dynamics`.
"""
