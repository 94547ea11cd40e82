"""Export of a :class:`~gearnet.deploy.pipeline.GearnetPipeline` as one deployable artefact.

:func:`export_pipeline` writes TorchScript (a traced module, ANFIS only) or ONNX.  For ANFIS the
ONNX graph is the traced pipeline itself; for a scikit-learn SVM, k-NN or random forest
(:func:`export_sklearn_onnx`) it is two graphs joined into one (``onnx.compose.merge_models``):

1. the feature part of the pipeline (raw windows -> indicators -> Fisher mask -> scaling),
   exported from torch as for ANFIS, output ``features`` float64;
2. the estimator, converted by `skl2onnx <https://onnx.ai/sklearn-onnx/>`_ (the maintained
   scikit-learn converter) with a float64 input, prefixed ``model_``;

and a head that gives the pipeline's ``probabilities`` [batch, n_classes] float64: the
converter's ``probabilities`` cast to float64 (k-NN, RF; the random forest's tree ensemble
computes in float32, so its probabilities agree with scikit-learn's to ~1e-7), or the one-hot
of its ``label`` for an SVM without ``probability=True`` (as the eager pipeline).  Input and
metadata are those of the ANFIS export (``windows``; ``metadata_props["gearnet"]``).
"""

from __future__ import annotations

import os
import pathlib
import warnings

import numpy as np
import torch
from torch import nn

from gearnet.deploy.pipeline import GearnetPipeline
from gearnet.utils.atomic import atomic_path

__all__ = ["EXPORT_FORMATS", "EXPORT_CHUNK_SAMPLES", "BatchChunks", "WindowCheck", "export_chunk", "chunked_graph",
           "export_onnx_chunked", "export_pipeline", "export_sklearn_onnx"]

EXPORT_FORMATS = ("torchscript", "onnx")
#: the exported graph runs the batch in slices of about this many samples (windows x channels x
#: window length): its intermediates then stay in cache whatever the batch size, so a large
#: batch is no slower per window than a small one
EXPORT_CHUNK_SAMPLES = 1 << 18


