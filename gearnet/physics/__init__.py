"""Gear physics: potential-energy mesh stiffness of a spur pair with the paper's pinion faults.

Public API::

    from gearnet.physics import GearPair, mesh_stiffness, make_fault, FAULT_NAMES
    curve = mesh_stiffness("crack", pair=GearPair(), points_per_rev=3600, foundation=False)
    curve.angle_rad, curve.k_n_per_m   # pinion angle (0 = faulty tooth enters mesh), k_t in N/m

See ``docs/stiffness.md`` for the formulas and the readings of the paper's equations.
"""

from .mesh.faults import (
    FAULT_NAMES,
    BrokenTooth,
    ChippedTooth,
    Fault,
    Healthy,
    Pitting,
    RootCrack,
    SurfaceWear,
    make_fault,
)
from .mesh.geometry import GearPair
from .mesh.stiffness import MeshStiffness, ToothPairStiffness, mesh_stiffness, tooth_pair_stiffness

__all__ = [
    "FAULT_NAMES",
    "BrokenTooth",
    "ChippedTooth",
    "Fault",
    "GearPair",
    "Healthy",
    "MeshStiffness",
    "Pitting",
    "RootCrack",
    "SurfaceWear",
    "ToothPairStiffness",
    "make_fault",
    "mesh_stiffness",
    "tooth_pair_stiffness",
]
