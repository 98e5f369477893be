"""A cycle finder over an import graph, for the import tests (``test_layers.py``, ``test_sac_imports.py``)."""

from __future__ import annotations


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """One cycle through each back edge a depth-first search finds (empty: the graph is acyclic)."""
    found: list[list[str]] = []
    state, path = dict.fromkeys(edges, "new"), []

    def visit(node: str) -> None:
        state[node] = "open"
        path.append(node)
        for nxt in sorted(edges[node]):
            if state[nxt] == "open":
                found.append([*path[path.index(nxt) :], nxt])
            elif state[nxt] == "new":
                visit(nxt)
        path.pop()
        state[node] = "done"

    for node in sorted(edges):
        if state[node] == "new":
            visit(node)
    return found
