"""The modules of ikrl.sac import each other without cycles, counting every import (test_layers.py checks the
layers and the private names of the whole package).

Read from the source with ast (nothing is imported): every import statement counts, also those under
``if TYPE_CHECKING:`` and inside functions, since a cycle there is still two modules that need each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

from import_graph import cycles

SAC = Path(__file__).resolve().parents[1] / "src" / "ikrl" / "sac"
PACKAGE = "ikrl.sac"
MODULES = {f"{PACKAGE}.{path.stem}" if path.stem != "__init__" else PACKAGE: path for path in SAC.glob("*.py")}


def imports(module: str) -> list[tuple[str, list[str]]]:
    """(imported module, names imported from it) of every import statement in ``module``."""
    found = []
    package = module if module == PACKAGE else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(MODULES[module].read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package (level 1) or above
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            for alias in node.names:
                if f"{base}.{alias.name}" in MODULES:  # a submodule: ``from ikrl.sac import numpy_acting``
                    found.append((f"{base}.{alias.name}", []))
                else:
                    found.append((base, [alias.name]))
    return found


def graph() -> dict[str, set[str]]:
    return {module: {name for name, _ in imports(module) if name in MODULES} - {module} for module in MODULES}


def test_the_sac_modules_import_each_other_without_cycles():
    edges = graph()
    assert edges[f"{PACKAGE}.population"] >= {f"{PACKAGE}.loop", f"{PACKAGE}.stacked"}  # the walk sees imports
    assert cycles(edges) == []
