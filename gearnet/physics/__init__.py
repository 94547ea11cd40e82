"""Gear physics: potential-energy mesh stiffness of a spur pair with the paper's pinion faults.

Public API::

    from gearnet.physics import GearPair, mesh_stiffness, make_fault, FAULT_NAMES
    curve = mesh_stiffness("crack", pair=GearPair(), points_per_rev=3600, foundation=False)
    curve.angle_rad, curve.k_n_per_m   # pinion angle (0 = faulty tooth enters mesh), k_t in N/m

See ``docs/stiffness.md`` for the formulas and the readings of the paper's equations.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "FAULT_NAMES": "gearnet.physics.mesh.faults",
    "BrokenTooth": "gearnet.physics.mesh.faults",
    "ChippedTooth": "gearnet.physics.mesh.faults",
    "Fault": "gearnet.physics.mesh.faults",
    "Healthy": "gearnet.physics.mesh.faults",
    "Pitting": "gearnet.physics.mesh.faults",
    "RootCrack": "gearnet.physics.mesh.faults",
    "SurfaceWear": "gearnet.physics.mesh.faults",
    "make_fault": "gearnet.physics.mesh.faults",
    "GearPair": "gearnet.physics.mesh.geometry",
    "MeshStiffness": "gearnet.physics.mesh.stiffness",
    "ToothPairStiffness": "gearnet.physics.mesh.stiffness",
    "mesh_stiffness": "gearnet.physics.mesh.stiffness",
    "tooth_pair_stiffness": "gearnet.physics.mesh.stiffness",
    "GearboxModel": "gearnet.physics.dynamics.model",
    "GearboxParams": "gearnet.physics.dynamics.model",
    "simulate_reference": "gearnet.physics.dynamics.model",
    "ContactModel": "gearnet.physics.contact.model",
    "ContactSettings": "gearnet.physics.contact.model",
    "simulate_contact_reference": "gearnet.physics.contact.model",
    "simulate_contact_batch": "gearnet.physics.contact.fast",
    "GeneratorConfig": "gearnet.physics.dataset.settings",
    "generate": "gearnet.physics.dataset.generator",
}

__all__ = [
    "FAULT_NAMES", "BrokenTooth", "ChippedTooth", "Fault", "Healthy", "Pitting", "RootCrack", "SurfaceWear",
    "make_fault", "GearPair", "MeshStiffness", "ToothPairStiffness", "mesh_stiffness", "tooth_pair_stiffness",
    "GearboxModel", "GearboxParams", "simulate_reference", "ContactModel", "ContactSettings",
    "simulate_contact_reference", "simulate_contact_batch", "GeneratorConfig", "generate",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
