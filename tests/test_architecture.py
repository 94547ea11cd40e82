"""The import structure of ``gearnet/`` against the layers written in docs/architecture.md.

Imports are read with :mod:`ast` from every module (those inside functions and a package's lazy
exports ``_LAZY`` too, since a lazy import is still a dependency), so the test needs no import of
gearnet itself.  Checked:

* every package and root module of ``gearnet/`` stands on one floor of the table;
* no module imports a package on its own floor or above (its own package excepted);
* no import circle between modules;
* at most 5 modules loose at the root of ``gearnet/``;
* no module over 600 lines unless its docstring says why it must stay whole;
* inside a package with sub-packages (the tables under '## Inside a package'), every sub-package
  and loose module stands on one floor, and none imports a unit of its package on its own floor or
  above, or the package's ``__init__``;
* no folder of ``gearnet/`` holds more than 12 modules directly (``__init__`` not counted).
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "gearnet"
DOC = ROOT / "docs" / "architecture.md"
MAX_LINES = 600
MAX_LOOSE = 5
MAX_PER_FOLDER = 12


def read_floors(text: str) -> dict[str, int]:
    """``{package: floor}`` from the rows ``| floor | `pkg`, `pkg` | ...`` of the section
    '## Layers' of docs/architecture.md."""
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    floors: dict[str, int] = {}
    for line in section.splitlines():
        m = re.match(r"^\|\s*(\d+)\s*\|([^|]*)\|", line)
        if m:
            for name in re.findall(r"`([a-z_]+)`", m.group(2)):
                floors[name] = int(m.group(1))
    return floors


def read_inner_floors(text: str) -> dict[str, dict[str, int]]:
    """``{package: {unit: floor}}`` from the tables under '### `pkg`' of the section
    '## Inside a package' of docs/architecture.md (a unit: a sub-package or a loose module)."""
    section = text.split("## Inside a package", 1)[1].split("\n## ", 1)[0]
    out: dict[str, dict[str, int]] = {}
    for block in section.split("\n### ")[1:]:
        package = re.match(r"`([a-z_]+)`", block).group(1)
        out[package] = read_floors("## Layers\n" + block)
    return out


def module_name(path: pathlib.Path, root: pathlib.Path = ROOT) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def all_modules() -> dict[str, pathlib.Path]:
    return {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def imports_of(path: pathlib.Path, modules: dict[str, pathlib.Path], root: pathlib.Path = ROOT) -> set[str]:
    """gearnet modules that ``path`` imports (resolved to a module file where one exists)."""
    name = module_name(path, root)
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif (isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict)
              and any(isinstance(t, ast.Name) and t.id == "_LAZY" for t in node.targets)):
            # a package's lazy exports (gearnet.utils.lazy): {name: module} imported on first use
            targets = [v.value for v in node.value.values if isinstance(v, ast.Constant)]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(here[: len(here) - (node.level - 1)] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            targets = []
            for a in node.names:  # `from pkg import sub` imports the submodule pkg.sub
                sub = f"{base}.{a.name}"
                targets.append(sub if sub in modules else base)
        else:
            continue
        for t in targets:
            if t == "gearnet" or t.startswith("gearnet."):
                while t not in modules and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t != name:
                    found.add(t)
    return found


def unit_of(module: str) -> str:
    """The floor unit of a module: its package under gearnet/, or the root module's own name."""
    parts = module.split(".")
    return "gearnet" if len(parts) == 1 else parts[1]


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = all_modules()
    return {m: imports_of(p, mods) for m, p in mods.items()}


@pytest.fixture(scope="module")
def floors() -> dict[str, int]:
    return read_floors(DOC.read_text())


def test_floor_table_parses_a_hand_written_case():
    text = ("## Layers\n\n| floor | packages |\n|---|---|\n| 1 | `utils`, `config` | x |\n| 2 | `store` | y |\n\n"
            "## Next\n| 9 | `nope` |")
    assert read_floors(text) == {"utils": 1, "config": 1, "store": 2}


def test_import_resolution_on_a_hand_written_case(tmp_path):
    pkg = tmp_path / "gearnet" / "a"
    (tmp_path / "gearnet" / "b").mkdir(parents=True)
    pkg.mkdir()
    for f, text in {"__init__.py": "", "a/__init__.py": "", "b/z.py": "",
                    "a/x.py": "from . import y\nfrom .y import f\ndef g():\n    import gearnet.b.z\n",
                    "a/y.py": "from gearnet.a import x\n",
                    "b/__init__.py": "_LAZY = {'f': 'gearnet.a.y'}\n"}.items():
        (tmp_path / "gearnet" / f).write_text(text)
    mods = {module_name(p, tmp_path): p for p in sorted((tmp_path / "gearnet").rglob("*.py"))}
    graph = {m: imports_of(p, mods, tmp_path) for m, p in mods.items()}
    assert graph["gearnet.a.x"] == {"gearnet.a.y", "gearnet.b.z"}
    assert graph["gearnet.a.y"] == {"gearnet.a.x"}
    assert graph["gearnet.b"] == {"gearnet.a.y"}  # a lazy export is an import too
    assert find_cycle(graph) == ["gearnet.a.x", "gearnet.a.y", "gearnet.a.x"]
    del graph["gearnet.a.y"]
    assert find_cycle(graph) is None


def test_every_package_has_a_floor(graph, floors):
    units = {unit_of(m) for m in graph} - {"gearnet"}
    missing = sorted(units - set(floors))
    assert not missing, f"packages/modules of gearnet/ not placed in docs/architecture.md's layer table: {missing}"
    stale = sorted(set(floors) - units)
    assert not stale, f"docs/architecture.md places packages that do not exist: {stale}"


