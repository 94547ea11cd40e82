"""Recorded signals: readers, windowing, import into the signal store, the SpectraQuest data set."""

from gearnet.io.importer import import_recordings, load_signals, read_manifest
from gearnet.io.readers import FORMATS, Recording, detect_format, read_recording
from gearnet.io.windowing import block_windows, extract_windows, hop_samples, window_starts

__all__ = [
    "FORMATS",
    "Recording",
    "block_windows",
    "detect_format",
    "extract_windows",
    "hop_samples",
    "import_recordings",
    "load_signals",
    "read_manifest",
    "read_recording",
    "window_starts",
]
