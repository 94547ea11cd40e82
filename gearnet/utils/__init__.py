"""Small shared utilities with no gearnet dependency: atomic file outputs
(:mod:`gearnet.utils.atomic`) and termination signals as clean exits
(:mod:`gearnet.utils.interrupts`)."""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "atomic_path": "gearnet.utils.atomic",
    "atomic_text": "gearnet.utils.atomic",
    "output_stream": "gearnet.utils.atomic",
    "write_text": "gearnet.utils.atomic",
    "save_figure": "gearnet.utils.atomic",
    "check_output": "gearnet.utils.atomic",
    "remove_stale_temporaries": "gearnet.utils.atomic",
    "check_free_space": "gearnet.utils.atomic",
    "OutputExistsError": "gearnet.utils.atomic",
    "OutOfSpaceError": "gearnet.utils.atomic",
    "check_input_file": "gearnet.utils.inputs",
    "Terminated": "gearnet.utils.interrupts",
    "exit_on_termination": "gearnet.utils.interrupts",
    "raise_if_terminated": "gearnet.utils.interrupts",
    "pulses_from_signal": "gearnet.utils.pulses",
    "check_pulses": "gearnet.utils.pulses",
    "window_pulses": "gearnet.utils.pulses",
    "pulse_speed_hz": "gearnet.utils.pulses",
    "StageTimer": "gearnet.utils.timing",
    "stage": "gearnet.utils.timing",
    "lazy_exports": "gearnet.utils.lazy",
    "shown": "gearnet.utils.inputs",
}

__all__ = [
    "atomic_path", "atomic_text", "output_stream", "write_text", "save_figure", "check_output",
    "remove_stale_temporaries", "check_free_space", "OutputExistsError", "OutOfSpaceError",
    "check_input_file", "Terminated", "exit_on_termination", "raise_if_terminated", "pulses_from_signal",
    "check_pulses", "window_pulses", "pulse_speed_hz", "StageTimer", "stage", "lazy_exports", "shown",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
