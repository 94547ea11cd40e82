"""Reading checkpoint files safely: ``torch.load(weights_only=True)`` with a fixed allow-list.

A ``.ckpt`` is a pickle, and a pickle can run code when it is loaded.  gearnet never unpickles a
checkpoint fully: :func:`safe_load_checkpoint` uses PyTorch's restricted unpickler
(``weights_only=True``), which builds only tensors, ``OrderedDict`` and plain Python values
(``dict``, ``list``, ``tuple``, ``str``, ``bytes``, numbers, ``bool``, ``None``), plus the few
NumPy types of :data:`NUMPY_SAFE_GLOBALS` (numeric, boolean and string arrays and scalars).  That
is everything Lightning writes into an ANFIS checkpoint (state dict, loop and callback state,
hyperparameters, the ``"gearnet"`` metadata) and everything a scikit-learn model checkpoint needs
(skops output as ``bytes``, arrays, lists, dicts, strings, numbers).  A file that needs any other
Python object is refused with the objects it names, and so is a file that is not a checkpoint at
all (random bytes, an HDF5 store, a text file): one :class:`ValueError` naming the file and what
was expected.

``torch`` is imported only when a file is actually loaded.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
from typing import Any

import numpy as np

from gearnet.utils.inputs import check_input_file, shown

__all__ = ["EXPECTED", "REQUIRED_KEYS", "MODEL_KEYS", "RULES_KEYS", "SIGNAL_MODEL_KEY", "SIGNAL_REQUIRED_KEYS",
           "numpy_safe_globals", "check_checkpoint_file", "safe_load_checkpoint", "describe_load_error",
           "load_checkpoint_payload", "validate_payload", "rate_known"]

EXPECTED = "expected a PyTorch checkpoint (.ckpt) written by gearnet's train.py"

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_ZIP_SIGNATURE = b"PK\x03\x04"

# numpy dtype classes an array in a checkpoint may have (no object arrays: their elements could
# be anything)
_NUMPY_DTYPE_CLASSES = (
    "BoolDType", "Float16DType", "Float32DType", "Float64DType",
    "Int8DType", "Int16DType", "Int32DType", "Int64DType",
    "UInt8DType", "UInt16DType", "UInt32DType", "UInt64DType", "StrDType",
)


def numpy_safe_globals() -> list:
    """The NumPy callables/classes the restricted unpickler may use to rebuild plain arrays.

    ``_reconstruct`` and ``scalar`` are listed under NumPy 2's module path and, for files written
    with NumPy 1.x, under ``numpy.core``.
    """
    import numpy as np

    try:
        from numpy._core.multiarray import _reconstruct, scalar
    except ImportError:  # pragma: no cover - NumPy 1.x
        from numpy.core.multiarray import _reconstruct, scalar
    allowed: list = [np.ndarray, np.dtype, _reconstruct, scalar,
                     (_reconstruct, "numpy.core.multiarray._reconstruct"),
                     (scalar, "numpy.core.multiarray.scalar"),
                     (_reconstruct, "numpy._core.multiarray._reconstruct"),
                     (scalar, "numpy._core.multiarray.scalar")]
    dtypes = getattr(np, "dtypes", None)
    if dtypes is not None:
        allowed += [getattr(dtypes, name) for name in _NUMPY_DTYPE_CLASSES if hasattr(dtypes, name)]
    return allowed


def _what_it_looks_like(path: pathlib.Path) -> str | None:
    """A short description of a file that is evidently not a checkpoint, else None."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if not head:
        return "it is empty"
    if head.startswith(_HDF5_SIGNATURE):
        return "it is an HDF5 file (a signal store?)"
    if head.startswith(_ZIP_SIGNATURE) or head[:1] == b"\x80":  # torch zip / legacy pickle
        return None
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return None
    return "it is a text file"


