"""Issue 23 (checkpoints): the metadata of a checkpoint is validated on load, in one place
(``gearnet.deploy.checkpoints.validate_payload``), for predict, export and rules alike.

Each test names, in its docstring, the item of issue 23 it covers; each failed on the code before
the fix (a wrong prediction, a traceback, or an unclear message).
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
import torch
from test_predict import S, make_payload, synth, write_csv_gz

from gearnet.cli import main
from gearnet.deploy.checkpoints import describe_load_error, validate_payload


@pytest.fixture(scope="module")
def payload():
    return make_payload()


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return write_csv_gz(tmp_path_factory.mktemp("rec") / "r.csv.gz", synth(3 * S, True, seed=5))


def _save(tmp_path, gearnet, name="c.ckpt"):
    path = tmp_path / name
    torch.save({"state_dict": {}, "gearnet": gearnet}, path)
    return path


def _all_commands(capsys, ckpt, rec, tmp_path, commands=("predict", "export", "rules")):
    """Run each command on ``ckpt``; returns {command: (exit status, stderr)}."""
    args = {"predict": ["predict", "--checkpoint", str(ckpt), str(rec)],
            "export": ["export", "--checkpoint", str(ckpt), "--out", str(tmp_path / "m.pt")],
            "rules": ["rules", str(ckpt)]}
    out = {}
    for c in commands:
        rc = main(args[c])
        out[c] = (rc, capsys.readouterr().err)
    return out


def _assert_refused(results, ckpt, *needles):
    for command, (rc, err) in results.items():
        assert rc == 2, (command, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and str(ckpt) in lines[0] and "Traceback" not in err, (command, err)
        for n in needles:
            assert n in lines[0], (command, n, lines[0])


def _broken_anfis(payload, name, value):
    anfis = {"config": dict(payload["anfis"]["config"]),
             "state": {k: v.clone() for k, v in payload["anfis"]["state"].items()}}
    if value is None:
        del anfis["state"][name]
    else:
        anfis["state"][name].view(-1)[0] = value
    return {**payload, "anfis": anfis}


# -- item 4: non-finite parameters -------------------------------------------------------------------
@pytest.mark.parametrize("name", ["centres", "consequents"])
def test_nan_parameters_are_refused_everywhere(tmp_path, capsys, payload, recording, name):
    """Item 4: an ANFIS checkpoint with NaN parameters predicted "healthy" with every probability
    NaN (bare NaN in the JSON lines) and out_of_range false."""
    ckpt = _save(tmp_path, _broken_anfis(payload, name, float("nan")))
    _assert_refused(_all_commands(capsys, ckpt, recording, tmp_path), ckpt, f"'{name}'", "non-finite")


def test_a_non_finite_output_is_an_error_never_a_nan_prediction(tmp_path, payload):
    """Item 4: predictions are never NaN: finite parameters that overflow give an error naming
    the checkpoint instead of NaN probabilities."""
    from gearnet.deploy.pipeline import GearnetPipeline

    huge = _broken_anfis(payload, "consequents", 1e308)
    huge["anfis"]["state"]["consequents"].fill_(1e308)  # finite, but every rule's sum overflows
    ckpt = _save(tmp_path, huge)
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    x = np.stack([synth(S, True, seed=1)[:, :2].T])
    with pytest.raises(ValueError, match=f"checkpoint {ckpt}: 1 of 1 windows got non-finite probabilities"):
        pipe.predict_proba(x)


# -- item 5: a shaft speed the recording cannot resolve -------------------------------------------------
def _gear_payload(**over):
    p = make_payload()
    p.update(feature_set="gear", mask=[[0, 0], [0, 1], [1, 2]], feature_names=["a1:fm0", "a1:fm4", "a2:na4"],
             fs_hz=25600.0, fs_hz_known=True, shaft_hz=20.0, gear_settings={})
    p.update(over)
    return p


def test_a_shaft_speed_beyond_the_mesh_resolution_is_refused(tmp_path, capsys, recording):
    """Item 5: a gear-set checkpoint with --shaft-hz 20000 at 25.6 kHz (1.3 samples per revolution)
    gave confident predictions."""
    from gearnet.deploy.pipeline import GearnetPipeline

    ckpt = _save(tmp_path, _gear_payload())
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", "25600", "--shaft-hz", "20000",
                 str(recording)]) == 2
    err = capsys.readouterr().err
    assert "shaft speed 20000 Hz at 25600 Hz gives 1.28 samples per revolution" in err
    assert "below 640 Hz" in err and len(err.strip().splitlines()) == 1
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    pipe.set_shaft_hz(600.0)  # 42.7 samples per revolution: the mesh (19 +- 1) is below Nyquist
    assert pipe.shaft_hz == 600.0
    bad = _save(tmp_path, _gear_payload(shaft_hz=20000.0), "bad.ckpt")  # the checkpoint's own speed
    _assert_refused(_all_commands(capsys, bad, recording, tmp_path, ("predict", "rules")), bad,
                    "1.28 samples per revolution")


# -- item 6: metadata that was believed ----------------------------------------------------------------
@pytest.mark.parametrize("mask,needle", [
    ([[0, 4], [0, 5], [1, -1]], "found [1, -1]"),
    ([[0, 4], [0, 5.7], [1, 3]], "integer indices (found [0, 5.7])"),
    ([[0, 4], [0, 99], [1, 3]], "found [0, 99]"),
    ([[0, 4], [0, 4], [1, 3]], "each [channel, feature] pair once"),
])
def test_bad_mask_indices_are_refused(tmp_path, capsys, payload, recording, mask, needle):
    """Items 6 and 11: a mask index of -1 wrapped to the last indicator and changed the
    prediction, 5.7 was truncated to 5, 99 raised IndexError."""
    ckpt = _save(tmp_path, {**payload, "mask": mask})
    _assert_refused(_all_commands(capsys, ckpt, recording, tmp_path), ckpt, "'mask'", needle)


@pytest.mark.parametrize("key,value,needle", [
    ("feature_names", ["a1:kurtosis", "a1:crest_factor"], "the 3 names of the mask's features"),
    ("feature_names", ["a1:rms", "a1:crest_factor", "a2:rms"], "['a1:kurtosis', 'a1:crest_factor', 'a2:rms']"),
    ("class_names", ["healthy", "healthy"], "distinct names (['healthy'] appear more than once)"),
    ("class_names", ["healthy"], "a list of at least 2 non-empty strings"),
    ("channels", ["a1", "a1"], "distinct names"),
    ("fs_hz", "fast", "'fs_hz' = 'fast'; expected a positive finite number"),
    ("segment_samples", 25.5, "'segment_samples' = 25.5; expected a positive whole number"),
    ("feature_scale", [1.0, 0.0, 2.0], "3 finite numbers > 0"),
    ("feature_stats", {"min": [0.0] * 3, "max": [1.0] * 3, "mean": [0.5] * 3}, "('std' is missing)"),
    ("indicator_settings", {"entropy": "energy", "nosuchvariant": 1}, "unknown indicator variant"),
    ("output_mode", "ranking", "'classification' or 'regression'"),
])
def test_wrong_metadata_is_refused_naming_the_key(tmp_path, capsys, payload, recording, key, value, needle):
    """Items 6, 11 and 12: too few or wrong feature_names reached export metadata and guard
    messages, six "healthy" class names gave {"healthy": 0.0} for a prediction of "healthy",
    fs_hz="fast" gave "could not convert string to float", a feature_stats without 'std' gave
    "'std'", an unknown indicator variant a TypeError."""
    ckpt = _save(tmp_path, {**payload, key: value})
    commands = ("predict", "export") if key in ("feature_stats", "indicator_settings", "fs_hz",
                                                "segment_samples") else ("predict", "export", "rules")
    _assert_refused(_all_commands(capsys, ckpt, recording, tmp_path, commands), ckpt, f"'{key}'", needle)


def test_a_payload_that_is_no_dict_or_lacks_the_layer_is_one_line(tmp_path, capsys, payload, recording):
    """Item 12: a 'gearnet' entry that is a list gave "dictionary update sequence element #0", an
    ANFIS state without centres gave "'centres'"."""
    ckpt = _save(tmp_path, [["channels", "a1"]])
    _assert_refused(_all_commands(capsys, ckpt, recording, tmp_path), ckpt, "'gearnet' entry is a list")
    ckpt = _save(tmp_path, _broken_anfis(payload, "centres", None), "nocentres.ckpt")
    _assert_refused(_all_commands(capsys, ckpt, recording, tmp_path), ckpt, "'anfis' state lacks ['centres']")


def test_validation_accepts_what_training_writes(payload):
    """The checks refuse nothing a real checkpoint holds (make_payload is written like train.py's)."""
    checked = validate_payload(payload, "test")
    assert checked["mask"] == payload["mask"] and checked is not payload
    single = {**payload, "channels": ["a1"], "mask": [[0, 4]], "feature_names": ["kurtosis"]}
    with pytest.raises(ValueError, match="the ANFIS layer takes 3 inputs"):  # names fine, size wrong
        validate_payload(single, "test")


# -- item 11: a skops model whose type was swapped ---------------------------------------------------------
def _svm_payload():
    from sklearn.svm import SVC

    from gearnet.models.persist import dump_sklearn

    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    svm = SVC().fit(X, (X[:, 0] > 0).astype(int))
    p = {k: v for k, v in make_payload().items() if k != "anfis"}
    return {**p, "sklearn": dump_sklearn(svm), "output_mode": "classification", "class_codes": None}


def _swap_type(data: bytes, module: str, cls: str) -> bytes:
    src = zipfile.ZipFile(io.BytesIO(data))
    schema = json.loads(src.read("schema.json"))
    schema["__module__"], schema["__class__"] = module, cls
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, json.dumps(schema) if name == "schema.json" else src.read(name))
    return out.getvalue()


