"""The 6-DOF torsional + vertical gearbox and what turns it.

* :mod:`.model` - the 6-DOF model (:class:`~.model.GearboxModel`, SI parameters), the paper's
  linear parametric mesh and its reference solver (``solve_ivp``);
* :mod:`.fast` - the fast path of the linear-mesh model (Magnus integrator), tested against the
  reference;
* :mod:`.drive` - the speed-controlled drive (PI speed loop, torque limit) and the brake.

Floor 2 of :mod:`gearnet.physics`: imports :mod:`..mesh` and :mod:`..sensing` only.
"""
