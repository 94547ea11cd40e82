"""The tasks that learn from healthy data: novelty detection on any store (:mod:`.novelty`,
``task=novelty``) and monitoring of degradation histories against each unit's own baseline
(:mod:`.histories`, ``task=monitor``)."""

__all__: list[str] = []
