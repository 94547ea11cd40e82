"""GearnetPipeline and `gearnet predict` against a small checkpoint built here (no train.py)."""

from __future__ import annotations

import gzip
import json
import pathlib

import numpy as np
import pytest
import torch

from gearnet.cli import main

S = 256  # window length of the test checkpoint
STORE_CHANNELS = ["a1", "a2", "a3", "a4"]
CHANNELS = ["a1", "a2"]
MASK = [[0, 4], [0, 5], [1, 3]]  # a1 kurtosis, a1 crest factor, a2 RMS


def synth(n_samples: int, broken: bool, seed: int) -> np.ndarray:
    """Four-channel test-rig-like signal: noise + mesh tone; a broken tooth adds periodic impulses."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples)
    x = rng.normal(size=(n_samples, 4)) + np.sin(2 * np.pi * t / 37.0)[:, None]
    if broken:
        x[::61, 0] += 7.0
        x[:, 1] *= 1.6
    return x


def ref_features(windows: np.ndarray) -> np.ndarray:
    """numpy reference of the masked indicators for windows [n, 4 or 2, S] (model channels first)."""
    a1, a2 = windows[:, 0], windows[:, 1]
    d = a1 - a1.mean(1, keepdims=True)
    kurt = (d**4).mean(1) / (d**2).mean(1) ** 2  # biased, non-excess
    rms1 = np.sqrt((a1**2).mean(1))
    crest = np.abs(a1).max(1) / rms1
    rms2 = np.sqrt((a2**2).mean(1))
    return np.stack([kurt, crest, rms2], 1)


def ref_anfis(layer, X: np.ndarray) -> np.ndarray:
    """numpy first-order Sugeno ANFIS (Gaussian MFs, product t-norm) from the layer's parameters."""
    c = layer.centres.detach().numpy()
    sig = np.exp(layer.log_sigma.detach().numpy())
    rule_mf = layer.rule_mf.numpy()
    cons = layer.consequents.detach().numpy()  # [O, R, n+1]
    n = X.shape[1]
    mu = np.exp(-0.5 * ((X[:, :, None] - c[None]) / sig[None]) ** 2)  # [B, n, M]
    w = np.prod([mu[:, i, rule_mf[:, i]] for i in range(n)], axis=0)  # [B, R]
    wbar = w / w.sum(1, keepdims=True)
    xt = np.concatenate([X, np.ones((X.shape[0], 1))], 1)
    f = np.einsum("ork,bk->bor", cons, xt)
    return (f * wbar[:, None, :]).sum(-1)


def windows_of(x: np.ndarray, channels=(0, 1)) -> np.ndarray:
    n = x.shape[0] // S
    return np.stack([x[k * S : (k + 1) * S, list(channels)].T for k in range(n)])


def make_payload(output_mode: str = "classification") -> dict:
    """Fit a 3-input ANFIS (grid, 2 MFs) on synthetic windows by one least-squares step."""
    from gearnet.models.anfis.layer import ANFISLayer

    W = np.concatenate([windows_of(synth(40 * S, b, seed=10 + b)) for b in (0, 1)])
    y = np.repeat([0, 1], 40)
    F = ref_features(W)
    mean, scale = F.mean(0), F.std(0)
    X = (F - mean) / scale
    n_out = 2 if output_mode == "classification" else 1
    layer = ANFISLayer(3, n_out, n_mfs=2).init_from_data(X)
    Xt = torch.as_tensor(X)
    Phi = layer.design_matrix(Xt)
    if n_out == 2:
        T = torch.nn.functional.one_hot(torch.as_tensor(y), 2).double()
    else:
        T = torch.as_tensor([[2.0], [10.0]], dtype=torch.float64)[y]
    theta = torch.linalg.lstsq(Phi, T, driver="gelsd").solution  # [R*(n+1), O]
    with torch.no_grad():
        layer.consequents.copy_(theta.T.reshape(n_out, layer.n_rules, 4))
    return {
        "anfis": layer.to_dict(),
        "feature_names": ["a1:kurtosis", "a1:crest_factor", "a2:rms"],
        "channels": CHANNELS,
        "channel_indices": [0, 1],
        "store_channels": STORE_CHANNELS,
        "indicator_settings": {},
        "mask": MASK,
        "feature_mean": mean.tolist(),
        "feature_scale": scale.tolist(),
        "class_names": ["healthy", "broken"],
        "fs_hz": 1.0,
        "segment_samples": S,
        "output_mode": output_mode,
        "class_codes": [2.0, 10.0] if output_mode == "regression" else None,
        "task": "detection",
    }


