"""Rules of the library's surface (issue 36), read with :mod:`ast` like tests/test_architecture.py.

* No module on a floor below ``training`` / ``studies`` (docs/architecture.md: ``utils``,
  ``store``, ``io``, ``features``, ``models``, ``physics``) imports ``hydra`` or ``omegaconf``,
  and no function there takes a parameter annotated ``DictConfig`` (or ``ListConfig``):
  the config tree stops at the anchors (``train.py``, the commands, the studies' entries), which
  hand plain values or settings objects down.  ``gearnet.config``, on floor 1, is the one module
  that composes Hydra configs and is exempt (it is where the anchors compose).
* Inside ``gearnet/training/`` and ``gearnet/studies/`` the config tree stops at the top of the
  experiment: no function takes a parameter annotated ``DictConfig`` / ``ListConfig`` and none
  has an un-annotated parameter named ``cfg``, except the anchors of :data:`CONFIG_ANCHORS`
  (``training.experiment.run`` and the conversion it calls first); no module imports ``hydra`` or
  ``omegaconf`` except the anchors' modules (:data:`HYDRA_ANCHOR_MODULES`).  The studies' entry
  functions take settings objects or plain values (their commands compose and convert), so no
  study is an anchor.  Everything below takes the settings objects of
  ``gearnet.training.model_settings`` / ``gearnet.training.prepare`` or plain arguments.
* No ``print(`` outside ``gearnet/commands/``, ``gearnet/cli.py`` and
  ``gearnet/training/console.py``: the library returns results and logs to
  ``logging.getLogger("gearnet")`` (or its children).

Each check runs on a hand-written snippet that it must flag, so that it can fail.
"""

from __future__ import annotations

import ast
import pathlib

from test_architecture import DOC, PKG, ROOT, read_floors

#: the Hydra composition module (floor 1): the anchors compose through it
CONFIG_MODULES = {"gearnet/config.py"}
#: modules allowed to print: the command line, its subcommands and what train.py prints
PRINTERS = ("gearnet/commands/", "gearnet/cli.py", "gearnet/training/console.py")
CONFIG_TYPES = {"DictConfig", "ListConfig", "Container"}
#: the packages of the experiment and the studies, where the config tree stops at the anchors
UPPER_PACKAGES = ("gearnet/training/", "gearnet/studies/")
#: functions of training/ and studies/ that take the composed config, (module, function) -> why
CONFIG_ANCHORS = {
    ("gearnet/training/experiment.py", "run"): "train.py's task function hands it the composed config",
    ("gearnet/training/experiment.py", "experiment_settings"):
        "run's one conversion of the config tree into settings objects, before anything else",
    ("gearnet/training/experiment.py", "prepare_settings"):
        "the data side of that conversion (tests and scripts that prepare data call it too)",
}
#: modules of training/ and studies/ that may import hydra / omegaconf -> why
HYDRA_ANCHOR_MODULES = {
    "gearnet/training/experiment.py": "the anchors' module: OmegaConf.to_yaml of the resolved config, "
                                      "Hydra's command-line overrides, the model options of configs/model",
}


