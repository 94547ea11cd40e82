"""`gearnet transfer` (train on a simulated store only, test on recordings) and the per-channel
twin-vs-rig table of `gearnet twin compare --twin`, on tiny made-up data.

A fake "simulated" store and a fake recording folder (SpectraQuest names) are built from the same
two signal families, healthy = a tone, broken = the tone plus one impulse per revolution: the
twin-trained detector must then score 1.0 on every load, and a store whose classes are swapped
must score 0.0 (so the score is the recording's, not a constant); per-load majority rates and
confusion matrices are checked by hand.
"""

from __future__ import annotations

import gzip
import json
import re

import numpy as np
import pytest

from gearnet.store import SignalStoreWriter

FS, W, SHAFT = 12_800.0, 1024, 25.0


def signal(kind: str, n: int, rng, fs: float = FS, shaft: float = SHAFT) -> np.ndarray:
    t = np.arange(n) / fs
    # mesh order 32 and its harmonics, weak shaft lines: what transfer's speed estimate reads (a lone
    # tone has no shaft speed to find, and the recordings' speeds are checked against the twin's)
    x = sum(a * np.sin(2 * np.pi * h * 32 * shaft * t) for h, a in ((1, 1.0), (2, 0.5), (3, 0.3), (4, 0.2)))
    x += 0.1 * np.sin(2 * np.pi * shaft * t) + 0.05 * np.sin(4 * np.pi * shaft * t) + 0.3 * rng.standard_normal(n)
    if kind == "broken":
        x[(np.arange(n) % int(fs / shaft)) == 7] += 12.0  # an impact per revolution
    return x


def make_store(path, swap=False, seed=0):
    rng = np.random.default_rng(seed)
    attrs = {"kind": "simulated", "generator_yaml": "gear: {teeth_pinion: 32}\n"}
    with SignalStoreWriter(path, fs_hz=FS, class_names=["healthy", "broken"], channel_names=["a1", "a2"],
                           segment_samples=W, attrs=attrs, overwrite=True) as w:
        for run in range(8):
            label = run % 2
            kind = ["healthy", "broken"][label ^ int(swap)]
            x = np.stack([signal(kind, 4 * W, rng), signal(kind, 4 * W, rng)]).reshape(2, 4, W)
            w.append(x.transpose(1, 0, 2).astype(np.float32), label=label, fault=kind, severity="{}",
                     run_id=run, speed_rpm=np.full(4, SHAFT * 60), load_nm=1.0,
                     start_sample=np.arange(4) * W, source=f"run{run}")


def make_recordings(root, seed=1, fs=FS, shaft=SHAFT):
    """Recordings named like SpectraQuest's (h25hz0: healthy, 25 Hz, load 0 %), sampled at ``fs``."""
    rng = np.random.default_rng(seed)
    root.mkdir()
    for tag, kind in (("h", "healthy"), ("b", "broken")):
        for load, n_win in ((0, 6), (50, 9)):
            n = int(n_win * W * fs / FS)
            x = np.stack([signal(kind, n, rng, fs, shaft), signal(kind, n, rng, fs, shaft)])
            with gzip.open(root / f"{tag}{shaft:g}hz{load}.csv.gz", "wt") as fh:
                fh.write("a1,a2\n")
                np.savetxt(fh, x.T, fmt="%.5g", delimiter=",")


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("transfer")
    make_store(tmp / "sim.h5")
    make_store(tmp / "swapped.h5", swap=True)
    make_recordings(tmp / "real")
    return tmp


