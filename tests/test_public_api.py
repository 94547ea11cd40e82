"""The stated public API of ``gearnet/``, read with :mod:`ast` like tests/test_architecture.py.

Checked, each with a hand-written case that must be flagged:

* every module of ``gearnet/`` has ``__all__`` (a literal list of strings), and every name in it
  exists in the module: defined or imported there, or a lazy export (``_LAZY``, see
  :mod:`gearnet.utils.lazy`) whose module defines it;
* every public name has a docstring: each public function and class at module level, each public
  method of a public class (properties included), and so each function and class in ``__all__``;
* the tests import no private name of gearnet: no ``from gearnet.x import _y``, no module path
  with a private part, no ``_y`` reached through a name imported from gearnet (``fast._integrate``).
  A private attribute of an instance (``trainer._ws``) is not visible to ``ast`` and not checked.

A failure lists ``file: name`` for each offence, so a branch that leaves some can finish them.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "gearnet"
TESTS = ROOT / "tests"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def module_file(module: str, root: pathlib.Path = ROOT) -> pathlib.Path | None:
    """The file of a dotted module name under ``root`` (a package's ``__init__.py``), None if none."""
    base = root.joinpath(*module.split("."))
    for p in (base.with_suffix(".py"), base / "__init__.py"):
        if p.is_file():
            return p
    return None


def declared_all(tree: ast.Module) -> list[str] | None:
    """The names of a module-level ``__all__`` (a literal list or tuple of strings), None if absent."""
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        else:
            targets = [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets) and node.value is not None:
            value = ast.literal_eval(node.value)
            if not (isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)):
                raise ValueError("__all__ must be a literal list of strings")
            return list(value)
    return None


def lazy_exports(tree: ast.Module) -> dict[str, str]:
    """``{name: module}`` of a module-level ``_LAZY`` dict literal (a package's lazy exports)."""
    for node in tree.body:
        if (isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in node.targets)):
            return dict(ast.literal_eval(node.value))
    return {}


def bound_names(body: list[ast.stmt]) -> set[str]:
    """Names bound at module level: definitions, assignments, imports, also inside ``if``/``try``."""
    names: set[str] = set()
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.If):
            names |= bound_names(node.body) | bound_names(node.orelse)
        elif isinstance(node, ast.Try):
            names |= bound_names(node.body) | bound_names(node.orelse) | bound_names(node.finalbody)
            for h in node.handlers:
                names |= bound_names(h.body)
    return names


def all_problems(path: pathlib.Path, tree: ast.Module, root: pathlib.Path = ROOT) -> list[str]:
    """What is wrong with the ``__all__`` of one module (``file: name ...`` lines)."""
    rel = path.relative_to(root)
    names = declared_all(tree)
    if names is None:
        return [f"{rel}: no __all__"]
    bound, lazy = bound_names(tree.body), lazy_exports(tree)
    out = [f"{rel}: {n} listed twice in __all__" for n in sorted({n for n in names if names.count(n) > 1})]
    for n in names:
        if n in lazy:
            target = module_file(lazy[n], root)
            if target is None:
                out.append(f"{rel}: {n} is exported lazily from {lazy[n]}, which does not exist")
            elif n not in bound_names(ast.parse(target.read_text()).body):
                out.append(f"{rel}: {n} is exported lazily from {lazy[n]}, which does not define it")
        elif n not in bound:
            out.append(f"{rel}: {n} is in __all__ but not defined or imported")
    out += [f"{rel}: lazy export {n} is missing from __all__" for n in lazy if n not in names]
    if path.name == "__init__.py":  # a lazy name equal to a submodule's would be shadowed by it
        subs = {p.stem for p in path.parent.glob("*.py")} | {p.parent.name for p in path.parent.glob("*/__init__.py")}
        out += [f"{rel}: lazy export {n} has the name of a submodule" for n in lazy if n in subs]
    return out


def undocumented(path: pathlib.Path, tree: ast.Module, root: pathlib.Path = ROOT) -> list[str]:
    """Public functions, classes and methods of public classes without a docstring."""
    rel = path.relative_to(root)
    out = []
    for node in tree.body:
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) or _private(node.name):
            continue
        if node.name.startswith("__"):
            continue
        if not ast.get_docstring(node):
            out.append(f"{rel}: {node.name}")
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if (isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and not item.name.startswith("_")
                        and not _is_accessor(item) and not ast.get_docstring(item)):
                    out.append(f"{rel}: {node.name}.{item.name}")
    return out


def _is_accessor(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """A property's setter or deleter, or a typing overload: documented with the main definition."""
    for d in fn.decorator_list:
        if isinstance(d, ast.Attribute) and d.attr in ("setter", "deleter"):
            return True
        if (isinstance(d, ast.Name) and d.id == "overload") or (isinstance(d, ast.Attribute) and d.attr == "overload"):
            return True
    return False


def private_imports(path: pathlib.Path, tree: ast.Module, root: pathlib.Path = ROOT) -> list[str]:
    """Private names of gearnet a test imports or reaches through a name it imported from gearnet."""
    rel = path.relative_to(root)
    out: list[str] = []
    from_gearnet: set[str] = set()  # local names bound to something of gearnet
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "gearnet":
            for part in node.module.split("."):
                if _private(part):
                    out.append(f"{rel}: {node.module}")
            for a in node.names:
                if _private(a.name):
                    out.append(f"{rel}: {node.module}.{a.name}")
                from_gearnet.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] != "gearnet":
                    continue
                out += [f"{rel}: {a.name}" for part in a.name.split(".") if _private(part)]
                from_gearnet.add(a.asname or "gearnet")
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            base = node.value
            while isinstance(base, ast.Attribute):
                base = base.value
            if isinstance(base, ast.Name) and base.id in from_gearnet:
                out.append(f"{rel}: {ast.unparse(node)}")
    return sorted(set(out))