def hydra_imports(tree: ast.AST) -> list[str]:
    """``hydra`` / ``omegaconf`` imports anywhere in ``tree`` (inside functions too)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names = [node.module or ""]
        else:
            continue
        found += [f"line {node.lineno}: import {n}" for n in names
                  if n.split(".")[0] in ("hydra", "omegaconf")]
    return found


def _annotation_names(annotation: ast.AST | None) -> set[str]:
    if annotation is None:
        return set()
    if isinstance(annotation, ast.Constant) and isinstance(annotation.value, str):  # "DictConfig"
        try:
            annotation = ast.parse(annotation.value, mode="eval")
        except SyntaxError:
            return set()
    out = set()
    for node in ast.walk(annotation):
        if isinstance(node, ast.Name):
            out.add(node.id)
        elif isinstance(node, ast.Attribute):
            out.add(node.attr)
    return out


def config_parameters(tree: ast.AST) -> list[str]:
    """Function parameters annotated with an OmegaConf container type (``DictConfig``, ...)."""
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        a = node.args
        for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs, *filter(None, (a.vararg, a.kwarg))]:
            if _annotation_names(arg.annotation) & CONFIG_TYPES:
                found.append(f"line {node.lineno}: {node.name}({arg.arg}: {ast.unparse(arg.annotation)})")
    return found


def cfg_parameters(tree: ast.AST) -> list[str]:
    """Un-annotated parameters named ``cfg`` (a config tree passed without saying so), lambdas too."""
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        a = node.args
        name = getattr(node, "name", "<lambda>")
        for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs, *filter(None, (a.vararg, a.kwarg))]:
            if arg.arg == "cfg" and arg.annotation is None:
                found.append(f"line {node.lineno}: {name}(cfg)")
    return found


def _function_of(hit: str) -> str:
    """``run`` of ``"line 3: run(cfg: DictConfig)"``."""
    return hit.split(": ", 1)[1].split("(", 1)[0]


def tree_violations(rel: str, tree: ast.AST) -> list[str]:
    """What a module of training/ or studies/ does with the config tree beyond its anchors."""
    hits = [h for h in config_parameters(tree) + cfg_parameters(tree)
            if (rel, _function_of(h)) not in CONFIG_ANCHORS]
    if rel not in HYDRA_ANCHOR_MODULES:
        hits += hydra_imports(tree)
    return [f"{rel} {h}" for h in hits]


def upper_modules() -> list[pathlib.Path]:
    """Modules of ``gearnet/training/`` and ``gearnet/studies/``."""
    return [p for p in sorted(PKG.rglob("*.py")) if str(p.relative_to(ROOT)).startswith(UPPER_PACKAGES)]


def print_calls(tree: ast.AST) -> list[str]:
    """Calls of the builtin ``print`` (``print(...)``; ``builtins.print(...)`` too)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if (isinstance(f, ast.Name) and f.id == "print") or (
                    isinstance(f, ast.Attribute) and f.attr == "print" and isinstance(f.value, ast.Name)
                    and f.value.id == "builtins"):
                found.append(node.lineno)
    return [f"line {n}" for n in sorted(found)]


def lower_modules() -> list[pathlib.Path]:
    """Modules of the packages on floors below ``training`` and ``studies``."""
    floors = read_floors(DOC.read_text())
    top = min(floors["training"], floors["studies"])
    lower = {name for name, floor in floors.items() if floor < top}
    out = []
    for p in sorted(PKG.rglob("*.py")):
        rel = p.relative_to(PKG).parts
        unit = rel[0] if len(rel) > 1 else p.stem
        if unit in lower and str(p.relative_to(ROOT)) not in CONFIG_MODULES:
            out.append(p)
    return out


def _parse(text: str) -> ast.AST:
    return ast.parse(text)


def test_the_hydra_check_flags_a_hand_written_module():
    tree = _parse("import numpy\nfrom omegaconf import OmegaConf\ndef f():\n    import hydra.utils\n"
                  "from .x import hydra\n")
    assert hydra_imports(tree) == ["line 2: import omegaconf", "line 4: import hydra.utils"]


def test_the_config_parameter_check_flags_a_hand_written_module():
    tree = _parse("from __future__ import annotations\n"
                  "def a(cfg: DictConfig, n: int): ...\n"
                  "def b(x, *, c: 'omegaconf.DictConfig | None' = None): ...\n"
                  "class K:\n    def m(self, cfg: Optional[DictConfig]): ...\n"
                  "def ok(cfg: Mapping[str, Any], settings: GeneratorConfig): ...\n")
    assert config_parameters(tree) == ["line 2: a(cfg: DictConfig)",
                                       "line 3: b(c: 'omegaconf.DictConfig | None')",
                                       "line 5: m(cfg: Optional[DictConfig])"]


def test_the_cfg_parameter_check_flags_a_hand_written_module():
    tree = _parse("def a(cfg, n): ...\n"
                  "def b(x, *, cfg=None): ...\n"
                  "class K:\n    def m(self, /, cfg): ...\n"
                  "f = lambda cfg: cfg.model\n"
                  "def ok(cfg: ModelSettings, config, settings): ...\n")
    assert cfg_parameters(tree) == ["line 1: a(cfg)", "line 2: b(cfg)", "line 4: m(cfg)", "line 5: <lambda>(cfg)"]