def write_checkpoint(path: pathlib.Path, output_mode: str = "classification", **payload) -> pathlib.Path:
    torch.save({"state_dict": {}, "gearnet": {**make_payload(output_mode), **payload}}, path)
    return path


def write_csv_gz(path: pathlib.Path, x: np.ndarray, header: list[str] | None = STORE_CHANNELS) -> pathlib.Path:
    with gzip.open(path, "wt") as fh:
        if header:
            fh.write(",".join(header) + "\n")
        np.savetxt(fh, x, delimiter=",", fmt="%.17g")
    return path


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> pathlib.Path:
    """fs_hz 1.0 without fs_hz_known: an unknown rate, as in checkpoints trained on data=spectraquest."""
    return write_checkpoint(tmp_path_factory.mktemp("ckpt") / "best.ckpt")


@pytest.fixture(scope="module")
def rate_ckpt(tmp_path_factory) -> pathlib.Path:
    """The same model, trained at a known rate of 1000 Hz."""
    return write_checkpoint(tmp_path_factory.mktemp("ckpt") / "rate.ckpt", fs_hz=1000.0, fs_hz_known=True)


@pytest.mark.parametrize("mode", ["classification", "regression"])
def test_pipeline_matches_numpy_reference(tmp_path, mode):
    from gearnet.deploy.pipeline import GearnetPipeline

    pipe = GearnetPipeline.from_checkpoint(write_checkpoint(tmp_path / "c.ckpt", mode))
    payload = make_payload(mode)
    W = windows_of(synth(12 * S, True, seed=3)) + 0.0
    W = np.concatenate([W, windows_of(synth(12 * S, False, seed=4))])
    X = (ref_features(W) - np.array(payload["feature_mean"])) / np.array(payload["feature_scale"])
    out = ref_anfis(pipe.layer, X)
    if mode == "classification":
        e = np.exp(out - out.max(1, keepdims=True))
        ref = e / e.sum(1, keepdims=True)
    else:  # codes 2 and 10: s = 4
        z = -((out - np.array([2.0, 10.0])) ** 2) / (2 * 4.0**2)
        ref = np.exp(z - z.max(1, keepdims=True))
        ref /= ref.sum(1, keepdims=True)
    got = pipe.predict_proba(W)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert (got.argmax(1) == np.repeat([1, 0], 12)).mean() >= 0.9  # it also learned something


def test_predict_cli_lines_and_summary(tmp_path, ckpt, capsys):
    from gearnet.deploy.pipeline import GearnetPipeline

    xh, xb = synth(10 * S + 17, False, seed=5), synth(9 * S, True, seed=6)
    fh = write_csv_gz(tmp_path / "h30hz70.csv.gz", xh)
    fb = write_csv_gz(tmp_path / "b30hz70.csv.gz", xb)
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", str(fh), str(fb)]) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    assert len(lines) == 10 + 1 + 9 + 1
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    for x, f, n, lo in ((xh, fh, 10, 0), (xb, fb, 9, 11)):
        rows, summary = lines[lo : lo + n], lines[lo + n]
        ref = pipe.predict_proba(windows_of(x))  # independent windowing: k * S
        for k, r in enumerate(rows):
            assert r["file"] == str(f) and r["window"] == k and r["start_sample"] == k * S
            assert list(r["probabilities"]) == ["healthy", "broken"]
            np.testing.assert_allclose(list(r["probabilities"].values()), ref[k], atol=1e-12)
            assert r["prediction"] == ["healthy", "broken"][int(ref[k].argmax())]
        counts = {c: sum(r["prediction"] == c for r in rows) for c in ("healthy", "broken")}
        major = max(counts, key=counts.get)
        assert summary == {"file": str(f), "summary": {"windows": n, "majority": major,
                                                       "share": counts[major] / n, "counts": counts,
                                                       "out_of_range": 0, "sensor_fault": 0}}
    assert lines[10]["summary"]["majority"] == "healthy" and lines[-1]["summary"]["majority"] == "broken"


