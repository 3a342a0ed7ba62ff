"""The import directions of docs/architecture.md, enforced on the source tree.

Every module of tlkit/, automata/, learners/ and verify/ is parsed with :mod:`ast`; every import
it makes counts, wherever it stands (module level, inside a function, under ``TYPE_CHECKING``),
and so does every ``importlib.import_module("…")`` with a literal name. A package ``__init__``'s
lazy ``_HOME`` map is that package re-exporting its own modules: it is allowed, but each target
module must exist and define the name. The checker runs on synthetic source too, one case per
rule, so that a checker that saw nothing could not pass.

The import-time budgets (tlkit 0.3 s, learners and verify 0.5 s) are measured in fresh interpreters.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tlkit", "automata", "learners", "verify")

# Layer -> the layers its modules may import (itself included). The command layer is
# tlkit/cli.py and every */commands/ package; it alone may import everything.
# "learners" and "verify" name the packages' own __init__ (their lazy facades): importing
# the facade ``learners`` pulls in every learners subpackage, so only runs and commands may.
LIBRARY = (
    "tlkit", "automata", "learners.model", "learners.spec", "learners.envs", "learners.qlearning",
    "verify", "learners.analysis", "learners.runs", "learners",
)
ALLOWED: dict[str, frozenset[str]] = {
    "tlkit": frozenset({"tlkit"}),
    "automata": frozenset({"tlkit", "automata"}),
    "learners.model": frozenset({"tlkit", "automata", "learners.model"}),
    "learners.spec": frozenset({"tlkit", "automata", "learners.model", "learners.spec"}),
    "learners.envs": frozenset({"tlkit", "automata", "learners.model", "learners.spec", "learners.envs"}),
    "learners.qlearning": frozenset(
        {"tlkit", "automata", "learners.model", "learners.spec", "learners.envs", "learners.qlearning"}
    ),
    "verify": frozenset({"tlkit", "automata", "learners.model", "verify"}),
    "learners.analysis": frozenset(
        {"tlkit", "automata", "learners.model", "learners.spec", "learners.envs", "learners.qlearning", "verify",
         "learners.analysis"}
    ),
    "learners.runs": frozenset(LIBRARY),
    "learners": frozenset(LIBRARY),
    "commands": frozenset(LIBRARY) | {"commands"},
}
COMMAND_MODULES = ("tlkit.cli", "tlkit.__main__", "tlkit.commands", "automata.commands", "learners.commands",
                   "verify.commands")
LEARNERS_SUBPACKAGES = ("model", "spec", "envs", "qlearning", "analysis", "runs")


def layer(module: str) -> str | None:
    """The layer of a module of the tree, or None for a module outside it (numpy, the standard library)."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    if any(module == c or module.startswith(c + ".") for c in COMMAND_MODULES):
        return "commands"
    if parts[0] == "learners" and len(parts) > 1:
        if parts[1] in LEARNERS_SUBPACKAGES:
            return f"learners.{parts[1]}"
        raise AssertionError(f"{module}: a learners module outside the subpackages has no layer")
    return parts[0]


@dataclass(frozen=True)
class Import:
    line: int
    target: str


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_package(module: str) -> bool:
    return (ROOT / Path(*module.split(".")) / "__init__.py").is_file()


def exists(module: str) -> bool:
    return is_package(module) or (ROOT / Path(*module.split("."))).with_suffix(".py").is_file()


