# Detection: healthy vs all faults merged.
name: detection
merge:
  healthy: [healthy]
  faulty: [broken, crack, chipped, pitting, wear]