def check_checkpoint_file(path: str | os.PathLike) -> pathlib.Path:
    """Refuse a missing file, a folder, or a file that is evidently no checkpoint (empty, HDF5,
    text), from its first bytes and without importing torch (fast errors in the CLI)."""
    path = pathlib.Path(path)
    if path.is_dir():
        raise ValueError(f"checkpoint {path} is a folder; {EXPECTED}")
    check_input_file(path, "checkpoint")  # missing, a broken link or a link loop, a pipe: named
    looks = _what_it_looks_like(path)
    if looks is not None:
        raise ValueError(f"checkpoint {path}: not a checkpoint ({looks}); {EXPECTED}")
    return path


def safe_load_checkpoint(path: str | os.PathLike) -> Any:
    """The object stored in checkpoint ``path``, loaded without running any code from the file.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` (one line, naming the file
    and what was expected) for anything that is not a checkpoint of plain content.
    """
    path = check_checkpoint_file(path)

    import pickle
    import warnings

    import torch

    try:
        with torch.serialization.safe_globals(numpy_safe_globals()), warnings.catch_warnings():
            # random bytes can look like a pickle of an unknown protocol: the error below says it
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many types for a file that is not a checkpoint
        unsafe = re.findall(r"Unsupported global: GLOBAL (\S+)", str(exc))
        if isinstance(exc, pickle.UnpicklingError):
            unsafe = _unsafe_globals(path) or unsafe
        if unsafe:
            raise ValueError(
                f"checkpoint {path} refers to Python objects outside gearnet's allow-list "
                f"({', '.join(unsafe[:5])}); refused, because loading it would run code from the "
                f"file; {EXPECTED}"
            ) from None
        raise ValueError(f"checkpoint {path}: unreadable ({describe_load_error(exc)}); {EXPECTED}") from None


def _unsafe_globals(path: pathlib.Path) -> list[str]:
    """The globals a zip-format checkpoint names beyond the allow-list (without unpickling it)."""
    import torch

    try:
        with torch.serialization.safe_globals(numpy_safe_globals()):
            return list(torch.serialization.get_unsafe_globals_in_checkpoint(path))
    except Exception:  # noqa: BLE001 - legacy (non-zip) files: no listing, the caller says "unreadable"
        return []


def describe_load_error(exc: BaseException) -> str:
    """One line out of torch's (often multi-paragraph) load error: the error itself, in whole
    sentences, without torch's advice to allow-list globals or to load with ``weights_only=False``
    (which would run code from the file).

    Parameters
    ----------
    exc : BaseException
        What ``torch.load`` raised.

    Returns
    -------
    str
        The part after torch's ``WeightsUnpickler error:`` marker, or else the error's type and
        its first paragraph; in whole sentences, at most about 400 characters.

    Examples
    --------
    >>> describe_load_error(RuntimeError("Weights only load failed. Check the documentation of torch.load."))
    'RuntimeError: Weights only load failed.'
    >>> describe_load_error(EOFError())
    'EOFError'
    """
    text = str(exc).strip()
    marker = "WeightsUnpickler error:"
    if marker in text:  # the useful part follows this marker, after a paragraph of advice
        detail = " ".join(text.split(marker, 1)[1].strip().split("\n\n")[0].split())
        return f"not a pickle the restricted loader can read: {_sentences(detail) or 'no detail'}"
    first = " ".join(text.split("\n\n")[0].split()) if text else ""
    return f"{type(exc).__name__}: {_sentences(first)}" if first else type(exc).__name__


_ADVICE = ("add_safe_globals", "safe_globals(", "weights_only", "allowlist", "trusted source",
           "Re-running", "Please file an issue", "Check the documentation")


def _sentences(text: str, limit: int = 400) -> str:
    """``text`` without torch's advice sentences, at most ``limit`` characters, cut between words."""
    parts = [p for p in re.split(r"(?<=[.!?])\s+", text) if p and not any(a in p for a in _ADVICE)]
    out = " ".join(parts) if parts else text
    if len(out) > limit:
        out = out[:limit].rsplit(" ", 1)[0] + " ..."
    return out


