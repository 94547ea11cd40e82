"""The gear pair and its mesh, before anything moves.

* :mod:`.geometry` - the involute spur pair (:class:`~.geometry.GearPair`: teeth, module, face
  width, pressure angle; contact radius and height along the profile), masses of the blanks;
* :mod:`.stiffness` - time-varying mesh stiffness by the potential-energy method (Hertzian,
  bending, shear, axial compressive; optional Sainsot fillet foundation);
* :mod:`.faults` - the paper's pinion faults (broken tooth, root crack, chipped tooth, pitting,
  surface wear) as changes of the tooth's geometry and stiffness;
* :mod:`.deviations` - ISO 1328 manufacturing deviations per tooth and per gear (pitch, profile,
  runout), drawn for each physical gear set;
* :mod:`.rating` - ISO 6336-style contact and root stress, and the torque the pair is rated for.

Floor 1 of :mod:`gearnet.physics` (docs/architecture.md): imports nothing of the other physics
sub-packages.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "GearPair": "gearnet.physics.mesh.geometry",
    "MeshStiffness": "gearnet.physics.mesh.stiffness",
    "ToothPairStiffness": "gearnet.physics.mesh.stiffness",
    "mesh_stiffness": "gearnet.physics.mesh.stiffness",
    "tooth_pair_stiffness": "gearnet.physics.mesh.stiffness",
    "FAULT_NAMES": "gearnet.physics.mesh.faults",
    "Fault": "gearnet.physics.mesh.faults",
    "Healthy": "gearnet.physics.mesh.faults",
    "BrokenTooth": "gearnet.physics.mesh.faults",
    "RootCrack": "gearnet.physics.mesh.faults",
    "ChippedTooth": "gearnet.physics.mesh.faults",
    "Pitting": "gearnet.physics.mesh.faults",
    "SurfaceWear": "gearnet.physics.mesh.faults",
    "make_fault": "gearnet.physics.mesh.faults",
    "ISO_GRADES": "gearnet.physics.mesh.deviations",
    "Iso1328Tolerances": "gearnet.physics.mesh.deviations",
    "iso1328_tolerances": "gearnet.physics.mesh.deviations",
    "UnitDeviations": "gearnet.physics.mesh.deviations",
    "draw_unit_deviations": "gearnet.physics.mesh.deviations",
}

__all__ = [
    "GearPair", "MeshStiffness", "ToothPairStiffness", "mesh_stiffness", "tooth_pair_stiffness",
    "FAULT_NAMES", "Fault", "Healthy", "BrokenTooth", "RootCrack", "ChippedTooth", "Pitting", "SurfaceWear",
    "make_fault", "ISO_GRADES", "Iso1328Tolerances", "iso1328_tolerances", "UnitDeviations",
    "draw_unit_deviations",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