def test_only_the_named_anchors_may_take_the_config_tree():
    text = ("from omegaconf import DictConfig\n"
            "def run(cfg: DictConfig, output_dir): ...\n"
            "def helper(cfg: DictConfig): ...\n"
            "def fit(cfg, data): ...\n")
    anchor = "gearnet/training/experiment.py"
    assert tree_violations(anchor, _parse(text)) == [f"{anchor} line 3: helper(cfg: DictConfig)",
                                                     f"{anchor} line 4: fit(cfg)"]
    other = "gearnet/studies/transfer.py"  # the same code elsewhere: the anchor's name exempts nothing
    assert tree_violations(other, _parse(text)) == [f"{other} line 2: run(cfg: DictConfig)",
                                                    f"{other} line 3: helper(cfg: DictConfig)",
                                                    f"{other} line 4: fit(cfg)",
                                                    f"{other} line 1: import omegaconf"]


def test_the_anchors_exist_and_take_the_config_tree():
    """The exemptions stay true: each names a function that is there and takes a DictConfig."""
    for (rel, name), why in CONFIG_ANCHORS.items():
        assert why and rel in HYDRA_ANCHOR_MODULES
        hits = [h for h in config_parameters(ast.parse((ROOT / rel).read_text())) if _function_of(h) == name]
        assert hits, f"{rel}: {name} is listed as an anchor but takes no DictConfig (drop it from CONFIG_ANCHORS)"
    for rel in HYDRA_ANCHOR_MODULES:
        assert hydra_imports(ast.parse((ROOT / rel).read_text())), f"{rel} imports no Hydra: drop its exemption"


def test_the_print_check_flags_a_hand_written_module():
    tree = _parse("import builtins, sys\nprint('a')\ndef f(log):\n    log.print('not the builtin')\n"
                  "    builtins.print('b', file=sys.stderr)\n    pprint('c')\n")
    assert print_calls(tree) == ["line 2", "line 5"]


def test_the_lower_floors_are_read_from_the_architecture_table():
    names = {p.relative_to(PKG).parts[0] for p in lower_modules()}
    assert {"physics", "io", "features", "models", "store", "utils"} <= names
    assert not names & {"training", "studies", "deploy", "commands", "cli.py", "config.py"}


def test_no_hydra_below_the_experiment():
    bad = [f"{p.relative_to(ROOT)} {hit}" for p in lower_modules()
           for hit in hydra_imports(ast.parse(p.read_text(), filename=str(p)))]
    assert not bad, ("modules below training/ and studies/ import Hydra or OmegaConf (compose at the anchor, "
                     "pass plain values or settings objects):\n" + "\n".join(bad))


def test_no_config_tree_parameter_below_the_experiment():
    bad = [f"{p.relative_to(ROOT)} {hit}" for p in lower_modules()
           for hit in config_parameters(ast.parse(p.read_text(), filename=str(p)))]
    assert not bad, "functions below training/ and studies/ take a DictConfig:\n" + "\n".join(bad)


def test_no_config_tree_below_the_experiment_and_the_studies_entries():
    modules = upper_modules()
    assert {p.relative_to(PKG).parts[0] for p in modules} == {"training", "studies"}
    bad = [hit for p in modules
           for hit in tree_violations(str(p.relative_to(ROOT)), ast.parse(p.read_text(), filename=str(p)))]
    assert not bad, ("training/ and studies/ pass the config tree below their anchors (take settings objects "
                     "or plain values; anchors: tests/test_api_rules.py CONFIG_ANCHORS):\n" + "\n".join(bad))


def test_no_print_outside_the_console_modules():
    bad = []
    for p in sorted(PKG.rglob("*.py")):
        rel = str(p.relative_to(ROOT))
        if rel.startswith(PRINTERS):
            continue
        bad += [f"{rel} {hit}" for hit in print_calls(ast.parse(p.read_text(), filename=str(p)))]
    assert not bad, ("print() outside gearnet/commands/, gearnet/cli.py and gearnet/training/console.py "
                     "(return the text, or log to logging.getLogger('gearnet')):\n" + "\n".join(bad))
