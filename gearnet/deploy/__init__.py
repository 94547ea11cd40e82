"""Using a trained pipeline: safe checkpoint loading and validation
(:mod:`~gearnet.deploy.checkpoints`), the raw-windows-to-probabilities module
(:mod:`~gearnet.deploy.pipeline`), its domain guard (:mod:`~gearnet.deploy.domain_guard`),
one recording through a pipeline (:mod:`~gearnet.deploy.recording`: ``predict_recording``, what
``gearnet predict`` does per file), scoring against known labels
(:mod:`~gearnet.deploy.scoring`) and export to TorchScript / ONNX (:mod:`~gearnet.deploy.export`).
The ``gearnet predict``, ``export`` and ``rules`` commands import from here; nothing here imports
:mod:`gearnet.training`."""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562): importing gearnet.deploy
# loads neither torch nor anything of its modules
_LAZY = {
    "GearnetPipeline": "gearnet.deploy.pipeline",
    "WindowPredictions": "gearnet.deploy.pipeline",
    "SignalPipeline": "gearnet.deploy.signal_pipeline",
    "load_pipeline": "gearnet.deploy.signal_pipeline",
    "export_signal_pipeline": "gearnet.deploy.signal_pipeline",
    "export_pipeline": "gearnet.deploy.export",
    "safe_load_checkpoint": "gearnet.deploy.checkpoints",
    "load_checkpoint_payload": "gearnet.deploy.checkpoints",
    "validate_payload": "gearnet.deploy.checkpoints",
    "DomainGuard": "gearnet.deploy.domain_guard",
    "WindowCheck": "gearnet.deploy.domain_guard",
    "guard_recording": "gearnet.deploy.domain_guard",
    "LabelScorer": "gearnet.deploy.scoring",
    "predict_recording": "gearnet.deploy.recording",
    "TachoOptions": "gearnet.deploy.recording",
    "RecordingPrediction": "gearnet.deploy.recording",
    "Pipeline": "gearnet.deploy.recording",
}

__all__ = [
    "GearnetPipeline", "WindowPredictions", "SignalPipeline", "load_pipeline", "export_signal_pipeline",
    "export_pipeline", "safe_load_checkpoint", "load_checkpoint_payload", "validate_payload", "DomainGuard",
    "WindowCheck", "guard_recording", "LabelScorer", "predict_recording", "TachoOptions", "RecordingPrediction",
    "Pipeline",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