def test_no_import_runs_up_or_sideways(graph, floors):
    bad = []
    for src, targets in graph.items():
        su = unit_of(src)
        for t in targets:
            tu = unit_of(t)
            if tu == su or tu == "gearnet":  # own package; the root package's version only
                continue
            if floors[tu] >= floors[su]:
                bad.append(f"{src} (floor {floors[su]}) imports {t} (floor {floors[tu]})")
    assert not bad, "imports against the layer order of docs/architecture.md:\n" + "\n".join(bad)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for t in sorted(graph.get(n, ())):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                c = visit(t)
                if c:
                    return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            c = visit(n)
            if c:
                return c
    return None


def test_no_import_circle(graph):
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_few_loose_modules_at_the_root():
    loose = sorted(p.name for p in PKG.glob("*.py"))
    assert len(loose) <= MAX_LOOSE, f"{len(loose)} modules loose at the root of gearnet/: {loose}"


def test_no_module_over_the_size_limit_without_a_reason():
    long = []
    for p in sorted(PKG.rglob("*.py")):
        n = len(p.read_text().splitlines())
        doc = ast.get_docstring(ast.parse(p.read_text())) or ""
        if n > MAX_LINES and "must stay whole" not in doc:
            long.append(f"{p.relative_to(ROOT)}: {n} lines")
    assert not long, "modules over 600 lines whose docstring does not say why they must stay whole: " + ", ".join(long)


def test_inner_floor_tables_parse_a_hand_written_case():
    text = ("## Inside a package\n\nintro\n\n### `physics`\n\ntext\n\n| floor | units | owns |\n|---|---|---|\n"
            "| 0 | `checks` | x |\n| 1 | `mesh`, `sensing` | y |\n\n### `models`\n\n| 1 | `anfis` | z |\n\n"
            "## Next\n| 9 | `no` |")
    assert read_inner_floors(text) == {"physics": {"checks": 0, "mesh": 1, "sensing": 1}, "models": {"anfis": 1}}


def inner_unit(module: str, package: str) -> str | None:
    """The unit of ``module`` inside ``gearnet.<package>`` (its sub-package or loose module), ``""``
    for the package's ``__init__``, None for a module outside the package."""
    prefix = f"gearnet.{package}"
    if module == prefix:
        return ""
    if not module.startswith(prefix + "."):
        return None
    return module[len(prefix) + 1:].split(".")[0]


def inner_violations(graph: dict[str, set[str]], package: str, floors: dict[str, int]) -> list[str]:
    bad = []
    for src, targets in sorted(graph.items()):
        su = inner_unit(src, package)
        if not su:  # outside the package, or its __init__ (the public API may import every unit)
            continue
        for t in sorted(targets):
            tu = inner_unit(t, package)
            if tu is None or tu == su:
                continue
            if tu == "":
                bad.append(f"{src} imports the package's __init__ gearnet.{package}")
            elif floors[tu] >= floors[su]:
                bad.append(f"{src} (floor {floors[su]}) imports {t} (floor {floors[tu]})")
    return bad


def test_inner_floor_check_on_a_hand_written_graph():
    graph = {"gearnet.physics": {"gearnet.physics.mesh.geometry"},
             "gearnet.physics.mesh.geometry": {"gearnet.physics.checks"},
             "gearnet.physics.contact.model": {"gearnet.physics.mesh.geometry", "gearnet.store"},
             "gearnet.physics.mesh.faults": {"gearnet.physics.contact.model", "gearnet.physics"}}
    floors = {"checks": 0, "mesh": 1, "contact": 3}
    assert inner_violations(graph, "physics", floors) == [  # in the order of the imported names
        "gearnet.physics.mesh.faults imports the package's __init__ gearnet.physics",
        "gearnet.physics.mesh.faults (floor 1) imports gearnet.physics.contact.model (floor 3)"]


@pytest.fixture(scope="module")
def inner_floors() -> dict[str, dict[str, int]]:
    return read_inner_floors(DOC.read_text())


def test_every_package_with_sub_packages_has_inner_floors(inner_floors):
    nested = sorted({p.parent.parent.name for p in PKG.glob("*/*/__init__.py")})
    assert sorted(inner_floors) == nested, "packages with sub-packages vs the tables of '## Inside a package'"
    for package, floors in inner_floors.items():
        units = {p.stem for p in (PKG / package).glob("*.py") if p.name != "__init__.py"}
        units |= {p.parent.name for p in (PKG / package).glob("*/__init__.py")}
        assert sorted(units - set(floors)) == [], f"units of gearnet/{package} not placed in docs/architecture.md"
        assert sorted(set(floors) - units) == [], f"docs/architecture.md places units gearnet/{package} lacks"


def test_no_import_runs_up_or_sideways_inside_a_package(graph, inner_floors):
    bad = [v for package, floors in inner_floors.items() for v in inner_violations(graph, package, floors)]
    assert not bad, "imports against the floors inside a package (docs/architecture.md):\n" + "\n".join(bad)


def test_no_folder_holds_more_than_twelve_modules():
    crowded = []
    for folder in sorted({p.parent for p in PKG.rglob("*.py")}):
        n = len([p for p in folder.glob("*.py") if p.name != "__init__.py"])
        if n > MAX_PER_FOLDER:
            crowded.append(f"{folder.relative_to(ROOT)}: {n} modules")
    assert not crowded, "folders with more than 12 modules: " + ", ".join(crowded)
