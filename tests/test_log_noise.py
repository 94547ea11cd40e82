"""Lightning's output in a training run (issue 13 item 16): no progress bar in redirected logs, no
litlogger advert, no notice about the intended missing validation loop, no LeafSpec warning."""

from __future__ import annotations

import io
import logging
import os
import subprocess
import sys
import warnings

import pytest
from test_train import synthetic_store  # noqa: F401  (module-scoped fixture)

from gearnet.training.log_noise import progress_bar_enabled, quiet_lightning


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_follows_the_terminal():
    assert progress_bar_enabled(None, _Tty()) is True
    assert progress_bar_enabled(None, io.StringIO()) is False
    assert progress_bar_enabled("auto", io.StringIO()) is False
    assert progress_bar_enabled(True, io.StringIO()) is True
    assert progress_bar_enabled(False, _Tty()) is False
    with pytest.raises(ValueError, match="trainer.enable_progress_bar='yes'"):
        progress_bar_enabled("yes")


def test_only_the_listed_notices_are_silenced(caplog):
    lg = logging.getLogger("pytorch_lightning.utilities.rank_zero")
    with caplog.at_level(logging.INFO, logger=lg.name), warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with quiet_lightning():
            lg.info("💡 Tip: For seamless cloud logging and experiment tracking, try installing [litlogger](x)")
            lg.info("GPU available: False, used: False")
            warnings.warn("You defined a `validation_step` but have no `val_dataloader`. Skipping val loop.",
                          UserWarning, stacklevel=1)
            warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated, use ...", FutureWarning, stacklevel=1)
            warnings.warn("something the user must see", UserWarning, stacklevel=1)
        lg.info("after: litlogger advert passes again, try installing [litlogger]")
    messages = [r.getMessage() for r in caplog.records]
    assert messages == ["GPU available: False, used: False",
                        "after: litlogger advert passes again, try installing [litlogger]"]
    assert [str(w.message) for w in seen] == ["something the user must see"]


def test_anfis_run_output_is_quiet(tmp_path, synthetic_store, repo_root):  # noqa: F811
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = subprocess.run(
        [sys.executable, str(repo_root / "train.py"), "debug=fast", "data=store", f"data.path={synthetic_store}",
         "data.val_fraction=0", "trainer.enable_progress_bar=null", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    both = res.stdout + res.stderr
    assert "test accuracy" in res.stdout  # the run's own result line is still there
    for noise in ("litlogger", "validation_step", "LeafSpec", "\r"):
        assert noise not in both, noise
