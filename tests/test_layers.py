"""The modules of ikrl import in layers (docs/architecture.md, "Layers"), and without cycles.

Read from the source with ast (nothing is imported). Two kinds of import are told apart:

- **module level**: a statement in a module's body, also under ``if``/``try``; it runs when the module is
  imported. These never import from a higher layer, and they form no cycle.
- **function level**: a statement inside a function, run when it is called. They go to a higher layer only where
  ``UPWARD_CALLS`` lists them, each with why; all imports together, those listed left out, form no cycle.

Imports under ``if TYPE_CHECKING:`` never run and are for annotations only: they are held to the layers (never
upward) but not counted in cycles (``ikrl.latent.models`` names ``LatentConfig``, whose module builds models).

A unit is a top-level module (``ikrl.grid``) or a subpackage with all its modules (``ikrl.sac``); cycles are
looked for between modules, so two modules of one subpackage that need each other count too.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

from import_graph import cycles

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "ikrl"

# Bottom to top; a unit imports from its own layer or the layers below it.
LAYERS = [
    # foundations: plain checks, files, arm geometry, statistics, the file layout
    {"ikrl", "kinematics", "targets", "validation", "io", "kernels", "process", "stats", "paths", "resume", "attempts"},
    # the arm and what works on it; MLflow
    {"env", "solvers", "data", "histories", "tracking", "comparison"},
    # the evaluation protocol (the SAC learning curve evaluates inside training)
    {"evaluate"},
    # the learners
    {"latent", "sac"},
    # what a config asks for: the variants registry and the runs of the grid
    {"variants", "grid"},
    # results to tables, figures, archive (also of a run part-way) and docs; one training job; the commands' argument checks
    {
        "tables",
        "figures",
        "figure_specs",
        "figure_catalogue",
        "archive",
        "progress",
        "render",
        "training_jobs",
        "arguments",
    },
    # the command line
    {"cli", "__main__"},
]

# Function-level imports that go to a higher layer: (importing module, imported module) -> why.
UPWARD_CALLS = {
    ("ikrl.validation", "ikrl.grid"): "check_workflow_config, the Snakefile's one config check, ends with "
    "grid.check_config (what the schema cannot check)",
    ("ikrl.evaluate", "ikrl.variants"): "an evaluation file's provenance check names the registered variants",
}


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for path in (SRC / PACKAGE).rglob("*.py")}


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def layer(module: str) -> int:
    (index,) = [i for i, units in enumerate(LAYERS) if unit(module) in units]
    return index


MODULE, FUNCTION, TYPING = "module level", "function level", "TYPE_CHECKING"


@functools.cache
def imports(module: str) -> tuple[tuple[str, str], ...]:
    """(imported ikrl module, MODULE / FUNCTION / TYPING) of every import statement in ``module``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[str, str]] = []

    def visit(node: ast.AST, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            inside = where
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                inside = FUNCTION
            elif isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                inside = TYPING
            names: list[str] = []
            if isinstance(child, ast.Import):
                names = [alias.name for alias in child.names]
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:  # relative: from the package (level 1) or above
                    parent = package.rsplit(".", child.level - 1)[0] if child.level > 1 else package
                    base = f"{parent}.{base}" if base else parent
                # ``from ikrl import grid`` imports the module ikrl.grid; ``from ikrl.grid import x`` ikrl.grid
                names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base for alias in child.names]
            found.extend((name, inside) for name in names if name in MODULES and name != module)
            visit(child, inside)

    visit(ast.parse(path.read_text()), MODULE)
    return tuple(found)


def graph(kinds: set[str]) -> dict[str, set[str]]:
    """Who imports whom, by the imports of the given kinds, leaving out the listed upward calls."""
    return {m: {name for name, kind in imports(m) if kind in kinds and (m, name) not in UPWARD_CALLS} for m in MODULES}


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert cycles({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []


def test_every_module_has_a_layer():
    assert [m for m in MODULES if not any(unit(m) in units for units in LAYERS)] == []
    assert sum(len(units) for units in LAYERS) == len(set().union(*LAYERS))  # no unit in two layers


def test_the_walk_sees_every_kind_of_import():
    assert {("ikrl.latent.kinds", MODULE), ("ikrl.sac.config", FUNCTION)} <= set(imports("ikrl.grid"))
    assert ("ikrl.latent.config", TYPING) in imports("ikrl.latent.models")


def test_no_module_level_or_typing_import_goes_to_a_higher_layer():
    upward = [
        f"{m} (layer {layer(m)}) imports {name} (layer {layer(name)}) at {kind}"
        for m in MODULES
        for name, kind in imports(m)
        if kind != FUNCTION and layer(name) > layer(m)
    ]
    assert upward == []


def test_function_level_imports_go_up_only_where_listed():
    upward = {(m, name) for m in MODULES for name, kind in imports(m) if kind == FUNCTION and layer(name) > layer(m)}
    assert upward == set(UPWARD_CALLS)


def test_module_level_imports_form_no_cycle():
    assert cycles(graph({MODULE})) == []


def test_module_and_function_level_imports_together_form_no_cycle():
    assert cycles(graph({MODULE, FUNCTION})) == []


def test_no_private_name_is_imported_from_another_module():
    """A leading underscore means "this module's own": no ikrl module imports such a name from another
    (dunders such as ``__version__`` are public). Imports are absolute (none relative), so this sees them all."""
    private, relative = [], []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                relative.append(f"{module}: from {'.' * node.level}{node.module or ''} import ...")
            if isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").startswith(PACKAGE):
                private += [f"{module} imports {alias.name} from {node.module}" for alias in node.names
                            if alias.name.startswith("_") and not alias.name.startswith("__")]  # fmt: skip
    assert relative == []
    assert private == []