@pytest.mark.parametrize("relabel", [False, True], ids=["type-only", "type-and-entry"])
def test_a_skops_model_of_another_trusted_type_is_one_line(tmp_path, capsys, recording, relabel):
    """Item 11: a skops checkpoint whose model type was swapped for another trusted type loaded,
    then raised AttributeError in predict."""
    p = _svm_payload()
    p["sklearn"]["data"] = _swap_type(p["sklearn"]["data"], "sklearn.neighbors._classification",
                                      "KNeighborsClassifier")
    if relabel:
        p["sklearn"]["class"] = "sklearn.neighbors._classification.KNeighborsClassifier"
    ckpt = _save(tmp_path, p)
    results = _all_commands(capsys, ckpt, recording, tmp_path, ("predict",))
    _assert_refused(results, ckpt, "KNeighborsClassifier")
    expected = "does not work as stored (AttributeError" if relabel else "the checkpoint says sklearn.svm"
    assert expected in results["predict"][1]


def test_the_untouched_svm_payload_predicts(tmp_path, capsys, recording):
    """The skops checks refuse only the damaged model (a control: passes before and after)."""
    ckpt = _save(tmp_path, _svm_payload())
    assert main(["predict", "--checkpoint", str(ckpt), str(recording)]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 3 + 1


# -- item 12: torch's load error in whole sentences -------------------------------------------------------
def test_torch_load_errors_keep_whole_sentences_without_torchs_advice():
    """Item 12: the message of a legacy-format checkpoint was cut at 160 characters, mid-advice."""
    msg = ("Weights only load failed. In PyTorch 2.6, we changed the default value of the `weights_only` "
           "argument in `torch.load` from `False` to `True`. Re-running `torch.load` with `weights_only` set "
           "to `False` will likely succeed, but it can result in arbitrary code execution. Do it only if you "
           "got the file from a trusted source.\n\nPlease file an issue with the following so that we can "
           "make `weights_only=True` compatible with your use case: WeightsUnpickler error: Unsupported "
           "global: GLOBAL gearnet.models.anfis.layer.ANFISLayer was not an allowed global by default. Please use "
           "`torch.serialization.add_safe_globals([gearnet.models.anfis.layer.ANFISLayer])` or the "
           "`torch.serialization.safe_globals([gearnet.models.anfis.layer.ANFISLayer])` context manager to "
           "allowlist this global if you trust this class/function.\n\nCheck the documentation of torch.load "
           "to learn more about types accepted by default with weights_only "
           "https://pytorch.org/docs/stable/generated/torch.load.html.")
    text = describe_load_error(RuntimeError(msg))
    assert text == ("not a pickle the restricted loader can read: Unsupported global: GLOBAL "
                    "gearnet.models.anfis.layer.ANFISLayer was not an allowed global by default.")


def test_a_legacy_checkpoint_naming_an_unsafe_global_is_refused_by_name(tmp_path):
    """Item 12 (a guard, passing before too): a legacy-format file naming an unsafe global stays
    refused by name now that every torch exception type is searched for one."""
    import collections

    from gearnet.deploy.checkpoints import safe_load_checkpoint

    path = tmp_path / "legacy.ckpt"
    torch.save({"gearnet": {"x": collections.defaultdict(list)}}, path, _use_new_zipfile_serialization=False)
    with pytest.raises(ValueError, match=r"outside gearnet's allow-list \(collections.defaultdict\)"):
        safe_load_checkpoint(path)