def test_predict_refuses_misfits(tmp_path, ckpt, rate_ckpt, capsys):
    x = synth(4 * S, False, seed=7)
    f = write_csv_gz(tmp_path / "r.csv.gz", x)
    at_rate = lambda *a: main(["predict", "--checkpoint", str(rate_ckpt), *map(str, a)])  # noqa: E731
    assert at_rate(f) == 2
    err = capsys.readouterr().err
    assert "stores no sampling rate; give it with --fs-hz (the checkpoint was trained at 1000 Hz)" in err
    assert at_rate("--fs-hz", "2000", f) == 2
    assert "sampling rate 2000 Hz does not fit the checkpoint, trained at 1000 Hz" in capsys.readouterr().err
    run = lambda *a: main(["predict", "--checkpoint", str(ckpt), *map(str, a)])  # noqa: E731
    short = write_csv_gz(tmp_path / "short.csv.gz", x[: S - 1])
    assert run("--fs-hz", "1", short) == 2
    err = capsys.readouterr().err
    assert "short.csv.gz: 255 samples, shorter than one window of the checkpoint (256 samples)" in err
    three = write_csv_gz(tmp_path / "xyz.csv.gz", x[:, :3], header=["x", "y", "z"])
    assert run("--fs-hz", "1", three) == 2
    err = capsys.readouterr().err
    assert "xyz.csv.gz: 3 columns ['x', 'y', 'z']; the checkpoint expects 2 channels ['a1', 'a2']" in err
    xn = x.copy()
    xn[300, 1] = np.nan
    nan = write_csv_gz(tmp_path / "nan.csv.gz", xn)
    assert run("--fs-hz", "1", nan) == 2
    assert "nan.csv.gz: non-finite values (NaN/inf) in channel 'a2' at samples 300..300" in capsys.readouterr().err
    # a bad file among good ones: skipped only when asked, reported, and exit status 3 (issue 13 item 11)
    assert run("--fs-hz", "1", "--skip-bad", f, nan) == 3
    cap = capsys.readouterr()
    assert "skipped" in cap.err and "nan.csv.gz" in cap.err and "1 of 2 file(s) skipped" in cap.err
    assert len(cap.out.splitlines()) == 4 + 1


def test_headerless_files_match_channels_by_position(tmp_path, ckpt, capsys):
    x = synth(3 * S, True, seed=8)
    named = write_csv_gz(tmp_path / "named.csv.gz", x)
    four = write_csv_gz(tmp_path / "four.csv.gz", x, header=None)  # store layout a1..a4
    two = tmp_path / "two.npy"
    np.save(two, x[:, :2])  # model layout a1, a2
    out = []
    for f in (named, four, two):
        assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", str(f)]) == 0
        out.append([json.loads(s)["probabilities"] for s in capsys.readouterr().out.splitlines()[:-1]])
    assert out[0] == out[1] == out[2]
    assert len(out[0]) == 3


def test_wav_rate_must_fit(tmp_path, rate_ckpt, capsys):
    import scipy.io.wavfile

    scipy.io.wavfile.write(tmp_path / "r.wav", 8000, (synth(2 * S, False, 9)[:, :2] * 1000).astype(np.int16))
    assert main(["predict", "--checkpoint", str(rate_ckpt), str(tmp_path / "r.wav")]) == 2
    assert "r.wav: sampling rate 8000 Hz does not fit the checkpoint" in capsys.readouterr().err


def test_bad_checkpoint(tmp_path):
    from gearnet.deploy.checkpoints import load_checkpoint_payload

    torch.save({"state_dict": {}}, tmp_path / "x.ckpt")
    with pytest.raises(ValueError, match="no 'gearnet' entry"):
        load_checkpoint_payload(tmp_path / "x.ckpt")
    payload = make_payload()
    del payload["mask"]
    torch.save({"gearnet": payload}, tmp_path / "y.ckpt")
    with pytest.raises(ValueError, match=r"lacks \['mask'\]"):
        load_checkpoint_payload(tmp_path / "y.ckpt")


