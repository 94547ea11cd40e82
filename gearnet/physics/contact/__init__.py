"""One-way, pair-by-pair tooth contact at the true angles: the default mesh of the simulator.

* :mod:`.model` - the contact model (:class:`~.model.ContactModel`, its settings and tables:
  extended/corner contact, tip relief, backlash, partial breakage, deviations) and its reference
  solver (``solve_ivp``);
* :mod:`.geometry` - corner-contact gaps of a tooth pair;
* :mod:`.splines` - the C2 cubic splines of the tables (coefficients, value and slope);
* :mod:`.fast` - the fast path's entry point and tables (numba, Dormand-Prince 5, up to 8 lanes);
* :mod:`.kernel` - the compiled kernel of the fast path.

Floor 3 of :mod:`gearnet.physics`: imports :mod:`..mesh`, :mod:`..sensing` and :mod:`..dynamics`.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "ContactModel": "gearnet.physics.contact.model",
    "ContactSettings": "gearnet.physics.contact.model",
    "ContactTables": "gearnet.physics.contact.model",
    "contact_tables": "gearnet.physics.contact.model",
    "simulate_contact_reference": "gearnet.physics.contact.model",
    "simulate_contact_batch": "gearnet.physics.contact.fast",
    "ContactRun": "gearnet.physics.contact.fast",
    "solver_is_compiled": "gearnet.physics.contact.fast",
    "corner_gaps_m": "gearnet.physics.contact.geometry",
}

__all__ = [
    "ContactModel", "ContactSettings", "ContactTables", "contact_tables", "simulate_contact_reference",
    "simulate_contact_batch", "ContactRun", "solver_is_compiled", "corner_gaps_m",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