def imports(source: str, module: str, package: bool) -> list[Import]:
    """Every module of the tree that ``source`` (the text of ``module``) imports, with its line."""
    tree = ast.parse(source)
    base = module if package else module.rpartition(".")[0]  # what `from . import x` is relative to
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(Import(node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base.split(".")[: len(base.split(".")) - (node.level - 1)]
                source_module = ".".join(anchor + ([node.module] if node.module else []))
            else:
                source_module = node.module or ""
            for alias in node.names:
                candidate = f"{source_module}.{alias.name}"
                # `from pkg import sub` imports the submodule pkg.sub when there is one
                found.append(Import(node.lineno, candidate if exists(candidate) else source_module))
        elif isinstance(node, ast.Call) and _is_import_module(node.func):
            if node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                found.append(Import(node.lineno, node.args[0].value))
    return [i for i in found if layer(i.target) is not None]


def _is_import_module(func: ast.expr) -> bool:
    if isinstance(func, ast.Attribute):
        return func.attr == "import_module"
    return isinstance(func, ast.Name) and func.id in {"import_module", "__import__"}


def lazy_map(source: str) -> dict[str, str]:
    """A package __init__'s ``_HOME = {name: module}``, or {}."""
    for node in ast.parse(source).body:
        if (isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name)
                and node.targets[0].id == "_HOME"):
            value = ast.literal_eval(node.value)
            assert isinstance(value, dict)
            return value
    return {}


def violations(source: str, module: str, package: bool = False) -> list[str]:
    """The wrong-way imports of ``module``, one message each: importer, line, forbidden target."""
    own = layer(module)
    assert own is not None, module
    allowed = ALLOWED[own]
    messages = []
    for found in imports(source, module, package):
        target = layer(found.target)
        if target not in allowed:
            messages.append(
                f"{module} line {found.line} imports {found.target} ({own} -> {target}; "
                f"{own} may import only {', '.join(sorted(allowed))})"
            )
    return messages


def sources() -> list[Path]:
    return sorted(p for package in PACKAGES for p in (ROOT / package).rglob("*.py"))


def test_the_tree_is_seen() -> None:
    """The walk finds the modules and their imports, so the direction test has something to check."""
    modules = {module_name(p) for p in sources()}
    assert {"tlkit.cli", "automata.translation", "learners.model.grid", "verify.verifier"} <= modules
    assert len(modules) > 100
    grid = ROOT / "learners/model/grid.py"
    assert any(i.target.startswith("tlkit") for i in imports(grid.read_text(), "learners.model.grid", False))


def test_imports_follow_the_allowed_directions() -> None:
    messages = []
    for path in sources():
        module = module_name(path)
        messages.extend(violations(path.read_text(encoding="utf-8"), module, path.name == "__init__.py"))
    assert not messages, "wrong-way imports:\n" + "\n".join(messages)


def argv_drivers(source: str, module: str, package: bool = False) -> list[str]:
    """Imports of the command line's entry point (``tlkit.cli``): a module that drives a command by its argv."""
    return [f"{module} line {i.line} imports {i.target}: call the library function instead of a command's argv"
            for i in imports(source, module, package) if i.target == "tlkit.cli" and module != "tlkit.__main__"]


def test_no_module_drives_a_command_through_its_argv() -> None:
    """Studies, the demo and the commands call library functions; only ``python -m tlkit`` runs :func:`tlkit.cli.main`."""
    messages = []
    for path in sources():
        messages.extend(argv_drivers(path.read_text(encoding="utf-8"), module_name(path), path.name == "__init__.py"))
    assert not messages, "\n".join(messages)


@pytest.mark.parametrize("module", ["tlkit.commands.demo", "learners.commands.sweep", "verify.commands.verify"])
def test_the_checker_catches_a_command_that_drives_another_by_argv(module: str) -> None:
    found = argv_drivers("def run(args):\n    from tlkit.cli import main\n    return main(['train'])\n", module)
    assert len(found) == 1 and found[0].startswith(f"{module} line 2 imports tlkit.cli")


@pytest.mark.parametrize("package", ["tlkit", "automata", "learners", "verify"])
def test_lazy_maps_name_modules_that_define_the_names(package: str) -> None:
    home = lazy_map((ROOT / package / "__init__.py").read_text(encoding="utf-8"))
    assert home, f"{package}/__init__.py has no _HOME map"
    for name, module in home.items():
        assert module.split(".")[0] == package, f"{package}._HOME[{name!r}] = {module!r} is another package's module"
        assert exists(module), f"{package}._HOME[{name!r}] names {module!r}, which does not exist"
        path = ROOT / Path(*module.split("."))
        path = path / "__init__.py" if is_package(module) else path.with_suffix(".py")
        assert name in _top_level_names(path.read_text(encoding="utf-8")), f"{module} does not define {name}"


def _top_level_names(source: str) -> set[str]:
    names: set[str] = set()
    for node in ast.parse(source).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                names.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names.update((alias.asname or alias.name).split(".")[0] for alias in node.names)
    return names


# One synthetic wrong-way import per rule: (importing module, source text, the target the message must name).
WRONG_WAY = [
    ("tlkit.formula", "import automata\n", "automata"),
    ("tlkit.parser", "def f():\n    from learners.model import grid\n", "learners.model.grid"),
    ("tlkit.trace", "import importlib\nimportlib.import_module('verify.stats')\n", "verify.stats"),
    ("automata.fsa", "from learners.model.team import Team\n", "learners.model.team"),
    ("automata.tables", "def f():\n    import verify\n", "verify"),
    ("learners.model.grid", "from learners.spec.product import Product\n", "learners.spec.product"),
    ("learners.model.grid", "from learners.qlearning.training import format_bytes\n", "learners.qlearning.training"),
    ("learners.model.team", "def f():\n    from verify.stats import clopper_pearson\n", "verify.stats"),
    ("learners.model.game", "from ..envs import grid_env\n", "learners.envs.grid_env"),
    ("learners.spec.product", "from learners.envs.spaces import space_index\n", "learners.envs.spaces"),
    ("learners.spec.rewards", "import verify.chain\n", "verify.chain"),
    ("learners.envs.spec_env", "from learners.qlearning import on_env\n", "learners.qlearning.on_env"),
    ("learners.envs.grid_env", "from verify import verify_run\n", "verify"),
    ("learners.qlearning.semi", "from learners.analysis.rollout import greedy_rollout\n",
     "learners.analysis.rollout"),
    ("learners.qlearning.kernels", "from verify.rollout import simulate\n", "verify.rollout"),
    ("verify.sources", "from learners import load_policy\n", "learners"),
    ("verify.rollout", "from learners.spec.product import Product\n", "learners.spec.product"),
    ("verify.env.blackbox", "def f():\n    from learners.envs.spec_env import SpecEnv\n", "learners.envs.spec_env"),
    ("verify.chain", "from learners.qlearning.training import format_bytes\n", "learners.qlearning.training"),
    ("verify.runs", "from verify.commands import _verify\n", "verify.commands._verify"),
    ("learners.analysis.rollout", "from learners.runs.rundir import train_run\n", "learners.runs.rundir"),
    ("learners.analysis.alignment", "from tlkit.cli import main\n", "tlkit.cli"),
    ("learners.runs.sweep.tasks", "from verify.commands import _verify\n", "verify.commands._verify"),
    ("learners.runs.rundir", "def f():\n    from tlkit import cli\n", "tlkit.cli"),
    ("learners.runs.sweep.tasks", "import importlib\nimportlib.import_module('learners.commands.train')\n",
     "learners.commands.train"),
    ("learners.model.policy", "from .. import spec\n", "learners.spec"),
]


@pytest.mark.parametrize(("module", "source", "target"), WRONG_WAY, ids=[f"{m}->{t}" for m, _, t in WRONG_WAY])
def test_the_checker_catches_a_wrong_way_import(module: str, source: str, target: str) -> None:
    found = violations(source, module)
    assert len(found) == 1, found
    assert found[0].startswith(f"{module} line ") and f" imports {target} (" in found[0]


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("tlkit.cli", "from learners.commands import train\nfrom verify.commands import _verify\n"),
        ("learners.commands.train", "import learners\nfrom learners.runs.rundir import train_run\n"),
        ("verify.sources", "from learners.model.policy import load_policy\nimport automata, tlkit\n"),
        ("learners.analysis.alignment", "from verify.optimal import optimal_probability\n"),
        ("learners.runs.demo", "import learners, verify\nfrom learners.qlearning.semi import SemiDecentralizedQ\n"),
        ("learners.spec.product", "from . import rewards\nfrom ..model.game import TeamGame\n"),
        ("automata.fsa", "import numpy\nfrom tlkit.errors import TlkitError\n"),
    ],
)
def test_the_checker_lets_the_allowed_directions_through(module: str, source: str) -> None:
    assert violations(source, module) == []


