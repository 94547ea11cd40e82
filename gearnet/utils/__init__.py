"""Small shared utilities with no gearnet dependency: atomic file outputs
(:mod:`gearnet.utils.atomic`) and termination signals as clean exits
(:mod:`gearnet.utils.interrupts`)."""
