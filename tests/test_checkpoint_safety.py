"""Checkpoints are loaded with ``weights_only=True`` and an allow-list, never fully unpickled.

Covers issue 13 items 6 (a crafted checkpoint ran code in predict/export/rules through the
full-unpickle fallback) and 7 (random bytes, an HDF5 file or a text file given as a checkpoint
raised UnpicklingError / "error: 101" instead of a one-line message).
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch
from test_predict import make_payload, write_checkpoint

from gearnet.cli import main
from gearnet.deploy.checkpoints import safe_load_checkpoint


class _RunsCode:
    """Unpickling this calls ``exec`` on a statement that creates the sentinel file."""

    def __init__(self, sentinel):
        self.sentinel = str(sentinel)

    def __reduce__(self):
        return (exec, (f"open({self.sentinel!r}, 'w').write('code ran')",))


def _commands(ckpt, tmp_path):
    rec = tmp_path / "rec.npy"
    np.save(rec, np.zeros((600, 2)))
    return {
        "predict": ["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", str(rec)],
        "export": ["export", "--checkpoint", str(ckpt), "--out", str(tmp_path / "m.pt")],
        "rules": ["rules", str(ckpt)],
    }


@pytest.mark.parametrize("layout", ["torch_zip", "legacy_pickle"])
@pytest.mark.parametrize("command", ["predict", "export", "rules"])
def test_crafted_checkpoint_does_not_run_code(tmp_path, capsys, layout, command):
    """Defect 6: a checkpoint that failed the safe load was fully unpickled (arbitrary code)."""
    sentinel = tmp_path / "sentinel.txt"
    ckpt = tmp_path / "evil.ckpt"
    payload = {"state_dict": {}, "gearnet": {**make_payload(), "anfis": _RunsCode(sentinel)}}
    if layout == "torch_zip":
        torch.save(payload, ckpt)
    else:
        with open(ckpt, "wb") as fh:
            pickle.dump(payload, fh, protocol=2)
    rc = main(_commands(ckpt, tmp_path)[command])
    err = capsys.readouterr().err
    assert rc == 2
    assert not sentinel.exists(), "the checkpoint's code ran"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(ckpt) in lines[0], err
    assert "Traceback" not in err
    if layout == "torch_zip":  # the refused object is named by its full path
        assert "builtins.exec" in lines[0]
    assert "allow-list" in lines[0]
    # control: the file is live, a full unpickle does run its code
    if layout == "torch_zip":
        torch.load(ckpt, weights_only=False)
    else:
        with open(ckpt, "rb") as fh:
            pickle.load(fh)  # noqa: S301 - the point of the control
    assert sentinel.read_text() == "code ran"


def _h5_file(path):
    import h5py

    with h5py.File(path, "w") as f:
        f["x"] = np.arange(10.0)
    return path


@pytest.mark.parametrize("kind, says", [
    ("random", "expected a PyTorch checkpoint"),
    ("h5", "HDF5 file"),
    ("text", "text file"),
    ("empty", "empty"),
])
@pytest.mark.parametrize("command", ["predict", "export", "rules"])
def test_non_checkpoint_files_give_one_line(tmp_path, capsys, kind, says, command):
    """Defect 7: random bytes / an .h5 / a text file raised UnpicklingError or printed 'error: 101'."""
    ckpt = tmp_path / f"not_a_ckpt.{kind}"
    if kind == "random":
        ckpt.write_bytes(np.random.default_rng(13).bytes(4096))
    elif kind == "h5":
        _h5_file(ckpt)
    elif kind == "text":
        ckpt.write_text("epoch,loss\n101,0.5\n")
    else:
        ckpt.write_bytes(b"")
    rc = main(_commands(ckpt, tmp_path)[command])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(ckpt) in lines[0] and says in lines[0]
    assert "expected a PyTorch checkpoint (.ckpt)" in lines[0]


@pytest.mark.parametrize("zipfile", [True, False])
def test_plain_payloads_load(tmp_path, zipfile):
    """What model checkpoints hold (tensors, skops bytes, numpy arrays/scalars, str arrays, nested
    dicts/lists/tuples, numbers, None) passes the allow-list unchanged."""
    content = {
        "state_dict": {"w": torch.arange(3.0)},
        "gearnet": {
            "model_bytes": b"\x00skops\xff",
            "coef": np.arange(6.0).reshape(2, 3),
            "classes": np.array(["healthy", "broken"]),
            "n": np.int64(7), "x": np.float64(0.25), "mask32": np.zeros(3, np.float32),
            "flags": np.array([True, False]), "nested": {"a": [1, 2.5, "s", None, (1, 2)]},
        },
    }
    path = tmp_path / "plain.ckpt"
    torch.save(content, path, _use_new_zipfile_serialization=zipfile)
    got = safe_load_checkpoint(path)
    g, ref = got["gearnet"], content["gearnet"]
    assert g["model_bytes"] == ref["model_bytes"] and g["nested"] == ref["nested"]
    for key in ("coef", "classes", "flags", "mask32"):
        np.testing.assert_array_equal(g[key], ref[key])
        assert g[key].dtype == ref[key].dtype
    assert g["n"] == 7 and g["x"] == 0.25
    assert torch.equal(got["state_dict"]["w"], torch.arange(3.0))


def test_test_checkpoint_still_predicts(tmp_path):
    from gearnet.deploy.checkpoints import load_checkpoint_payload

    payload = load_checkpoint_payload(write_checkpoint(tmp_path / "ok.ckpt"))
    assert payload["class_names"] == ["healthy", "broken"]
