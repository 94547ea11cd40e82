"""``gearnet --version``, ``--help`` and argument errors import no heavy library (issue 13 item 17).

Defect covered: cli.py imported every subcommand module up front, so ``gearnet --version`` took
~2 s and ``gearnet predict`` with a wrong argument 16-20 s (torch, Lightning).  Counted here as
imported modules in a fresh interpreter, not timed (``make bench BENCH=startup`` gives times).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "pytorch_lightning", "lightning", "lightning_fabric", "hydra", "h5py", "sklearn",
         "scipy", "matplotlib", "numba", "onnx")

PROBE = """
import contextlib, io, json, sys
from gearnet.cli import main
argv = json.loads(sys.argv[1])
err = io.StringIO()
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
heavy = sorted({m.split('.')[0] for m in sys.modules} & set(json.loads(sys.argv[2])))
print(json.dumps({"rc": rc, "heavy": heavy, "n_modules": len(sys.modules), "err": err.getvalue()}))
"""


def _probe(repo_root, argv):
    res = subprocess.run([sys.executable, "-c", PROBE, json.dumps(argv), json.dumps(HEAVY)],
                         capture_output=True, text=True, timeout=120, cwd=repo_root)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.mark.parametrize("argv, rc", [
    (["--version"], 0),
    (["--help"], 0),
    ([], 2),
    (["predict"], 2),                                    # missing arguments
    (["predict", "--checkpoint", "x.ckpt", "--overlap", "abc", "f.csv"], 2),  # bad value
    (["export", "--format", "pdf"], 2),
    (["nosuchcommand"], 2),
])
def test_version_help_and_argument_errors_import_no_heavy_library(repo_root, argv, rc):
    out = _probe(repo_root, argv)
    assert out["rc"] == rc
    assert out["heavy"] == [], f"{argv} imported {out['heavy']}"


def test_missing_checkpoint_is_reported_before_torch_is_imported(repo_root, tmp_path):
    for cmd in (["predict", "--checkpoint", str(tmp_path / "none.ckpt"), "--fs-hz", "1", "f.csv"],
                ["export", "--checkpoint", str(tmp_path / "none.ckpt"), "--out", str(tmp_path / "m.pt")]):
        out = _probe(repo_root, cmd)
        assert out["rc"] == 2 and "none.ckpt does not exist" in out["err"]
        assert "torch" not in out["heavy"]


def test_the_chosen_subcommand_still_gets_its_full_parser(repo_root):
    out = _probe(repo_root, ["stiffness", "--help"])
    assert out["rc"] == 0
    from gearnet.cli import SUBCOMMANDS, build_parser

    parser, modules = build_parser(["predict", "--help"])
    assert list(modules) == ["predict"]
    assert set(SUBCOMMANDS) >= {"stiffness", "simulate", "report", "rules", "import", "predict", "export"}
