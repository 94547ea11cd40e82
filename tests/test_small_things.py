"""Issue 23 item 19, the small things: the report plot, the ONNX export of an SVM, and
`predict --labels` on recordings the checkpoint was trained on."""

from __future__ import annotations

import json
import pathlib
import warnings

import numpy as np
import torch
from test_predict import S, synth, write_csv_gz

from gearnet.cli import main


def test_report_plot_has_integer_k_ticks_and_says_what_it_shows():
    """`gearnet report`'s plot had fractional k ticks and only a timestamp as title."""
    from gearnet.training.plots import plot_accuracy_vs
    from gearnet.training.reports.sweep import plot_title

    rows = [{"k": k, "series": m, "accuracy": a, "accuracy_ci_low": a - 0.05, "accuracy_ci_high": a + 0.05,
             "repeats": 5} for m, base in (("anfis", 0.6), ("svm", 0.7)) for k, a in ((1, base), (2, base + 0.1),
                                                                                     (3, base + 0.15))]
    records = [{"task": "diagnosis", "data": "default"}] * 6
    title = plot_title(records, rows, pathlib.Path("2026-01-01_10-00-00_000001"), "95 %")
    assert title == ("test accuracy vs k: diagnosis on default, mean ± 95 % CI over 5 repeats\n"
                     "(sweep 2026-01-01_10-00-00_000001)")
    fig = plot_accuracy_vs(rows, x="k", series="series", title=title)
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks), ticks
    assert ax.get_title() == title and ax.get_ylabel() == "test accuracy"
    assert len(ax.containers) == 2  # one error-bar series per model: the CI is drawn


def test_onnx_export_of_an_svm_is_quiet_and_says_float64(tmp_path, capsys):
    """ONNX export of an SVM printed two scikit-learn FutureWarnings (probA_/probB_) and did not
    say that its input must be float64."""
    from test_checkpoint_validation import _svm_payload

    ckpt = tmp_path / "svm.ckpt"
    torch.save({"state_dict": {}, "gearnet": _svm_payload()}, ckpt)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert main(["export", "--checkpoint", str(ckpt), "--format", "onnx", "--out", str(tmp_path / "m.onnx")]) == 0
    assert not [w for w in caught if issubclass(w.category, FutureWarning)], [str(w.message) for w in caught]
    out = capsys.readouterr().out
    assert "input 'windows' float64 (required: the graph refuses float32) [batch, 2, 256]" in out


def test_predict_labels_warns_about_recordings_of_the_training_data(tmp_path, capsys):
    """`predict --labels` on files that were in the training data gave no warning; the checkpoint
    now records the content hashes of its training recordings."""
    from test_train import _cfg

    from gearnet.io.importer import file_sha256
    from gearnet.training.experiment import run

    rec = tmp_path / "rec"
    rec.mkdir()
    lines = ["file,label"]
    for i in range(6):
        for label, broken in (("healthy", False), ("broken", True)):
            name = f"{label}{i}.csv.gz"
            write_csv_gz(rec / name, synth(4 * S, broken, seed=100 + 2 * i + broken))
            lines.append(f"{name},{label}")
    (rec / "labels.csv").write_text("\n".join(lines) + "\n")
    store = tmp_path / "s.h5"
    assert main(["import", "--manifest", str(rec / "labels.csv"), "--out", str(store), "--fs-hz", "1000",
                 "--segment-samples", str(S), "--block-samples", str(4 * S)]) == 0
    cfg = _cfg(tmp_path / "run", ["model=knn", "data=store", f"data.path={store}", "task=detection"])
    run(cfg, tmp_path / "run")
    ckpt = tmp_path / "run" / "checkpoints" / "best.ckpt"
    trained = set(torch.load(ckpt, weights_only=True)["gearnet"]["training_sha256"])
    files = sorted(rec.glob("*.csv.gz"))
    inside = [f for f in files if file_sha256(f) in trained]
    outside = [f for f in files if file_sha256(f) not in trained]
    assert inside and outside and len(inside) + len(outside) == 12
    capsys.readouterr()
    assert main(["predict", "--checkpoint", str(ckpt), "--labels", str(rec / "labels.csv"), "--fs-hz", "1000",
                 str(inside[0]), str(outside[0])]) == 0
    cap = capsys.readouterr()
    assert f"warning: {inside[0]} is one of the recordings this checkpoint was trained on" in cap.err
    assert str(outside[0]) not in cap.err.replace(f"labelled in {rec / 'labels.csv'}", "")
    summaries = [json.loads(line) for line in cap.out.splitlines() if '"summary"' in line]
    flags = {s["file"]: s["summary"].get("in_training_data", False) for s in summaries}
    assert flags == {str(inside[0]): True, str(outside[0]): False}
    assert np.isfinite([s["summary"]["accuracy"] for s in summaries]).all()
