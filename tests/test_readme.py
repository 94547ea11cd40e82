"""Every command in the README's ```bash blocks still runs, checked without running the heavy ones.

Per command (backslash continuations joined, ``# comments`` dropped, a redirection ``> file`` or a
pipe cut off):

- ``python train.py OVERRIDES``: the overrides compose with :func:`gearnet.config.compose`; with
  ``-m`` (a sweep) the sweep's first job composes (each comma list at its first value), and so
  does every other value of each list, the other lists at their first;
- ``gearnet SUB ARGS``: :func:`gearnet.cli.build_parser` then ``parse_args``; ``gearnet simulate``
  and ``gearnet detectability`` also compose their overrides (configs/train.yaml and
  configs/detectability.yaml) unless ``--config`` names a settings file;
- ``python -m MODULE``: :func:`importlib.util.find_spec` finds the module;
- ``make TARGET``: a target of the Makefile (``VAR=value`` arguments aside);
- ``bash SCRIPT``: the script exists;
- ``dask scheduler|worker ARGS``: Dask distributed's command of that name imports (the
  ``cluster`` extra);
- ``source`` and ``cd`` lines are skipped.

Placeholders: ``<date_time>``-style words and ``CKPT`` are plain strings to the parsers; in a
Hydra override a ``<...>`` word is replaced by ``PLACEHOLDER`` before composing (a path-valued key
then composes as any string).  Any other command form fails the test, so that a command the test
cannot check is not added silently.
"""

from __future__ import annotations

import importlib.util
import pathlib
import re
import shlex

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAKEFILE = ROOT / "Makefile"
BASH_BLOCK = re.compile(r"^```bash\n(?P<body>.*?)^```", re.S | re.M)
PLACEHOLDER = re.compile(r"<[A-Za-z_][A-Za-z0-9_]*>")
SHELL_CUT = {">", ">>", "2>", "2>&1", "|", "&&", ";", "<", "&"}
# gearnet subcommands whose positional overrides compose a config: subcommand -> config name
COMPOSED = {"simulate": "train", "detectability": "detectability"}


class CommandError(AssertionError):
    """A README command that would not run: names the command and why."""


def bash_commands(text: str) -> list[str]:
    """The commands of every ```bash block of ``text``, one string per command."""
    out = []
    for block in BASH_BLOCK.finditer(text):
        pending = ""
        for line in block["body"].splitlines():
            if line.rstrip().endswith("\\"):
                pending += line.rstrip()[:-1] + " "
                continue
            line, pending = pending + line, ""
            if shlex.split(line, comments=True):
                out.append(line.strip())
        if pending.strip():
            out.append(pending.strip())
    return out


def words(command: str) -> list[str]:
    """The command's words, comments dropped and cut at a redirection or pipe."""
    try:
        tokens = shlex.split(command, comments=True)
    except ValueError as exc:
        raise CommandError(f"{command!r}: not a shell command ({exc})") from None
    for i, tok in enumerate(tokens):
        if tok in SHELL_CUT or tok.startswith((">", "2>")):
            return tokens[:i]
    return tokens


