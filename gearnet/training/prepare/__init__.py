"""The data side of an experiment in steps, each a function of plain arguments or settings objects.

* :mod:`.settings` - :class:`~.settings.DataSettings`, :class:`~.settings.FeatureSettings`,
  :class:`~.settings.TaskSettings` and :class:`~.settings.PrepareSettings`: the ``data``,
  ``features`` and ``task`` groups of a config, validated once (errors name the key, the value
  and what was expected);
* :mod:`.store` - the store step: the signal store a run trains on (generated or imported when
  missing, refused when it was made with other settings);
* :mod:`.steps` - the steps on arrays: split, Fisher ranking and selection, scaling
  (:func:`~.steps.prepare_arrays`: features in, the model's inputs out; no config, no file).

:func:`gearnet.training.data.prepare_data` chains them; nothing here writes a file or prints.
"""

from .settings import DataSettings, FeatureSettings, PrepareSettings, TaskSettings
from .steps import (
           PreparedArrays,
           Selected,
           SplitResult,
           prepare_arrays,
           select_and_scale,
           split_data,
)
from .store import check_simulated_store, open_store, simulate_command

__all__ = ["DataSettings", "FeatureSettings", "TaskSettings", "PrepareSettings", "PreparedArrays", "Selected",
           "SplitResult", "prepare_arrays", "select_and_scale", "split_data", "open_store", "check_simulated_store",
           "simulate_command"]