def test_transfer_scores_every_load_per_model_and_channel(data):
    from gearnet.cli import main

    out = data / "out"
    assert main(["transfer", "--sim", str(data / "sim.h5"), "--real", str(data / "real"), "--out", str(out),
                 "--models", "svm,knn", "--k", "2"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["loads"] == [0.0, 50.0] and m["channels"] == ["a1", "a2"]
    for key in ("svm/a1", "svm/a2", "knn/a1", "knn/a2"):
        twin = m["twin"][key]
        assert twin["mean_balanced_accuracy"] == 1.0
        assert twin["per_load"]["50"]["confusion_matrix"] == [[9, 0], [0, 9]]
        assert m["real"][key]["mean_balanced_accuracy"] >= 0.8  # trained on the other load (12-18 windows)
    # majority rate per load: 6 + 6 windows at 0 %, both classes alike
    assert m["twin"]["svm/a1"]["per_load"]["0"]["majority_rate"] == 0.5
    d = m["directions"]["a1"]
    i = m["feature_names"].index("crest_factor")
    assert d["twin"][i] > 2 and d["real"][i] > 2  # an impact raises the crest factor on both
    assert "same" in (out / "directions.md").read_text()
    md = (out / "transfer.md").read_text()
    assert "| twin | svm | a1 |" in md and "majority rate" in md and "session" in md
    # the same chain on a store whose classes are swapped calls every window the wrong class
    out2 = data / "out2"
    assert main(["transfer", "--sim", str(data / "swapped.h5"), "--real", str(data / "real"),
                 "--out", str(out2), "--models", "knn", "--no-real-trained"]) == 0
    m2 = json.loads((out2 / "metrics.json").read_text())
    assert m2["twin"]["knn/a1"]["mean_balanced_accuracy"] == 0.0 and m2["real"] == {}


def test_transfer_refuses_bad_input(data, tmp_path):
    from gearnet.cli import main

    base = ["transfer", "--real", str(data / "real"), "--out", str(tmp_path / "o")]
    assert main(base + ["--sim", str(tmp_path / "missing.h5")]) == 2  # no --config to simulate it
    assert main(base + ["--sim", str(data / "sim.h5"), "--models", "xgboost"]) == 2
    assert main(base + ["--sim", str(data / "sim.h5"), "--channels", "a7"]) == 2
    assert main(["transfer", "--sim", str(data / "sim.h5"), "--real", str(tmp_path), "--out",
                 str(tmp_path / "o")]) == 2  # no recordings there
    assert main(base + ["--sim", str(data / "sim.h5"), "--teeth", "3"]) == 2
    assert not (tmp_path / "o").exists()  # a refused run leaves no folder


def test_transfer_keeps_an_existing_output_unless_told(data, tmp_path, capsys):
    """Issue 34 item 1: `transfer --out DIR` silently replaced an existing folder's transfer.md and
    metrics.json, and had no --overwrite."""
    from gearnet.cli import main

    out = tmp_path / "done"
    out.mkdir()
    (out / "metrics.json").write_text("earlier results\n")
    args = ["transfer", "--sim", str(data / "sim.h5"), "--real", str(data / "real"), "--out", str(out),
            "--models", "knn", "--no-real-trained"]
    assert main(args) == 2
    assert "exists and holds ['metrics.json']; pass --overwrite" in capsys.readouterr().err
    assert (out / "metrics.json").read_text() == "earlier results\n"
    assert main(args + ["--overwrite"]) == 0
    assert json.loads((out / "metrics.json").read_text())["twin"]["knn/a1"]["mean_balanced_accuracy"] == 1.0


def test_twin_table_per_channel_against_the_rig(data, capsys):
    from gearnet.physics.twin import compare_twin as ct

    twin, facts = ct.twin_stats(data / "sim.h5")
    assert set(twin) == {"a1", "a2"} and facts["teeth"] == 32 and facts["runs"] == 4
    rig = {"a1": {k: [v, v + 1.0] for k, v in ((k, float(np.mean(twin["a1"][k]))) for k, _, _ in ct.STATS)}}
    text = ct.format_twin_table(twin, facts, rig, "cmd")
    line = next(ln for ln in text.splitlines() if ln.startswith("| a1 | kurtosis |"))
    assert line.endswith("| yes |")  # the twin's mean is the rig range's lower end
    assert "| a2 | kurtosis |" in text
    # the healthy runs are tones in noise: kurtosis near that of a sine plus noise (< 3)
    assert np.mean(twin["a1"]["kurtosis"]) < 3.0 and np.mean(twin["a1"]["mesh_share"]) > 0.5


def test_transfer_reports_what_it_used_and_refuses_a_one_class_test(data, tmp_path, capsys):
    """Issue 34 item 6: `--k 1000` was printed as "Fisher top 1000" while the 13 indicators were
    used, and a folder of healthy recordings only printed a "balanced accuracy" that was healthy recall."""
    import shutil

    from gearnet.cli import main

    out = tmp_path / "k"
    assert main(["transfer", "--sim", str(data / "sim.h5"), "--real", str(data / "real"), "--out", str(out),
                 "--models", "knn", "--no-real-trained", "--k", "1000"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["k"] == 13 == len(m["feature_names"])  # the paper's 13 indicators: all of them
    assert "Fisher top 13" in (out / "transfer.md").read_text()
    healthy = tmp_path / "healthy_only"
    healthy.mkdir()
    for f in (data / "real").glob("h*.csv.gz"):
        shutil.copy(f, healthy / f.name)
    capsys.readouterr()
    assert main(["transfer", "--sim", str(data / "sim.h5"), "--real", str(healthy), "--out", str(tmp_path / "h"),
                 "--models", "knn", "--no-real-trained"]) == 2
    assert "the recordings hold only ['healthy']; a detection test needs both" in capsys.readouterr().err
    assert not (tmp_path / "h").exists()


def test_transfer_checks_the_recordings_speed_and_rate_against_the_twin(data, tmp_path, capsys):
    """Issue 34 item 6: recordings at twice the twin's rate came out "at 15 Hz" and a store of
    another rate at 4.65 Hz, with accuracies printed and no warning."""
    from gearnet.cli import main

    args = ["--sim", str(data / "sim.h5"), "--models", "knn", "--no-real-trained"]
    make_recordings(tmp_path / "fast", fs=2 * FS)  # the same gearbox sampled at 25.6 kHz
    capsys.readouterr()
    assert main(["transfer", *args, "--real", str(tmp_path / "fast"), "--out", str(tmp_path / "o1")]) == 2
    err = capsys.readouterr().err
    assert "b25hz0.csv.gz: its shaft turns at 12.5 Hz when read at the twin's rate 12800 Hz" in err
    assert "name says 25 Hz" in err and re.search(r"the file's rate is 25(599\.\d|600) Hz, not the twin's", err)
    make_recordings(tmp_path / "other", shaft=35.0)  # another speed than the twin's
    assert main(["transfer", *args, "--real", str(tmp_path / "other"), "--out", str(tmp_path / "o2")]) == 2
    assert "b35hz0.csv.gz runs at 35 Hz but the twin (--sim) at 25 Hz" in capsys.readouterr().err
    assert not (tmp_path / "o1").exists() and not (tmp_path / "o2").exists()


def test_transfer_refuses_a_store_the_settings_file_did_not_make(data, tmp_path, capsys):
    """Issue 34 item 6: with --sim present, --config was ignored (a 12 906 Hz store used against a
    config asking for other settings, unchecked)."""
    from gearnet.cli import main

    cfg = tmp_path / "twin.yaml"
    cfg.write_text("base: [data=spectraquest_twin]\n"
                   "data: {segments_per_class: 16, units_per_class: 1, protocol: run, n_jobs: 1}\n")
    sim = tmp_path / "twin.h5"
    base = ["transfer", "--config", str(cfg), "--sim", str(sim), "--real", str(data / "real"), "--models", "knn",
            "--no-real-trained"]
    assert main([*base, "--out", str(tmp_path / "o1")]) == 2  # simulated; then the 25 Hz recordings are refused
    assert sim.is_file() and "runs at 25 Hz but the twin (--sim) at 30" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "o2")]) == 2  # the same settings: the store is accepted
    assert "runs at 25 Hz" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "o3"), "data.load_nm=3.0"]) == 2
    err = capsys.readouterr().err
    assert f"--sim {sim} was not made from --config {cfg} (load_nm: file 5.0, config 3.0)" in err