def sweep_values(override: str) -> list[str]:
    """``key=a,b,c`` -> ``[key=a, key=b, key=c]`` (commas inside brackets or quotes are kept)."""
    key, sep, value = override.partition("=")
    if not sep:
        return [override]
    depth, quote, start, out = 0, None, 0, []
    for i, ch in enumerate(value):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[({":
            depth += 1
        elif ch in "])}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(value[start:i])
            start = i + 1
    return [f"{key}={v}" for v in [*out, value[start:]]]


def sweep_jobs(overrides: list[str]) -> list[list[str]]:
    """The sweep's first job (every comma list at its first value), then one job per other value
    of each list (the other lists at their first): every value of the sweep composes once."""
    values = [sweep_values(o) for o in overrides]
    first = [v[0] for v in values]
    return [first] + [first[:i] + [v] + first[i + 1:] for i, vs in enumerate(values) for v in vs[1:]]


def check_overrides(command: str, overrides: list[str], config_name: str = "train") -> None:
    from gearnet.config import compose

    overrides = [PLACEHOLDER.sub("PLACEHOLDER", o) for o in overrides]
    try:
        compose(overrides, config_name=config_name)
    except Exception as exc:  # Hydra's and OmegaConf's errors
        raise CommandError(f"{command!r}: overrides {overrides} do not compose with configs/"
                           f"{config_name}.yaml: {type(exc).__name__}: {exc}") from None


def make_targets(makefile: pathlib.Path = MAKEFILE) -> set[str]:
    rule = re.compile(r"^(?P<names>[A-Za-z0-9_.\-][A-Za-z0-9_.\- ]*?)\s*:(?![=:])", re.M)
    return {n for m in rule.finditer(makefile.read_text()) for n in m["names"].split()}


def check(command: str, makefile: pathlib.Path = MAKEFILE) -> str:
    """Check one README command; returns what was checked (for the test's id), raises
    :class:`CommandError` where the command would not run."""
    argv = words(command)
    if not argv:
        raise CommandError(f"{command!r}: empty command")
    head, args = argv[0], argv[1:]
    if head in {"source", "cd"}:
        return "skipped"
    if head == "make":
        targets = [a for a in args if "=" not in a and not a.startswith("-")]
        unknown = sorted(set(targets) - make_targets(makefile))
        if unknown:
            raise CommandError(f"{command!r}: {unknown} not a target of {makefile.name} "
                               f"(targets: {sorted(make_targets(makefile))})")
        return "make target"
    if head == "bash":
        if not args or not (ROOT / args[0]).is_file():
            raise CommandError(f"{command!r}: script {args[:1]} not found under {ROOT}")
        return "bash script exists"
    if head == "dask":
        if args[:1] not in (["scheduler"], ["worker"]):
            raise CommandError(f"{command!r}: dask {args[:1]}: this test checks dask scheduler and dask worker")
        module = f"distributed.cli.dask_{args[0]}"
        if importlib.util.find_spec("distributed") is None or importlib.util.find_spec(module) is None:
            raise CommandError(f"{command!r}: {module} not found (pip install 'gearnet[cluster]')")
        return "dask command found"
    if head == "python" and args[:1] == ["-m"]:
        if len(args) < 2:
            raise CommandError(f"{command!r}: python -m without a module")
        try:
            spec = importlib.util.find_spec(args[1])
        except ImportError as exc:  # a parent package missing or not a package
            raise CommandError(f"{command!r}: module {args[1]} not found ({exc})") from None
        if spec is None:
            raise CommandError(f"{command!r}: module {args[1]} not found")
        return "module found"
    if head == "python" and args[:1] == ["train.py"]:
        rest = args[1:]
        sweep = any(a in {"-m", "--multirun"} for a in rest)
        rest = [a for a in rest if a not in {"-m", "--multirun"}]
        flags = [a for a in rest if a.startswith("-") and not a.startswith("~")]
        if flags:
            raise CommandError(f"{command!r}: train.py flags {flags} are not checked by this test")
        for job in sweep_jobs(rest) if sweep else [rest]:
            check_overrides(command, job)
        return "composes"
    if head == "gearnet":
        from gearnet.cli import build_parser

        parser, _ = build_parser(args)
        try:
            ns = parser.parse_args(args)
        except SystemExit:
            raise CommandError(f"{command!r}: gearnet's parser rejects {args} (its message is above)") from None
        if ns.command is None:
            raise CommandError(f"{command!r}: no gearnet subcommand")
        if ns.command in COMPOSED and getattr(ns, "config", None) is None:
            check_overrides(command, list(ns.overrides), COMPOSED[ns.command])
            return "parses and composes"
        return "parses"
    raise CommandError(f"{command!r}: no check for commands starting with {head!r} (tests/test_readme.py)")


README_COMMANDS = bash_commands(README.read_text())


def section(text: str, title: str) -> str:
    """The text of the README's ``## title`` section."""
    m = re.search(rf"^## {re.escape(title)}\n(?P<body>.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"README.md: no '## {title}' section"
    return m["body"]


def test_the_two_commands_and_a_short_day():
    text = README.read_text()
    assert [words(c) for c in bash_commands(section(text, "The two commands"))] == [["make", "train"], ["make", "test"]]
    day = bash_commands(section(text, "A day with gearnet"))
    assert 10 <= len(day) <= 20, f"'A day with gearnet' has {len(day)} commands (at most 20)"
    assert all("#" in c for c in day), "every command of the day has its one-line comment"


@pytest.mark.parametrize("command", README_COMMANDS, ids=[c[:60] for c in README_COMMANDS])
def test_readme_command_runs(command):
    check(command)


SNIPPET = """Some text.

```bash
source .venv/bin/activate          # skipped
python train.py -m model=anfis,svm 'features.names=[rms,std]' features.k=1,2   # a sweep
gearnet simulate --out /tmp/x.h5 data.segments_per_class=3 \\
        seed=1                     # continued
gearnet report logs/diagnosis/multiruns/<date_time> > out.md
make test
```

```text
not a command
```
"""


def test_snippet_is_split_into_commands():
    cmds = bash_commands(SNIPPET)
    assert len(cmds) == 5
    assert words(cmds[2]) == ["gearnet", "simulate", "--out", "/tmp/x.h5", "data.segments_per_class=3", "seed=1"]
    assert words(cmds[3]) == ["gearnet", "report", "logs/diagnosis/multiruns/<date_time>"]
    assert sweep_values("features.k=1,2") == ["features.k=1", "features.k=2"]
    assert sweep_values("data.channels=[a1,a2]") == ["data.channels=[a1,a2]"]
    assert sweep_jobs(["a=1,2", "b=x", "c=[3,4],5"]) == [
        ["a=1", "b=x", "c=[3,4]"], ["a=2", "b=x", "c=[3,4]"], ["a=1", "b=x", "c=5"]]
    for cmd in cmds:
        check(cmd)


@pytest.mark.parametrize("command, why", [
    ("python train.py features.kk=3", "do not compose"),              # a misspelt key
    ("python train.py model=anfiss", "do not compose"),               # a misspelt group option
    ("python train.py -m model=anfis,svmm", "do not compose"),        # a misspelt option in a sweep
    ("python train.py features.k=1,2", "do not compose"),             # a sweep without -m
    ("gearnet simulate --outt /tmp/x.h5", "parser rejects"),          # a misspelt flag
    ("gearnet simulate data.segments_per_clas=3", "do not compose"),  # a misspelt override
    ("gearnet detectability study.repeatz=3", "do not compose"),
    ("gearnet simulat --out x.h5", "parser rejects"),                 # a misspelt subcommand
    ("gearnet predict new.csv", "parser rejects"),                    # a required argument missing
    ("python -m gearnet.physics.no_such_module", "not found"),
    ("python -m gearnet.cli.not_a_package", "not found"),
    ("make trian", "not a target"),
    ("bash scripts/no_such_script.sh", "not found"),
    ("pip install gearnet", "no check"),
])
def test_a_bad_command_fails(command, why):
    with pytest.raises(CommandError, match=why):
        check(command)


def test_make_targets_are_read_from_the_makefile(tmp_path):
    mk = tmp_path / "Makefile"
    mk.write_text("PY := x\n.PHONY: a b\na: b\n\techo a\nb c:\n\techo b\n$(STAMP): y\n")
    assert make_targets(mk) == {".PHONY", "a", "b", "c"}
    check("make a c VAR=1", makefile=mk)
    with pytest.raises(CommandError, match=r"\['d'\] not a target"):
        check("make d", makefile=mk)