def test_relative_imports_resolve_from_a_package_init() -> None:
    assert [i.target for i in imports("from .grid import GridGame\n", "learners.model", True)] == [
        "learners.model.grid"
    ]
    assert [i.target for i in imports("from ..spec import product\n", "learners.model.grid", False)] == [
        "learners.spec.product"
    ]


# ---------------------------------------------------------------------------------------------
# import time and what an import pulls in

HEAVY = ("numba", "gymnasium", "pettingzoo", "scipy", "matplotlib")


def _fresh_import(module: str) -> tuple[float, float, set[str]]:
    """Wall-clock and CPU seconds to import ``module`` in a fresh interpreter, and the heavy packages it loaded."""
    code = textwrap.dedent(
        f"""
        import sys, time
        wall, cpu = time.perf_counter(), time.process_time()
        import {module}
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        heavy = sorted(m for m in {HEAVY!r} if m in sys.modules)
        print(wall, cpu, ",".join(heavy))
        """
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    wall, cpu, heavy = result.stdout.split(" ")
    return float(wall), float(cpu), set(filter(None, heavy.strip().split(",")))


@pytest.mark.parametrize(("module", "budget"), [("tlkit", 0.3), ("learners", 0.5), ("verify", 0.5)])
def test_import_time(module: str, budget: float) -> None:
    """The best of three fresh imports, in CPU seconds: the work the import does.

    Wall-clock time is reported beside it; on a machine shared with other work (the two cores of CI
    running the suite on both) it also counts the time the import waited for a core.
    """
    runs = [_fresh_import(module)[:2] for _ in range(3)]
    wall, cpu = min(w for w, _ in runs), min(c for _, c in runs)
    assert cpu <= budget, f"import {module} took {cpu:.3f} CPU seconds, {wall:.3f} s wall-clock (budget {budget} s)"


@pytest.mark.parametrize("module", ["tlkit", "learners", "verify"])
def test_import_pulls_in_no_heavy_package(module: str) -> None:
    assert _fresh_import(module)[2] == set()
