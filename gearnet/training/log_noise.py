"""Keep Lightning's output to what concerns the user of a training run.

* The progress bar is on only when stdout is a terminal (``trainer.enable_progress_bar: null``,
  the default): in a redirected log it writes one carriage-return line per epoch (~200 per run).
  ``true``/``false`` force it.
* :func:`quiet_lightning` silences, narrowly and by their exact message, three notices every
  ANFIS run printed that are not the user's business:

  - Lightning's advert "Tip: For seamless cloud logging ... litlogger" (an INFO log record);
  - "You defined a `validation_step` but have no `val_dataloader`. Skipping val loop." (runs
    without a validation carve-out, ``data.val_fraction=0``: intended);
  - torch's FutureWarning "`isinstance(treespec, LeafSpec)` is deprecated", raised inside
    Lightning's own code, nothing gearnet or its user can change.

  Every other warning and log record passes unchanged.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import warnings
from collections.abc import Iterator
from typing import IO

__all__ = ["SILENCED_WARNINGS", "SILENCED_LOG_MESSAGES", "LIGHTNING_LOGGERS", "progress_bar_enabled",
           "quiet_lightning"]

#: messages (regular expressions matched at the start, as ``warnings.filterwarnings`` does)
SILENCED_WARNINGS = (
    r"You defined a `validation_step` but have no `val_dataloader`",
    r"`isinstance\(treespec, LeafSpec\)` is deprecated",
)
#: substrings of Lightning INFO records dropped from its ``rank_zero`` logger
SILENCED_LOG_MESSAGES = ("try installing [litlogger]",)
LIGHTNING_LOGGERS = ("pytorch_lightning.utilities.rank_zero", "lightning.pytorch.utilities.rank_zero")


def progress_bar_enabled(setting: bool | str | None, stream: IO | None = None) -> bool:
    """``trainer.enable_progress_bar``: True/False as given; None or "auto": stdout is a terminal."""
    if setting is None or (isinstance(setting, str) and setting.lower() == "auto"):
        stream = sys.stdout if stream is None else stream
        isatty = getattr(stream, "isatty", None)
        return bool(isatty and isatty())
    if isinstance(setting, bool):
        return setting
    raise ValueError(f"trainer.enable_progress_bar={setting!r}: expected true, false or null (auto: on for a terminal)")


class _DropMessages(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(s in message for s in SILENCED_LOG_MESSAGES)


@contextlib.contextmanager
def quiet_lightning() -> Iterator[None]:
    """Within the block: the notices listed in the module docstring are dropped."""
    drop = _DropMessages()
    loggers = [logging.getLogger(name) for name in LIGHTNING_LOGGERS]
    for lg in loggers:
        lg.addFilter(drop)
    try:
        with warnings.catch_warnings():
            for message in SILENCED_WARNINGS:
                warnings.filterwarnings("ignore", message=message)
            yield
    finally:
        for lg in loggers:
            lg.removeFilter(drop)
