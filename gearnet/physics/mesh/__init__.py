"""The gear pair and its mesh, before anything moves.

* :mod:`.geometry` - the involute spur pair (:class:`~.geometry.GearPair`: teeth, module, face
  width, pressure angle; contact radius and height along the profile), masses of the blanks;
* :mod:`.stiffness` - time-varying mesh stiffness by the potential-energy method (Hertzian,
  bending, shear, axial compressive; optional Sainsot fillet foundation);
* :mod:`.faults` - the paper's pinion faults (broken tooth, root crack, chipped tooth, pitting,
  surface wear) as changes of the tooth's geometry and stiffness;
* :mod:`.deviations` - ISO 1328 manufacturing deviations per tooth and per gear (pitch, profile,
  runout), drawn for each physical gear set.

Floor 1 of :mod:`gearnet.physics` (docs/architecture.md): imports nothing of the other physics
sub-packages.
"""