# -- the gearnet payload of a checkpoint ------------------------------------------------------
REQUIRED_KEYS = (  # plus one model entry of MODEL_KEYS
    "channels",
    "mask",
    "feature_mean",
    "feature_scale",
    "class_names",
    "fs_hz",
    "segment_samples",
)
#: the model entry of a payload: an ANFIS layer dict, a skops-serialised scikit-learn model, or a
#: one-class model (task=novelty: ``HotellingT2.to_dict()``, with the alarm ``threshold``)
MODEL_KEYS = ("anfis", "sklearn", "oneclass")
#: what ``gearnet rules`` needs: the layer (names, scaling and classes are used where present)
RULES_KEYS: tuple[str, ...] = ()
#: the model entry of a signal model's payload (model=cnn_anfis / cnn: windows in, no indicator
#: selection; gearnet.deploy.signal_pipeline), and the keys its inference needs instead of REQUIRED_KEYS
SIGNAL_MODEL_KEY = "signal_model"
SIGNAL_REQUIRED_KEYS = ("channels", "class_names", "fs_hz", "segment_samples", SIGNAL_MODEL_KEY, "input",
                        "input_mean", "input_scale")


def load_checkpoint_payload(path: str | os.PathLike, required: tuple[str, ...] = REQUIRED_KEYS) -> dict[str, Any]:
    """The ``checkpoint["gearnet"]`` dict of a checkpoint file, checked by :func:`validate_payload`
    (``required``: the keys it must hold; predict and export need all of :data:`REQUIRED_KEYS`).

    The file is read by :func:`safe_load_checkpoint` (``torch.load`` with
    ``weights_only=True`` and a fixed allow-list; never a full unpickle).
    """
    path = pathlib.Path(path)
    ckpt = safe_load_checkpoint(path)
    if not isinstance(ckpt, dict) or "gearnet" not in ckpt:
        raise ValueError(
            f"checkpoint {path} has no 'gearnet' entry (expected an ANFIS checkpoint written by train.py)"
        )
    payload = ckpt["gearnet"]
    if isinstance(payload, dict) and SIGNAL_MODEL_KEY in payload:  # model=cnn_anfis / cnn
        missing = [k for k in SIGNAL_REQUIRED_KEYS if k not in payload]
        if missing:
            raise ValueError(f"checkpoint {path}: 'gearnet' entry lacks {missing}")
        return dict(payload)  # checked field by field by gearnet.deploy.signal_pipeline
    return validate_payload(payload, f"checkpoint {path}", required)


# -- validation: every field inference reads, checked once, here (predict, export, rules) -----------
def _fail(source: str, key: str, value: Any, expected: str) -> ValueError:
    text = shown(value)
    return ValueError(f"{source}: '{key}' = {text[:80] + ('...' if len(text) > 80 else '')}; expected {expected}")


def _names(source: str, payload: dict, key: str, min_len: int = 1) -> list[str]:
    value = payload.get(key)
    if (not isinstance(value, (list, tuple)) or len(value) < min_len
            or not all(isinstance(v, str) and v for v in value)):
        raise _fail(source, key, value, f"a list of at least {min_len} non-empty strings")
    twice = sorted({v for v in value if list(value).count(v) > 1})
    if twice:
        raise _fail(source, key, value, f"distinct names ({twice} appear more than once)")
    return list(value)


def _number(source: str, payload: dict, key: str, *, integer: bool = False, optional: bool = False):
    value = payload.get(key)
    if value is None and optional:
        return None
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok and integer:
        ok = isinstance(value, (int, np.integer))
    if not ok or not math.isfinite(float(value)) or float(value) <= 0:
        raise _fail(source, key, value, "a positive whole number" if integer else "a positive finite number")
    return int(value) if integer else float(value)


def _vector(source: str, payload: dict, key: str, n: int, *, positive: bool = False) -> np.ndarray:
    value = payload.get(key)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _fail(source, key, value, f"{n} numbers") from None
    if arr.shape != (n,) or not np.isfinite(arr).all() or (positive and not (arr > 0).all()):
        raise _fail(source, key, value, f"{n} finite numbers" + (" > 0" if positive else ""))
    return arr


