"""ONNX export of a pipeline whose model is a scikit-learn SVM, k-NN or random forest.

The ONNX file is two graphs joined into one (``onnx.compose.merge_models``):

1. the feature part of :class:`gearnet.inference.GearnetPipeline` (raw windows -> indicators ->
   Fisher mask -> scaling), exported from torch as for ANFIS, output ``features`` float64;
2. the estimator, converted by `skl2onnx <https://onnx.ai/sklearn-onnx/>`_ (the maintained
   scikit-learn converter) with a float64 input, prefixed ``model_``;

and a head that gives the pipeline's ``probabilities`` [batch, n_classes] float64: the
converter's ``probabilities`` cast to float64 (k-NN, RF; the random forest's tree ensemble
computes in float32, so its probabilities agree with scikit-learn's to ~1e-7), or the one-hot
of its ``label`` for an SVM without ``probability=True`` (as the eager pipeline).  Input and
metadata are those of the ANFIS export (``windows``; ``metadata_props["gearnet"]``).
"""

from __future__ import annotations

import pathlib

import numpy as np
import torch
from torch import nn


class _FeatureGraph(nn.Module):
    def __init__(self, pipeline) -> None:
        super().__init__()
        self.pipeline = pipeline

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pipeline.features(x)


def export_sklearn_onnx(pipeline, example: torch.Tensor, path: pathlib.Path, opset: int) -> None:
    """Write the whole pipeline of a scikit-learn checkpoint as one ONNX graph at ``path``."""
    import onnx
    from onnx import TensorProto, compose, helper

    from gearnet.inference import _register_onnx_symbolics

    n_classes = len(pipeline.class_names)
    if not np.array_equal(pipeline.sklearn_classes, np.arange(n_classes)):
        raise ValueError(f"ONNX export of {pipeline.model_name}: the model was fitted on classes "
                         f"{pipeline.sklearn_classes.tolist()}, not on all of {pipeline.class_names}")
    try:
        from skl2onnx import convert_sklearn
        from skl2onnx.common.data_types import DoubleTensorType
    except ImportError as exc:  # pragma: no cover - skl2onnx is a dependency
        raise ValueError(f"ONNX export of {pipeline.model_name} needs skl2onnx ({exc})") from None
    est = pipeline.sklearn_model
    n_inputs = int(pipeline.mask_channel.numel())
    try:
        model = convert_sklearn(est, initial_types=[("features", DoubleTensorType([None, n_inputs]))],
                                options={id(est): {"zipmap": False}},
                                target_opset={"": opset, "ai.onnx.ml": 3})
    except Exception as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise ValueError(f"skl2onnx cannot convert the {pipeline.model_name} model ({type(exc).__name__}: {first})") from None

    _register_onnx_symbolics(opset)
    torch.onnx.export(
        _FeatureGraph(pipeline), (example,), str(path), dynamo=False, opset_version=opset,
        input_names=["windows"], output_names=["features"],
        dynamic_axes={"windows": {0: "batch"}, "features": {0: "batch"}},
    )
    features = onnx.load(str(path))
    model = compose.add_prefix(model, "model_")
    # one opset per domain: the default domain at the features graph's version (skl2onnx picks
    # the lowest version its operators need, which the later version still defines)
    versions = {imp.domain: imp.version for imp in model.opset_import}
    versions[""] = opset
    del model.opset_import[:]
    model.opset_import.extend(helper.make_opsetid(d, v) for d, v in versions.items())
    ir = min(features.ir_version, model.ir_version)
    features.ir_version = model.ir_version = ir
    merged = compose.merge_models(features, model, io_map=[("features", "model_features")],
                                  outputs=["model_label", "model_probabilities"])
    graph = merged.graph
    if pipeline.sklearn_has_proba:
        head = [helper.make_node("Cast", ["model_probabilities"], ["probabilities"], to=TensorProto.DOUBLE)]
    else:
        graph.initializer.extend([
            helper.make_tensor("onehot_axes", TensorProto.INT64, [1], [1]),
            helper.make_tensor("onehot_classes", TensorProto.INT64, [n_classes], list(range(n_classes))),
        ])
        head = [  # probabilities[b, c] = (label[b] == c)
            helper.make_node("Unsqueeze", ["model_label", "onehot_axes"], ["onehot_label"]),
            helper.make_node("Equal", ["onehot_label", "onehot_classes"], ["onehot_bool"]),
            helper.make_node("Cast", ["onehot_bool"], ["probabilities"], to=TensorProto.DOUBLE),
        ]
    graph.node.extend(head)
    del graph.output[:]
    graph.output.append(helper.make_tensor_value_info("probabilities", TensorProto.DOUBLE, ["batch", n_classes]))
    entry = merged.metadata_props.add()
    entry.key, entry.value = "gearnet", pipeline.metadata_json()
    onnx.checker.check_model(merged)
    onnx.save(merged, str(path))
