"""The 6-DOF torsional + vertical gearbox and what turns it.

* :mod:`.model` - the 6-DOF model (:class:`~.model.GearboxModel`, SI parameters), the paper's
  linear parametric mesh and its reference solver (``solve_ivp``);
* :mod:`.fast` - the fast path of the linear-mesh model (Magnus integrator), tested against the
  reference;
* :mod:`.drive` - the speed-controlled drive (PI speed loop, torque limit) and the brake.

Floor 2 of :mod:`gearnet.physics`: imports :mod:`..mesh` and :mod:`..sensing` only.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "GearboxParams": "gearnet.physics.dynamics.model",
    "GearboxModel": "gearnet.physics.dynamics.model",
    "StiffnessTable": "gearnet.physics.dynamics.model",
    "simulate_reference": "gearnet.physics.dynamics.model",
    "FastSolver": "gearnet.physics.dynamics.fast",
    "DriveSettings": "gearnet.physics.dynamics.drive",
    "DriveGains": "gearnet.physics.dynamics.drive",
    "drive_gains": "gearnet.physics.dynamics.drive",
}

__all__ = [
    "GearboxParams", "GearboxModel", "StiffnessTable", "simulate_reference", "FastSolver", "DriveSettings",
    "DriveGains", "drive_gains",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
