"""The ANFIS layer and its training.

* :mod:`.layer` - :class:`~.layer.ANFISLayer`, first-order Sugeno ANFIS as a torch module;
* :mod:`.rulebase` - initial premise MFs (grid partition, clustering);
* :mod:`.hybrid` - Jang's hybrid learning and pure gradient training (the torch reference);
* :mod:`.hybrid_fast` and :mod:`._kernels` - the fast path of the hybrid epoch (NumPy/LAPACK,
  numba kernels on grid rule bases);
* :mod:`.rules_text` - the rules in words;
* :mod:`.diagnostics` - the consequents' conditioning and each term's share of its rule's output
  variance on the training data.
"""

from gearnet.utils.lazy import lazy_exports

# name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {
    "ANFISLayer": "gearnet.models.anfis.layer",
    "grid_init": "gearnet.models.anfis.rulebase",
    "cluster_init": "gearnet.models.anfis.rulebase",
    "fuzzy_cmeans": "gearnet.models.anfis.rulebase",
    "HybridTrainer": "gearnet.models.anfis.hybrid",
    "GradientTrainer": "gearnet.models.anfis.hybrid",
    "MatlabStepSize": "gearnet.models.anfis.hybrid",
    "FastEpoch": "gearnet.models.anfis.hybrid_fast",
    "NumbaGridEpoch": "gearnet.models.anfis.hybrid_fast",
    "format_rules": "gearnet.models.anfis.rules_text",
    "mf_labels": "gearnet.models.anfis.rules_text",
    "consequent_conditioning": "gearnet.models.anfis.diagnostics",
    "rule_input_moments": "gearnet.models.anfis.diagnostics",
    "variance_shares": "gearnet.models.anfis.diagnostics",
}

__all__ = [
    "ANFISLayer", "grid_init", "cluster_init", "fuzzy_cmeans", "HybridTrainer", "GradientTrainer",
    "MatlabStepSize", "FastEpoch", "NumbaGridEpoch", "format_rules", "mf_labels", "consequent_conditioning",
    "rule_input_moments", "variance_shares",
]

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