def _published_txt(path: pathlib.Path, x: np.ndarray, speed_hz: float, fs_hz: float = 1000.0) -> pathlib.Path:
    """A headerless whitespace file of ``x``'s columns and a 10-per-revolution tachometer at ``speed_hz``."""
    t = np.arange(x.shape[0]) / fs_hz
    tacho = np.where(np.mod(t * speed_hz * 10, 1.0) < 0.3, 5.0, 0.0)
    np.savetxt(path, np.column_stack([x, tacho]), fmt="%.17g")
    return path


def test_predict_reads_files_as_the_checkpoint_was_trained_without_flags(tmp_path, capsys):
    """The checkpoint's ``recording`` (column names, tachometer, rate) replaces every flag; a flag
    overrides it; a file that does not fit is refused in one line; a speed outside the training
    speeds is flagged per window and warned about."""
    from gearnet.deploy.pipeline import GearnetPipeline

    rec = {"column_names": [*STORE_CHANNELS, "tacho"], "tacho_column": "tacho", "pulses_per_rev": 10,
           "fs_hz": 1000.0}
    ck = write_checkpoint(tmp_path / "rec.ckpt", fs_hz=1000.0, fs_hz_known=True, recording=rec,
                          training_speeds_hz=[5.0], tacho_pulses_per_rev=10)
    x = synth(6 * S, False, seed=7)
    seen = _published_txt(tmp_path / "seen.txt", x, 5.0)
    other = _published_txt(tmp_path / "other.txt", x, 8.0)
    assert main(["predict", "--checkpoint", str(ck), str(seen), str(other)]) == 0
    out = capsys.readouterr()
    lines = [json.loads(s) for s in out.out.splitlines()]
    rows = [r for r in lines if "window" in r]
    assert [(r["file"], r["window"]) for r in rows] == [(str(f), k) for f in (seen, other) for k in range(6)]
    ref = GearnetPipeline.from_checkpoint(ck).predict_proba(windows_of(x))  # the a1, a2 columns by name
    for r in rows:
        np.testing.assert_allclose(list(r["probabilities"].values()), ref[r["window"]], atol=1e-12)
        assert r["prediction"] == ["healthy", "broken"][int(ref[r["window"]].argmax())]
    np.testing.assert_allclose([r["speed_hz"] for r in rows], [5.0] * 6 + [8.0] * 6, rtol=0.01)
    assert [r["speed_unseen"] for r in rows] == [False] * 6 + [True] * 6
    warned = [s for s in out.err.splitlines() if "never saw this speed" in s]
    assert len(warned) == 1 and "other.txt: 6 of 6 windows at an input speed of 8 Hz" in warned[0]
    assert "training speeds [5] Hz" in warned[0]
    # a flag overrides the stored value: the tachometer by position
    assert main(["predict", "--checkpoint", str(ck), "--tacho-column", "4", str(seen)]) == 0
    assert [json.loads(s).get("speed_unseen") for s in capsys.readouterr().out.splitlines()][:6] == [False] * 6
    # what does not fit, in one line naming the file (exit status 2)
    four = tmp_path / "four.txt"
    np.savetxt(four, x, fmt="%.17g")
    errors = []
    for argv in ([str(four)], ["--fs-hz", "500", str(seen)], ["--strict", str(other)]):
        assert main(["predict", "--checkpoint", str(ck), *argv]) == 2
        errors.append(capsys.readouterr().err.strip().splitlines())
    assert errors[0] == [f"gearnet predict: error: {four}: 4 columns, but the checkpoint was trained on files of 5 "
                         "columns ['a1', 'a2', 'a3', 'a4', 'tacho']"]
    assert len(errors[1]) == 1 and "seen.txt: sampling rate 500 Hz does not fit the checkpoint, trained at 1000 Hz" \
        in errors[1][0]
    assert len(errors[2]) == 1 and "other.txt: 6 of 6 windows at an input speed of 8 Hz" in errors[2][0]