def _mask(source: str, payload: dict, n_channels: int, n_per: int, feature_set: str) -> list[list[int]]:
    """The (channel, feature) pairs: integers (a 5.7 was truncated to 5), in range (a -1 wrapped
    to the last feature), distinct."""
    value = payload.get("mask")
    rows = list(value) if isinstance(value, (list, tuple)) else None
    if not rows or not all(isinstance(r, (list, tuple)) and len(r) == 2 for r in rows):
        raise _fail(source, "mask", value, "a non-empty list of [channel, feature] index pairs")
    for r in rows:
        if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in r):
            raise _fail(source, "mask", value, f"integer indices (found {list(r)!r})")
        c, j = int(r[0]), int(r[1])
        if not (0 <= c < n_channels and 0 <= j < n_per):
            raise _fail(source, "mask", value, f"channel indices in [0, {n_channels - 1}] and feature indices in "
                        f"[0, {n_per - 1}] (features.set={feature_set}); found [{c}, {j}]")
    pairs = [(int(c), int(j)) for c, j in rows]
    if len(set(pairs)) != len(pairs):
        raise _fail(source, "mask", value, "each [channel, feature] pair once")
    return [list(p) for p in pairs]


def _finite_state(source: str, entry: str, state: dict) -> None:
    import torch

    for name, t in state.items():
        if torch.is_tensor(t) and t.is_floating_point() and not bool(torch.isfinite(t).all()):
            n_bad = int((~torch.isfinite(t)).sum())
            raise ValueError(f"{source}: the {entry} parameter {name!r} holds {n_bad} non-finite value(s) "
                             "(NaN/inf): the model cannot predict; retrain or use another checkpoint")


def _gear(source: str, payload: dict[str, Any]):
    """The payload's gear settings (their shafts name the gear metrics), checked."""
    from gearnet.features.gear_metrics import GearSettings

    try:
        return GearSettings.from_mapping(payload.get("gear_settings"))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: 'gear_settings' {exc}") from None


def validate_payload(payload: Any, source: str = "checkpoint",
                     required: tuple[str, ...] = REQUIRED_KEYS) -> dict[str, Any]:
    """Check the ``"gearnet"`` entry of a checkpoint against itself before anything uses it.

    Types, ranges and lengths of every field inference reads (channels and class names distinct,
    mask indices integer and in range, feature names matching the mask, finite scaling, training
    statistics and model parameters, known indicator settings, a shaft speed the recording can
    resolve, ...).  ``required``: the keys that must be there (``gearnet rules`` needs fewer than
    predict and export); the others are checked where present.  Raises one ``ValueError`` naming
    ``source`` and the key; returns a copy.
    """
    from gearnet.features.feature_sets import FEATURE_SETS, feature_names

    if not isinstance(payload, dict):
        raise ValueError(f"{source}: the 'gearnet' entry is a {type(payload).__name__}; expected a dict of "
                         "inference metadata written by train.py")
    payload = dict(payload)
    missing = [k for k in required if k not in payload]
    if missing:
        raise ValueError(f"{source}: 'gearnet' entry lacks {missing}")
    models = [k for k in MODEL_KEYS if k in payload]
    if len(models) != 1:
        raise ValueError(f"{source}: the payload holds {len(models)} model entries {models}; expected one of "
                         f"{list(MODEL_KEYS)}")
    has = payload.__contains__
    channels = _names(source, payload, "channels") if has("channels") else None
    classes = _names(source, payload, "class_names", min_len=2) if has("class_names") else None
    fs_hz = _number(source, payload, "fs_hz") if has("fs_hz") else None
    if has("segment_samples"):
        _number(source, payload, "segment_samples", integer=True)
    feature_set = payload.get("feature_set") or "paper"
    if feature_set not in FEATURE_SETS:
        raise _fail(source, "feature_set", feature_set, f"one of {list(FEATURE_SETS)}")
    mode = payload.get("output_mode") or "classification"
    if mode not in ("classification", "regression"):
        raise _fail(source, "output_mode", mode, "'classification' or 'regression'")
    n_in = None
    if has("mask"):
        if channels is None:
            raise ValueError(f"{source}: 'gearnet' entry has a mask but no 'channels'")
        per = feature_names(feature_set, _gear(source, payload))
        mask = _mask(source, payload, len(channels), len(per), feature_set)
        n_in = len(mask)
        want = [f"{channels[c]}:{per[j]}" if len(channels) > 1 else per[j] for c, j in mask]
        # one channel kept of several candidates: the names say which ("a1:rms")
        named = [f"{channels[c]}:{per[j]}" for c, j in mask]
        names = payload.get("feature_names")
        if names and list(names) != want and list(names) != named:  # empty: names unknown (older checkpoints)
            raise _fail(source, "feature_names", names, f"the {n_in} names of the mask's features {want}")
    if "anfis" in payload:
        n_out = None if classes is None else len(classes) if mode == "classification" else 1
        n_in = _check_anfis(source, payload["anfis"], n_in, n_out)
    if "oneclass" in payload:
        n_in = _check_oneclass(source, payload, n_in)
    _check_features(source, payload, n_in)
    _check_settings(source, payload, feature_set, fs_hz)
    if mode == "regression" and classes is not None:
        from gearnet.models.targets import check_codes

        try:
            check_codes(payload.get("class_codes"), len(classes))
        except (TypeError, ValueError) as exc:
            raise _fail(source, "class_codes", payload.get("class_codes"), f"one code per class ({exc})") from None
    hashes = payload.get("training_sha256")
    if hashes is not None and (not isinstance(hashes, (list, tuple)) or not all(
            isinstance(h, str) and re.fullmatch(r"[0-9a-f]{64}", h) for h in hashes)):
        raise _fail(source, "training_sha256", hashes, "a list of SHA-256 hex digests of the training recordings")
    indices, stored = payload.get("channel_indices"), payload.get("store_channels")
    if stored:
        stored = _names(source, payload, "store_channels")
    if indices is not None and channels is not None:
        n_cols = len(stored) if stored else None
        if (not isinstance(indices, (list, tuple)) or len(indices) != len(channels)
                or not all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) and i >= 0
                           and (n_cols is None or i < n_cols) for i in indices)):
            raise _fail(source, "channel_indices", indices, f"{len(channels)} column indices "
                        + (f"in [0, {n_cols - 1}]" if n_cols else ">= 0"))
    return payload


