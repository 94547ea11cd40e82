"""From the motion of the gear bodies to the signal an analyser records.

* :mod:`.acquisition` - the acquisition chain (triangle average, anti-alias FIR and decimation,
  measurement noise), the tachometer, the transmission path through the housing (modal model);
* :mod:`.background` - background vibration of an installation (shaft-order lines, broadband
  structure-borne vibration);
* :mod:`.sensors` - the sensors of an installation: which channels a store holds (the pinion, housing
  accelerometers through the path) and how each is read.

Floor 1 of :mod:`gearnet.physics` (docs/architecture.md): imports nothing of the other physics
sub-packages.
"""
