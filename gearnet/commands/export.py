"""``gearnet export``: a checkpoint's whole pipeline as one TorchScript or ONNX artefact."""

from __future__ import annotations

import argparse

__all__ = ["add_parser", "run"]

DESCRIPTION = """\
Write raw window -> 13 indicators -> Fisher mask -> scaling -> model -> class probabilities
as one deployable file. ANFIS checkpoints export to TorchScript or ONNX, and so do the
signal models (cnn_anfis, cnn: raw window -> model input -> network -> probabilities); SVM, k-NN and random
forest checkpoints to ONNX only (the estimator converted by skl2onnx; TorchScript is refused).
Input: float64 [batch, channels, segment_samples] raw windows (the checkpoint's channels, in
order); output: float64 [batch, classes] probabilities. A window holding a NaN or an infinity
gets NaN in every column: read a class only from a row whose probabilities are all finite. A
window of another length is refused (TorchScript raises; ONNX Runtime refuses the shape).
The class names, channels, window length and sampling rate are stored in the file
(TorchScript: extra file gearnet.json; ONNX: metadata_props "gearnet").

example: gearnet export --checkpoint logs/run/checkpoints/best.ckpt --format onnx --out model.onnx
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet export`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser(
        "export", help="export the inference pipeline (TorchScript or ONNX)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--checkpoint", required=True, help="training checkpoint (.ckpt)")
    p.add_argument("--format", choices=["torchscript", "onnx"], default="torchscript")
    p.add_argument("--out", required=True, help="output file (.pt for TorchScript, .onnx for ONNX)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    return p


def run(args) -> int:
    """Run ``gearnet export``: a checkpoint's pipeline written as one TorchScript or ONNX file, and
    one line saying its input and output.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The exit status (0 on success).
    """
    import pathlib

    from gearnet.deploy.checkpoints import check_checkpoint_file
    from gearnet.utils.atomic import check_output, remove_stale_temporaries

    check_checkpoint_file(args.checkpoint)  # before torch is imported: a wrong path fails at once
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.signal_pipeline import SignalPipeline, export_signal_pipeline, load_pipeline

    out = check_output(pathlib.Path(args.out), inputs=[args.checkpoint], overwrite=args.overwrite, what="--out")
    remove_stale_temporaries(out)
    pipeline = load_pipeline(args.checkpoint)
    if isinstance(pipeline, SignalPipeline):  # model=cnn_anfis / cnn
        export_signal_pipeline(pipeline, out, args.format, overwrite=args.overwrite)
    else:
        export_pipeline(pipeline, out, args.format, overwrite=args.overwrite)
    # ONNX graphs take float64 only (onnxruntime refuses float32 for a double input); the traced
    # module converts any float tensor to float64 itself
    dtype = "float64 (required: the graph refuses float32)" if args.format == "onnx" else "float (float64 inside)"
    print(
        f"wrote {out} ({args.format}): input 'windows' {dtype} [batch, {len(pipeline.channels)}, "
        f"{pipeline.segment_samples}] raw windows, channels {pipeline.channels} in that order; output "
        + (f"float64 probabilities [batch, {len(pipeline.class_names)}] of {pipeline.class_names}"
           if getattr(pipeline, "threshold", None) is None else f"'score' {pipeline.metadata['output']}")
    )
    return 0