def _check_features(source: str, payload: dict, n_in: int | None) -> None:
    """Names, scaling and training statistics of the ``n_in`` model inputs."""
    from gearnet.features.standardize import FeatureScaler

    names = payload.get("feature_names")
    if names and n_in is not None and (len(names) != n_in or not all(isinstance(v, str) for v in names)):
        raise _fail(source, "feature_names", names, f"{n_in} names, one per model input")
    if n_in is None:
        return
    mean = _vector(source, payload, "feature_mean", n_in) if "feature_mean" in payload else None
    if "feature_scale" in payload:
        _vector(source, payload, "feature_scale", n_in, positive=True)
    scaling = payload.get("scaling")
    if scaling is not None:
        try:
            scaler = FeatureScaler.from_state_dict(scaling)
        except (TypeError, KeyError, ValueError, AttributeError) as exc:
            raise _fail(source, "scaling", scaling, f"a feature scaling state ({exc})") from None
        arrays = [scaler.center_, scaler.scale_] + ([scaler.quantiles_] if scaler.quantiles_ is not None else [])
        if scaler.center_.shape != (n_in,) or not all(np.isfinite(a).all() for a in arrays) or (
                mean is not None and mean.shape != scaler.center_.shape):
            raise _fail(source, "scaling", {k: scaling.get(k) for k in ("kind", "center")},
                        f"{n_in} finite centres, scales (and quantiles)")
    stats = payload.get("feature_stats")
    if stats is not None:
        if not isinstance(stats, dict):
            raise _fail(source, "feature_stats", stats, "a dict with the training 'min', 'max' and 'std'")
        for k in ("min", "max", "std"):
            if k not in stats:
                raise _fail(source, "feature_stats", sorted(stats), f"the training statistics 'min', 'max' and "
                            f"'std' ('{k}' is missing)")
            _vector(source, stats, k, n_in)


