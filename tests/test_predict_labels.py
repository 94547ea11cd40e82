"""``gearnet predict --labels manifest.csv``: accuracy and confusion matrix (issue 13 item 19)."""

from __future__ import annotations

import json

import numpy as np
import torch
from test_predict import S, make_payload, synth, windows_of, write_csv_gz

from gearnet.cli import main


def _setup(tmp_path, class_names=("healthy", "broken")):
    payload = {**make_payload(), "class_names": list(class_names)}
    ckpt = tmp_path / "c.ckpt"
    torch.save({"gearnet": payload}, ckpt)
    xs = {"h.csv.gz": synth(8 * S, False, seed=31), "b.csv.gz": synth(6 * S, True, seed=32),
          "b2.csv.gz": synth(5 * S, True, seed=33)}
    for name, x in xs.items():
        write_csv_gz(tmp_path / name, x)
    return ckpt, xs


def _reference(ckpt, xs, labels, class_names):
    """Confusion matrix counted by hand from the pipeline's own per-window argmax."""
    from gearnet.deploy.pipeline import GearnetPipeline

    pipe = GearnetPipeline.from_checkpoint(ckpt)
    cm = np.zeros((2, 2), int)
    for name, lab in labels.items():
        pred = pipe.predict_proba(windows_of(xs[name])).argmax(1)
        for p in pred:
            cm[class_names.index(lab), p] += 1
    return cm


def test_score_against_a_manifest(tmp_path, capsys):
    ckpt, xs = _setup(tmp_path)
    # relative paths are relative to the manifest's folder; an extra column is allowed
    (tmp_path / "m.csv").write_text("file,label,load_pct\nh.csv.gz,healthy,50\nb.csv.gz,broken,50\n"
                                    "b2.csv.gz,broken,90\n")
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", "--labels", str(tmp_path / "m.csv")]) == 0
    cap = capsys.readouterr()
    lines = [json.loads(s) for s in cap.out.splitlines()]
    summaries = [ln for ln in lines if "summary" in ln]
    score = lines[-1]
    assert [s["summary"]["label"] for s in summaries] == ["healthy", "broken", "broken"]
    cm = _reference(ckpt, xs, {"h.csv.gz": "healthy", "b.csv.gz": "broken", "b2.csv.gz": "broken"},
                    ["healthy", "broken"])
    assert score["labels"] == str(tmp_path / "m.csv")
    assert score["score"]["confusion_matrix"] == cm.tolist()
    assert score["score"]["windows"] == 8 + 6 + 5 == cm.sum() and score["score"]["files"] == 3
    assert score["score"]["accuracy"] == np.trace(cm) / cm.sum()
    assert score["score"]["class_names"] == ["healthy", "broken"]
    h = summaries[0]["summary"]
    assert h["accuracy"] == h["counts"]["healthy"] / h["windows"]
    assert f"accuracy {np.trace(cm) / cm.sum():.4f} over 19 windows of 3 file(s)" in cap.err


def test_detection_checkpoint_merges_fault_labels(tmp_path, capsys):
    ckpt, xs = _setup(tmp_path, ("healthy", "faulty"))
    (tmp_path / "m.csv").write_text("file,label\nh.csv.gz,healthy\nb.csv.gz,broken\n")
    files = [str(tmp_path / "h.csv.gz"), str(tmp_path / "b.csv.gz")]
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1",
                 "--labels", str(tmp_path / "m.csv"), *files]) == 0
    score = json.loads(capsys.readouterr().out.splitlines()[-1])
    cm = _reference(ckpt, xs, {"h.csv.gz": "healthy", "b.csv.gz": "faulty"}, ["healthy", "faulty"])
    assert score["score"]["confusion_matrix"] == cm.tolist()


def test_bad_manifests_are_refused_before_output(tmp_path, capsys):
    ckpt, _ = _setup(tmp_path)
    (tmp_path / "m.csv").write_text("file,label\nh.csv.gz,healthy\n")
    rc = main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", "--labels", str(tmp_path / "m.csv"),
               str(tmp_path / "h.csv.gz"), str(tmp_path / "b.csv.gz")])
    cap = capsys.readouterr()
    assert rc == 2 and cap.out == ""
    assert "b.csv.gz: not listed in the labels manifest" in cap.err
    (tmp_path / "m2.csv").write_text("file,label\nh.csv.gz,helthy\n")
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1", "--labels", str(tmp_path / "m2.csv")]) == 2
    assert "m2.csv line 2: label 'helthy' is not a class of the checkpoint" in capsys.readouterr().err
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "1"]) == 2
    assert "no recordings given" in capsys.readouterr().err
