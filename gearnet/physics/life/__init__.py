"""A gear's life: damage laws (:mod:`.growth`), the plan of degradation histories
(:mod:`.histories`: units, initiation, inspections, censoring) and the generator that records
every inspection with the dataset generator's physics (:mod:`.generator`, ``data=histories``)."""

__all__: list[str] = []
