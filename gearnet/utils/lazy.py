"""Lazy exports of a package (PEP 562): the package's ``__init__`` names its public API without
importing the modules behind it, so importing one submodule (``gearnet.physics.contact.kernel``)
does not load what its siblings need (torch, Lightning, scikit-learn, Hydra).

A package's ``__init__`` lists each exported name with the module that defines it::

    from gearnet.utils.lazy import lazy_exports

    _LAZY = {"ContactModel": "gearnet.physics.contact.model"}
    __all__ = ["ContactModel"]
    __getattr__, __dir__ = lazy_exports(__name__, _LAZY)

``tests/test_architecture.py`` reads ``_LAZY`` as imports of the package, and
``tests/test_public_api.py`` checks that every module named there defines its names.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, names: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package that exports ``names`` lazily.

    Parameters
    ----------
    package : str
        The package's module name (its ``__name__``).
    names : Mapping[str, str]
        Exported name -> the full name of the module that defines it.

    Returns
    -------
    tuple of callable
        ``(__getattr__, __dir__)``: the first imports a name's module on first use, caches the
        value in the package and raises ``AttributeError`` for a name not in ``names``; the second
        lists the package's attributes and every exported name.

    Examples
    --------
    >>> getattr_, dir_ = lazy_exports("gearnet.utils", {"stage": "gearnet.utils.timing"})
    >>> getattr_("stage").__module__
    'gearnet.utils.timing'
    >>> "stage" in dir_()
    True
    """

    def __getattr__(name: str) -> Any:
        try:
            module = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