def _modules() -> list[pathlib.Path]:
    return sorted(PKG.rglob("*.py"))


def _tree(path: pathlib.Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


# -- hand-written cases: each check flags what it must ---------------------------------------------


def _case(tmp_path: pathlib.Path, files: dict[str, str]) -> dict[str, pathlib.Path]:
    out = {}
    for name, text in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
        out[name] = p
    return out


def test_all_check_flags_a_hand_written_case(tmp_path):
    f = _case(tmp_path, {
        "pkg/__init__.py": '_LAZY = {"f": "pkg.a", "g": "pkg.a", "h": "pkg.gone", "a": "pkg.b", "k": "pkg.a"}\n'
                           '__all__ = ["f", "g", "h", "a"]\n',
        "pkg/a.py": "import os\nfrom x import y as z\ntry:\n    import numba\nexcept ImportError:\n    numba = None\n"
                    "__all__ = ['f', 'K', 'z', 'numba', 'missing', 'f']\nK, (L, M) = 1, (2, 3)\ndef f():\n    pass\n",
        "pkg/b.py": "a = 1\ndef f():\n    pass\n"})
    problems = [p for path in f.values() for p in all_problems(path, _tree(path), tmp_path)]
    assert problems == [
        "pkg/__init__.py: g is exported lazily from pkg.a, which does not define it",
        "pkg/__init__.py: h is exported lazily from pkg.gone, which does not exist",
        "pkg/__init__.py: lazy export k is missing from __all__",
        "pkg/__init__.py: lazy export a has the name of a submodule",
        "pkg/a.py: f listed twice in __all__",
        "pkg/a.py: missing is in __all__ but not defined or imported",
        "pkg/b.py: no __all__",
    ]


def test_docstring_check_flags_a_hand_written_case(tmp_path):
    f = _case(tmp_path, {"m.py": '''
        def documented():
            """Yes."""
        def bare():
            pass
        def _helper():
            pass
        class Thing:
            """A thing."""
            def __init__(self):
                pass
            def method(self):
                pass
            def _private(self):
                pass
            @property
            def size(self):
                """Its size."""
            @size.setter
            def size(self, value):
                pass
            @property
            def bare_property(self):
                return 1
        class Bare:
            def documented(self):
                """Yes."""
        class _Hidden:
            def method(self):
                pass
        '''})
    assert undocumented(f["m.py"], _tree(f["m.py"]), tmp_path) == [
        "m.py: bare", "m.py: Thing.method", "m.py: Thing.bare_property", "m.py: Bare"]


def test_private_import_check_flags_a_hand_written_case(tmp_path):
    f = _case(tmp_path, {"test_x.py": """
        import gearnet.models.anfis._kernels
        from gearnet.physics.contact import fast as contact_fast
        from gearnet.physics.contact.model import _spline, ContactModel
        from gearnet.models.anfis import _kernels
        from test_train import _cfg
        import numpy as np

        def test_it(trainer):
            contact_fast._integrate.signatures
            ContactModel._tables
            contact_fast.simulate_contact_batch
            np._core
            trainer._ws
            gearnet.models.__name__
        """})
    assert private_imports(f["test_x.py"], _tree(f["test_x.py"]), tmp_path) == [
        "test_x.py: ContactModel._tables",
        "test_x.py: contact_fast._integrate",
        "test_x.py: gearnet.models.anfis._kernels",
        "test_x.py: gearnet.physics.contact.model._spline",
    ]


# -- the code base ---------------------------------------------------------------------------------


def test_every_module_states_its_public_names():
    bad = [p for path in _modules() for p in all_problems(path, _tree(path))]
    assert not bad, "modules of gearnet/ without a correct __all__:\n" + "\n".join(bad)


def test_every_public_name_has_a_docstring():
    bad = [p for path in _modules() for p in undocumented(path, _tree(path))]
    assert not bad, f"{len(bad)} public functions, classes and methods without a docstring:\n" + "\n".join(bad)


def test_tests_import_no_private_name_of_gearnet():
    bad = [p for path in sorted(TESTS.rglob("*.py")) for p in private_imports(path, _tree(path))]
    assert not bad, "tests reaching private names of gearnet (make them public or test the public API):\n" + (
        "\n".join(bad))


@pytest.mark.parametrize("module, absent", [
    ("gearnet.physics.contact.kernel", ("torch", "hydra", "sklearn", "lightning")),
    ("gearnet.physics", ("numpy", "torch", "numba", "hydra")),
    ("gearnet.models.deep.cnn", ("sklearn", "numba", "lightning", "hydra")),
    ("gearnet.features.indicator_settings", ("torch", "h5py", "hydra")),
])
def test_a_package_init_imports_nothing_its_submodule_does_not_need(module, absent):
    """The packages export lazily: importing one module loads only what that module imports."""
    code = f"import sys, {module}; print(sorted(m for m in {absent!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", f"import {module} loads {out.stdout.strip()}"
