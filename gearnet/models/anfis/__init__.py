"""The ANFIS layer and its training.

* :mod:`.layer` - :class:`~.layer.ANFISLayer`, first-order Sugeno ANFIS as a torch module;
* :mod:`.rulebase` - initial premise MFs (grid partition, clustering);
* :mod:`.hybrid` - Jang's hybrid learning and pure gradient training (the torch reference);
* :mod:`.hybrid_fast` and :mod:`._kernels` - the fast path of the hybrid epoch (NumPy/LAPACK,
  numba kernels on grid rule bases);
* :mod:`.rules_text` - the rules in words.
"""
