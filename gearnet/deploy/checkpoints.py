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

import os
import pathlib
import re
from typing import Any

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
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    if path.is_dir():
        raise ValueError(f"checkpoint {path} is a folder; {EXPECTED}")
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
    except pickle.UnpicklingError as exc:
        unsafe = _unsafe_globals(path) or re.findall(r"Unsupported global: GLOBAL (\S+)", str(exc))
        if unsafe:
            raise ValueError(
                f"checkpoint {path} refers to Python objects outside gearnet's allow-list "
                f"({', '.join(unsafe[:5])}); refused, because loading it would run code from the "
                f"file; {EXPECTED}"
            ) from None
        raise ValueError(f"checkpoint {path}: unreadable ({_reason(exc)}); {EXPECTED}") from None
    except Exception as exc:  # noqa: BLE001 - torch raises many types for a file that is not a checkpoint
        raise ValueError(f"checkpoint {path}: unreadable ({_reason(exc)}); {EXPECTED}") from None


def _unsafe_globals(path: pathlib.Path) -> list[str]:
    """The globals a zip-format checkpoint names beyond the allow-list (without unpickling it)."""
    import torch

    try:
        with torch.serialization.safe_globals(numpy_safe_globals()):
            return list(torch.serialization.get_unsafe_globals_in_checkpoint(path))
    except Exception:  # noqa: BLE001 - legacy (non-zip) files: no listing, the caller says "unreadable"
        return []


def _reason(exc: BaseException) -> str:
    """One line out of torch's (often multi-paragraph) load error."""
    text = str(exc).strip()
    marker = "WeightsUnpickler error:"
    if marker in text:  # the useful part follows this marker, after a paragraph of advice
        detail = " ".join(text.split(marker, 1)[1].strip().split("\n\n")[0].split())
        return f"not a pickle the restricted loader can read: {detail[:160] or 'no detail'}"
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first[:160]}" if first else type(exc).__name__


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
#: the model entry of a payload: an ANFIS layer dict, or a skops-serialised scikit-learn model
MODEL_KEYS = ("anfis", "sklearn")
#: the model entry of a signal model's payload (model=cnn_anfis / cnn: windows in, no indicator
#: selection; gearnet.deploy.signal_pipeline), and the keys its inference needs instead of REQUIRED_KEYS
SIGNAL_MODEL_KEY = "signal_model"
SIGNAL_REQUIRED_KEYS = ("channels", "class_names", "fs_hz", "segment_samples", SIGNAL_MODEL_KEY, "input",
                        "input_mean", "input_scale")


def load_checkpoint_payload(path: str | os.PathLike) -> dict[str, Any]:
    """The ``checkpoint["gearnet"]`` dict of a checkpoint file, checked for the keys inference needs.

    The file is read by :func:`safe_load_checkpoint` (``torch.load`` with
    ``weights_only=True`` and a fixed allow-list; never a full unpickle).
    """
    path = pathlib.Path(path)
    ckpt = safe_load_checkpoint(path)
    if not isinstance(ckpt, dict) or "gearnet" not in ckpt:
        raise ValueError(
            f"checkpoint {path} has no 'gearnet' entry (expected an ANFIS checkpoint written by train.py)"
        )
    payload = dict(ckpt["gearnet"])
    required = SIGNAL_REQUIRED_KEYS if SIGNAL_MODEL_KEY in payload else REQUIRED_KEYS
    missing = [k for k in required if k not in payload]
    if missing:
        raise ValueError(f"checkpoint {path}: 'gearnet' entry lacks {missing}")
    return payload


def rate_known(payload: dict[str, Any]) -> bool:
    """Whether a checkpoint's ``fs_hz`` is a real rate: its ``fs_hz_known`` flag (copied from the
    training store's attribute), or for checkpoints written before the flag, any rate but the
    placeholder 1.0 Hz that gearnet stores for an unknown rate (``gearnet.io.spectraquest``)."""
    if payload.get("fs_hz_known") is not None:
        return bool(payload["fs_hz_known"])
    return float(payload["fs_hz"]) != 1.0