class BatchChunks(nn.Module):
    """Runs a traced graph on consecutive slices of ``chunk`` windows of the batch and
    concatenates the outputs (scripted, so the loop is part of the exported graph: a TorchScript
    loop, an ONNX ``Loop``)."""

    def __init__(self, inner: nn.Module, chunk: int) -> None:
        super().__init__()
        self.inner = inner
        self.chunk = int(chunk)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The inner graph's output for windows ``x [batch, ...]``: in one call for at most
        ``chunk`` windows, else slice by slice, concatenated along the batch."""
        if x.shape[0] <= self.chunk:
            return self.inner(x)
        outs: list[torch.Tensor] = []
        for i in range(0, x.shape[0], self.chunk):
            outs.append(self.inner(x[i : i + self.chunk]))
        return torch.cat(outs, 0)


class WindowCheck(nn.Module):
    """Refuses windows that are not ``[batch, channels, samples]`` before running ``inner`` (scripted
    into the TorchScript exports: a traced graph takes windows of any length without a word, and an
    angle-domain or convolutional input would give probabilities for them; ONNX refuses them through
    the graph's fixed input shape)."""

    def __init__(self, inner: nn.Module, channels: int, samples: int) -> None:
        super().__init__()
        self.inner = inner
        self.channels = int(channels)
        self.samples = int(samples)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``inner(x)``; raises (``torch.jit.Error`` carrying a ``ValueError``) naming the expected and
        the given shape unless ``x`` is ``[batch, channels, samples]``."""
        if x.dim() != 3 or x.shape[1] != self.channels or x.shape[2] != self.samples:
            raise ValueError("windows must be [batch, " + str(self.channels) + ", " + str(self.samples)
                             + "] (the checkpoint's channels and window length of " + str(self.samples)
                             + " samples), got " + str(x.shape))
        return self.inner(x)


def export_chunk(pipeline: GearnetPipeline) -> int:
    """Windows per slice of the exported graph (:data:`EXPORT_CHUNK_SAMPLES`)."""
    return max(1, EXPORT_CHUNK_SAMPLES // (len(pipeline.channels) * pipeline.segment_samples))


def chunked_graph(module: nn.Module, example: torch.Tensor, chunk: int) -> torch.jit.ScriptModule:
    """``module`` traced on ``example``, inside a scripted :class:`BatchChunks` loop."""
    with torch.no_grad():
        traced = torch.jit.trace(module, (example,), check_trace=False)
    return torch.jit.script(BatchChunks(traced, chunk))


def export_onnx_chunked(module: nn.Module, example: torch.Tensor, path: pathlib.Path, chunk: int, opset: int,
                        output: str) -> None:
    """``module`` as an ONNX graph at ``path`` (input ``windows`` [batch, C, S], output ``output``
    [batch, k]) that runs the batch in slices of ``chunk`` windows.

    A batch of more than ``chunk`` windows that ``chunk`` divides runs as an ONNX ``Scan`` over
    the batch reshaped to ``[batch / chunk, chunk, C, S]``: ONNX Runtime hands each slice to the
    body as a view of the input and writes each body's output into the output in place, and the
    body's shapes are static.  Any other batch runs through :class:`BatchChunks` (the whole batch
    at once when it is at most ``chunk``; else an ONNX ``Loop``, whose ``Slice`` copies every
    slice and whose outputs are gathered in a sequence: about a tenth slower per window in ONNX
    Runtime, measured with ``make bench BENCH=inference``)."""
    import onnx
    from onnx import TensorProto, compose, helper

    with torch.no_grad():
        traced = torch.jit.trace(module, (example,), check_trace=False)
    axes = {"windows": {0: "batch"}, output: {0: "batch"}}
    _register_onnx_symbolics(opset)
    kw = {"dynamo": False, "opset_version": opset, "input_names": ["windows"], "output_names": [output],
          "dynamic_axes": axes}
    torch.onnx.export(torch.jit.script(BatchChunks(traced, chunk)), (example,), str(path), **kw)
    loop = onnx.load(str(path))
    torch.onnx.export(traced, (example,), str(path), **kw)
    body = compose.add_prefix_graph(onnx.load(str(path)).graph, "scan_")
    c, s = (int(d.dim_value) for d in loop.graph.input[0].type.tensor_type.shape.dim[1:])
    elem = loop.graph.input[0].type.tensor_type.elem_type
    body.input[0].type.tensor_type.shape.dim[0].ClearField("dim_param")
    body.input[0].type.tensor_type.shape.dim[0].dim_value = chunk  # static shapes in the body
    other = loop.graph  # the else branch: the loop graph, its output renamed (the If's is ``output``)
    for node in other.node:
        node.output[:] = ["loop_" + o if o == output else o for o in node.output]
    other.output[0].name = "loop_" + output
    other = helper.make_graph(list(other.node), "loop_branch", [], list(other.output), list(other.initializer))

    def const(name: str, values: list[int]):
        return helper.make_node("Constant", [], [name],
                                value=helper.make_tensor(name, TensorProto.INT64, [len(values)], values))

    scan = helper.make_graph([
        const("scan_shape", [-1, chunk, c, s]),
        helper.make_node("Reshape", ["windows", "scan_shape"], ["scan_windows"]),  # a view: no copy
        helper.make_node("Scan", ["scan_windows"], ["scan_out"], body=body, num_scan_inputs=1),
        helper.make_node("Flatten", ["scan_out"], ["scan_flat"], axis=2),
    ], "scan_branch", [], [helper.make_tensor_value_info("scan_flat", loop.graph.output[0].type.tensor_type.elem_type,
                                                         None)])
    main = helper.make_graph([
        helper.make_node("Shape", ["windows"], ["gearnet_batch"], start=0, end=1),
        const("gearnet_chunk", [chunk]),
        const("gearnet_zero", [0]),
        helper.make_node("Mod", ["gearnet_batch", "gearnet_chunk"], ["gearnet_rem"]),
        helper.make_node("Equal", ["gearnet_rem", "gearnet_zero"], ["gearnet_divides"]),
        helper.make_node("Greater", ["gearnet_batch", "gearnet_chunk"], ["gearnet_several"]),
        helper.make_node("And", ["gearnet_divides", "gearnet_several"], ["gearnet_scan_1"]),
        helper.make_node("Squeeze", ["gearnet_scan_1"], ["gearnet_scan"]),
        helper.make_node("If", ["gearnet_scan"], [output], then_branch=scan, else_branch=other),
    ], "gearnet", [helper.make_tensor_value_info("windows", elem, ["batch", c, s])],
        [helper.make_tensor_value_info(output, loop.graph.output[0].type.tensor_type.elem_type,
                                       ["batch"] + [d.dim_value or d.dim_param for d in
                                                    loop.graph.output[0].type.tensor_type.shape.dim[1:]])])
    model = helper.make_model(main, opset_imports=loop.opset_import, ir_version=loop.ir_version,
                              producer_name=loop.producer_name, producer_version=loop.producer_version)
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def export_pipeline(
    pipeline: GearnetPipeline, out: str | os.PathLike, fmt: str = "torchscript", *, opset: int = 17,
    overwrite: bool = True,
) -> pathlib.Path:
    """Write ``pipeline`` as one deployable artefact (input/output as :class:`GearnetPipeline`).

    ``torchscript``: a traced module (``torch.jit.load``), metadata in the extra file
    ``gearnet.json``.  ``onnx``: an ONNX graph (legacy TorchScript-based exporter, dynamic batch
    axis, input ``windows``, output ``probabilities``), metadata in the model's
    ``metadata_props["gearnet"]``.  Both are float64 inside and accept any batch size; both run
    it in slices of :func:`export_chunk` windows (:class:`BatchChunks`).
    The file is written through :func:`gearnet.utils.atomic.atomic_path`; without ``overwrite``
    an output that exists by the end (another writer) is kept and this one refused.
    """
    if fmt not in EXPORT_FORMATS:
        raise ValueError(f"format must be one of {list(EXPORT_FORMATS)}, got {fmt!r}")
    gear_set = getattr(pipeline, "feature_set", "paper") != "paper"
    if pipeline.sklearn_model is not None and fmt == "torchscript":
        hint = ("and ONNX cannot write this checkpoint's TSA gear metrics: use it through gearnet predict"
                if gear_set else "use --format onnx (skl2onnx)")
        raise ValueError(f"the checkpoint holds a scikit-learn model ({pipeline.model_name}); TorchScript "
                         f"export covers ANFIS only, {hint}")
    if fmt == "onnx" and gear_set:
        alternative = ("a scikit-learn model on this feature set cannot be exported (TorchScript covers "
                       "ANFIS only); use it through gearnet predict" if pipeline.sklearn_model is not None
                       else "export it with --format torchscript")
        raise ValueError(
            f"ONNX export of a features.set={pipeline.feature_set} checkpoint is not supported: the TSA gear "
            f"metrics use FFTs (aten::fft_rfft), which the ONNX exporter gearnet uses cannot write; {alternative}"
        )
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    pipeline = pipeline.eval()
    example = torch.randn(
        2, len(pipeline.channels), pipeline.segment_samples, dtype=torch.float64,
        generator=torch.Generator().manual_seed(0),
    )
    with atomic_path(out, overwrite=overwrite, what="export") as tmp, warnings.catch_warnings():
        # Expected and benign here: tracer notes on the window length (fixed per checkpoint)
        # and on input-shape checks, torch.jit / legacy ONNX exporter deprecation notices.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.filterwarnings("ignore", message="Exporting aten::index operator")
        if fmt == "torchscript":
            graph = chunked_graph(pipeline, example, export_chunk(pipeline))
            graph = torch.jit.script(WindowCheck(graph, len(pipeline.channels), pipeline.segment_samples))
            torch.jit.save(graph, str(tmp), _extra_files={"gearnet.json": pipeline.metadata_json()})
        elif pipeline.sklearn_model is not None:
            export_sklearn_onnx(pipeline, example, tmp, opset)
        else:
            _export_onnx(pipeline, example, tmp, opset)
    return out


def _export_onnx(pipeline: GearnetPipeline, example: torch.Tensor, path: pathlib.Path, opset: int) -> None:
    import onnx

    output = "probabilities" if getattr(pipeline, "threshold", None) is None else "score"  # task=novelty: T^2
    export_onnx_chunked(pipeline, example, path, export_chunk(pipeline), opset, output)
    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = "gearnet", pipeline.metadata_json()
    onnx.save(model, str(path))


def _xlogy_symbolic(g, x, y):
    """ONNX has no xlogy: x * log(y), with 0 where x == 0 (torch.special.xlogy's convention)."""
    zero = g.op("Constant", value_t=torch.tensor(0.0, dtype=torch.float64))
    return g.op("Where", g.op("Equal", x, zero), zero, g.op("Mul", x, g.op("Log", y)))


def _register_onnx_symbolics(opset: int) -> None:
    # the pipeline is float64 throughout, so the float64 zero constant matches x's type
    torch.onnx.register_custom_op_symbolic("aten::xlogy", _xlogy_symbolic, opset)


# -- scikit-learn models ---------------------------------------------------------------------------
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
        with warnings.catch_warnings():
            # skl2onnx reads SVC.probA_/probB_, which scikit-learn >= 1.9 marks deprecated: two
            # FutureWarnings about the converter's internals, nothing the user can act on
            warnings.filterwarnings("ignore", message=r"Attribute `prob[AB]_` was deprecated", category=FutureWarning)
            model = convert_sklearn(est, initial_types=[("features", DoubleTensorType([None, n_inputs]))],
                                    options={id(est): {"zipmap": False}},
                                    target_opset={"": opset, "ai.onnx.ml": 3})
    except Exception as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise ValueError(f"skl2onnx cannot convert the {pipeline.model_name} model "
                         f"({type(exc).__name__}: {first})") from None

    export_onnx_chunked(_FeatureGraph(pipeline), example, path, export_chunk(pipeline), opset, "features")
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
    head[-1].output[0] = "model_head_probabilities"
    graph.initializer.append(helper.make_tensor("finite_axes", TensorProto.INT64, [2], [1, 2]))
    head += [  # + sum(windows - windows) over each window: 0, or NaN for a non-finite one (as the torch graphs)
        helper.make_node("Sub", ["windows", "windows"], ["finite_zero"]),
        helper.make_node("ReduceSum", ["finite_zero", "finite_axes"], ["finite_nan"], keepdims=1),
        helper.make_node("Flatten", ["finite_nan"], ["finite_nan_2d"], axis=1),
        helper.make_node("Add", ["model_head_probabilities", "finite_nan_2d"], ["probabilities"]),
    ]
    graph.node.extend(head)
    del graph.output[:]
    graph.output.append(helper.make_tensor_value_info("probabilities", TensorProto.DOUBLE, ["batch", n_classes]))
    entry = merged.metadata_props.add()
    entry.key, entry.value = "gearnet", pipeline.metadata_json()
    onnx.checker.check_model(merged)
    onnx.save(merged, str(path))