def test_transfer_with_one_load_says_what_the_ceiling_needs(data, tmp_path, capsys):
    """Issue 34 item 11: one load in --real gave numpy's `cannot reshape array of size 0`."""
    import shutil

    from gearnet.cli import main

    one = tmp_path / "one"
    one.mkdir()
    for f in (data / "real").glob("*hz0.csv.gz"):
        shutil.copy(f, one / f.name)
    base = ["transfer", "--sim", str(data / "sim.h5"), "--real", str(one), "--models", "knn"]
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "o1")]) == 2
    assert "the recordings hold one load (0 %); the real-trained ceiling trains on the other loads" in \
        capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "o2"), "--no-real-trained"]) == 0  # the twin-trained rows alone
    assert json.loads((tmp_path / "o2" / "metrics.json").read_text())["loads"] == [0.0]


def test_a_healthy_baseline_refers_both_sides_and_scores_no_reference_window(data, tmp_path):
    """Issue 32 item 4/5: features referred to each side's healthy baseline (per load on the
    recording: the first quarter of each healthy recording, left out of every test)."""
    from gearnet.cli import main
    from gearnet.studies.baseline import healthy_reference, refer_to

    out = tmp_path / "b"
    assert main(["transfer", "--sim", str(data / "sim.h5"), "--real", str(data / "real"), "--out", str(out),
                 "--models", "knn", "--k", "2", "--baseline", "healthy"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["baseline"] == "healthy" and m["baseline_fraction"] == 0.25
    # 6 + 9 healthy windows per file at loads 0 and 50: ceil(0.25 x 6) = 2 and ceil(0.25 x 9) = 3 are the reference
    assert m["n_real"] == 30 and m["n_test"] == 30 - 2 - 3
    cm0 = np.array(m["twin"]["knn/a1"]["per_load"]["0"]["confusion_matrix"])
    cm50 = np.array(m["twin"]["knn/a1"]["per_load"]["50"]["confusion_matrix"])
    assert cm0.sum(axis=1).tolist() == [4, 6] and cm50.sum(axis=1).tolist() == [6, 9]  # healthy rows shrink
    assert m["twin"]["knn/a1"]["mean_balanced_accuracy"] == 1.0  # the impact still separates the classes
    assert "referred to its side's healthy baseline" in (out / "transfer.md").read_text()
    # the reference by hand: a z-score against the group's reference windows
    F = np.arange(12.0).reshape(6, 2) ** 2
    ref = healthy_reference(np.array([1, 1, 1, 1, 0, 0], bool), np.array([0, 0, 1, 1, 2, 2]), 0.5)
    assert ref.tolist() == [True, False, True, False, False, False]
    z = refer_to(F, ref, np.zeros(6))
    mu, sd = F[[0, 2]].mean(axis=0), F[[0, 2]].std(axis=0)
    np.testing.assert_allclose(z, (F - mu) / sd)
    with pytest.raises(ValueError, match="--baseline-fraction = 1.0: expected a number in"):
        healthy_reference(np.ones(4, bool), np.zeros(4), 1.0)