def _check_settings(source: str, payload: dict, feature_set: str, fs_hz: float | None) -> None:
    """Indicator variants, gear settings and the shaft speed the gear metrics use."""
    from gearnet.features.gear_metrics import GearSettings, check_angle_grid
    from gearnet.features.indicators import IndicatorSettings

    settings = payload.get("indicator_settings")
    try:
        IndicatorSettings.from_mapping(settings if settings else None)
    except (TypeError, ValueError, AttributeError) as exc:
        raise _fail(source, "indicator_settings", settings, f"known indicator variants ({exc})") from None
    try:
        gear = GearSettings.from_mapping(payload.get("gear_settings"))
    except (TypeError, ValueError, AttributeError) as exc:
        raise _fail(source, "gear_settings", payload.get("gear_settings"), f"gear metric settings ({exc})") from None
    shaft = _number(source, payload, "shaft_hz", optional=True)
    if shaft is not None and feature_set != "paper" and fs_hz is not None:
        try:
            check_angle_grid(fs_hz, shaft, gear)
        except ValueError as exc:
            raise ValueError(f"{source}: 'shaft_hz' = {shaft:g}: {exc}") from None


def _check_oneclass(source: str, payload: dict, n_in: int | None) -> int:
    """The one-class entry rebuilds into a T^2 model of ``n_in`` inputs and the threshold is a
    finite number >= 0; returns its input count."""
    from gearnet.monitoring.oneclass import HotellingT2

    try:
        model = HotellingT2.from_dict(payload["oneclass"], f"{source}: 'oneclass'")
    except ValueError as exc:
        raise ValueError(str(exc)) from None
    if n_in is not None and model.n_features != n_in:
        raise ValueError(f"{source}: the one-class model takes {model.n_features} inputs, but the mask has {n_in}")
    thr = payload.get("threshold")
    if isinstance(thr, bool) or not isinstance(thr, (int, float)) or not math.isfinite(float(thr)) or thr < 0:
        raise _fail(source, "threshold", thr, "the alarm threshold of the one-class score, a finite number >= 0")
    return model.n_features


def _check_anfis(source: str, entry: Any, n_in: int | None, n_out: int | None) -> int:
    """The ANFIS entry rebuilds into a layer of the right size with finite parameters; returns
    its input count."""
    from gearnet.models.anfis.layer import ANFISLayer

    if (not isinstance(entry, dict) or not isinstance(entry.get("config"), dict)
            or not isinstance(entry.get("state"), dict)):
        raise ValueError(f"{source}: the 'anfis' entry is not a layer written by ANFISLayer.to_dict() (expected "
                         "a dict with 'config' and 'state')")
    needed = ("centres", "log_sigma", "consequents", "rule_mf")
    lacking = [k for k in needed if k not in entry["state"]]
    if lacking:
        raise ValueError(f"{source}: the 'anfis' state lacks {lacking} (expected the layer's parameters "
                         f"{list(needed)})")
    _finite_state(source, "ANFIS", entry["state"])
    try:
        layer = ANFISLayer.from_dict(entry)
    except (TypeError, ValueError, KeyError, RuntimeError, AttributeError) as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise ValueError(f"{source}: the 'anfis' entry does not rebuild into a layer ({type(exc).__name__}: "
                         f"{first[:200]})") from None
    if (n_in is not None and layer.n_inputs != n_in) or (n_out is not None and layer.n_outputs != n_out):
        raise ValueError(f"{source}: the ANFIS layer takes {layer.n_inputs} inputs and gives {layer.n_outputs} "
                         f"outputs, but the metadata has {n_in} features (mask) for {n_out} output(s) (classes)")
    return layer.n_inputs


def rate_known(payload: dict[str, Any]) -> bool:
    """Whether a checkpoint's ``fs_hz`` is a real rate: its ``fs_hz_known`` flag (copied from the
    training store's attribute), or for checkpoints written before the flag, any rate but the
    placeholder 1.0 Hz that gearnet stores for an unknown rate (``gearnet.io.spectraquest``)."""
    if payload.get("fs_hz_known") is not None:
        return bool(payload["fs_hz_known"])
    return float(payload["fs_hz"]) != 1.0
