"""Type and range checks of the ``train.py`` settings that are used as numbers or lists.

Hydra passes command-line values through as given (``features.k=abc`` arrives as the string
``"abc"``), so without these checks a typo surfaces as ``int()``'s or ``float()``'s message deep in
the data pipeline, naming neither the key nor what was expected.  :func:`check_config` runs first
in :func:`gearnet.training.experiment.run` and raises one :class:`ValueError` naming the key, the
value and what is expected.  Checks that need the data (``features.k`` against the number of
candidates, ``data.test_loads`` against the loads in the store) stay where the data is known.
"""

from __future__ import annotations

import math
from typing import Any

from omegaconf import DictConfig, OmegaConf


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def _get(cfg: DictConfig, key: str) -> Any:
    node: Any = cfg
    for part in key.split("."):
        if node is None or not hasattr(node, "get"):
            return None
        node = node.get(part)
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _fail(key: str, value: Any, expected: str) -> ValueError:
    return ValueError(f"{key}={value!r}: expected {expected}")


def check_config(cfg: DictConfig) -> None:
    """Raise a ValueError naming the first ill-typed or out-of-range setting of ``cfg``."""
    k = _get(cfg, "features.k")
    if k is not None and not (_is_int(k) and k >= 1):
        raise _fail("features.k", k, "an integer >= 1 (the number of Fisher-selected features), "
                    "e.g. features.k=3, or null together with features.names")
    seed = _get(cfg, "seed")
    if not _is_int(seed):
        raise _fail("seed", seed, "an integer, e.g. seed=42")

    loads = _get(cfg, "data.test_loads")
    if loads is not None:
        if not isinstance(loads, list):
            raise _fail("data.test_loads", loads, "a list of loads (the store's load unit), e.g. "
                        "'data.test_loads=[20,60]', or [] for none")
        bad = [v for v in loads if not _is_number(v)]
        if bad:
            raise _fail("data.test_loads", loads, f"numbers only ({bad} are not), e.g. 'data.test_loads=[20,60]'")
    threshold = _get(cfg, "data.load_threshold")
    if threshold is not None and not _is_number(threshold):
        raise _fail("data.load_threshold", threshold, "a number (loads <= it train, > it test) or null")
    test_fraction = _get(cfg, "data.test_fraction")
    if test_fraction is not None and not (_is_number(test_fraction) and 0 < test_fraction < 1):
        raise _fail("data.test_fraction", test_fraction, "a number in (0, 1), e.g. 0.2")
    val_fraction = _get(cfg, "data.val_fraction")
    if val_fraction is not None and not (_is_number(val_fraction) and 0 <= val_fraction < 1):
        raise _fail("data.val_fraction", val_fraction, "a number in [0, 1), e.g. 0.1")

    epochs = _get(cfg, "trainer.max_epochs")
    if epochs is not None and not (_is_int(epochs) and epochs >= 1):
        raise _fail("trainer.max_epochs", epochs, "an integer >= 1")
    if _get(cfg, "model.kind") == "anfis":
        n_mfs = _get(cfg, "model.n_mfs")
        ok = (_is_int(n_mfs) and n_mfs >= 1) or (
            isinstance(n_mfs, list) and n_mfs and all(_is_int(m) and m >= 1 for m in n_mfs))
        if not ok:
            raise _fail("model.n_mfs", n_mfs, "an integer >= 1 (MFs per input) or a list of them")
        for key in ("model.lr", "model.initial_step"):
            v = _get(cfg, key)
            if v is not None and not (_is_number(v) and v > 0):
                raise _fail(key, v, "a number > 0")
        ridge = _get(cfg, "model.ridge")
        if ridge is not None and not (_is_number(ridge) and ridge >= 0):
            raise _fail("model.ridge", ridge, "a number >= 0 or null (the classifier default)")
    if _get(cfg, "model.kind") == "signal":
        _check_signal(cfg)


def _check_signal(cfg: DictConfig) -> None:
    """``model=cnn_anfis`` / ``model=cnn`` settings."""
    from gearnet.features.signal_inputs import INPUT_KINDS

    kind = _get(cfg, "model.input")
    if kind not in INPUT_KINDS:
        raise _fail("model.input", kind, f"one of {list(INPUT_KINDS)}")
    for key in ("model.lr",):
        v = _get(cfg, key)
        if not (_is_number(v) and v > 0):
            raise _fail(key, v, "a number > 0")
    for key in ("model.weight_decay", "model.dropout"):
        v = _get(cfg, key)
        if v is not None and not (_is_number(v) and v >= 0):
            raise _fail(key, v, "a number >= 0")
    dropout = _get(cfg, "model.dropout")
    if dropout is not None and not dropout < 1:
        raise _fail("model.dropout", dropout, "a number in [0, 1)")
    for key in ("model.batch_size", "model.n_features", "model.hidden"):
        v = _get(cfg, key)
        if v is not None and not (_is_int(v) and v >= 1):
            raise _fail(key, v, "an integer >= 1")
    hybrid = _get(cfg, "model.hybrid")
    if hybrid is not None and not isinstance(hybrid, bool):
        raise _fail("model.hybrid", hybrid, "true or false")
    if hybrid and _get(cfg, "model.name") != "cnn_anfis":
        raise _fail("model.hybrid", hybrid, "false: the least-squares step needs the ANFIS head of model=cnn_anfis")
    if _get(cfg, "model.name") == "cnn_anfis":
        n_mfs = _get(cfg, "model.n_mfs")
        ok = (_is_int(n_mfs) and n_mfs >= 1) or (
            isinstance(n_mfs, list) and n_mfs and all(_is_int(m) and m >= 1 for m in n_mfs))
        if not ok:
            raise _fail("model.n_mfs", n_mfs, "an integer >= 1 (MFs per learned feature) or a list of them")
        ridge = _get(cfg, "model.ridge")
        if ridge is not None and not (_is_number(ridge) and ridge >= 0):
            raise _fail("model.ridge", ridge, "a number >= 0 or null (0.1)")
