"""Using a trained pipeline: safe checkpoint loading and validation
(:mod:`~gearnet.deploy.checkpoints`), the raw-windows-to-probabilities module
(:mod:`~gearnet.deploy.pipeline`), its domain guard (:mod:`~gearnet.deploy.domain_guard`),
one recording through a pipeline (:mod:`~gearnet.deploy.recording`: ``predict_recording``, what
``gearnet predict`` does per file), scoring against known labels
(:mod:`~gearnet.deploy.scoring`) and export to TorchScript / ONNX (:mod:`~gearnet.deploy.export`).
The ``gearnet predict``, ``export`` and ``rules`` commands import from here; nothing here imports
:mod:`gearnet.training`."""
