"""Checks of single settings, shared by the environment, the datasets and the SAC and latent configs.

Each ``require_*`` function raises ValueError whose message starts with the setting's name as the
caller passes it (``"n_joints"``, ``"SACConfig.gamma"``, ``"sizes['val']"``) and ends with the
value it got, and otherwise returns the value as a plain Python ``int`` / ``float`` / ``bool``.
Callers decide whether to keep the converted value or only check: a config that stores what it
was given keeps doing so.

What counts as a number: ``int``, ``float`` and numpy integer and floating scalars; never a
``bool`` (``True`` is an ``int`` to Python, but a flag where a count belongs is a mistake).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal, TypeGuard, overload

import numpy as np


def is_int(value: Any) -> TypeGuard[int]:
    """An integer that is not a bool (Python or numpy)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def is_real(value: Any) -> bool:
    """A real number that is not a bool (Python or numpy; NaN and infinities included)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


@overload
def require_int(name: str, value: Any, minimum: int | None = None, *, allow_none: Literal[False] = False) -> int: ...
@overload
def require_int(name: str, value: Any, minimum: int | None = None, *, allow_none: bool) -> int | None: ...
def require_int(name: str, value: Any, minimum: int | None = None, *, allow_none: bool = False) -> int | None:
    """``value`` as an int, if it is an integer ``>= minimum`` (or None where ``allow_none``)."""
    if allow_none and value is None:
        return None
    if not is_int(value) or (minimum is not None and value < minimum):
        bound = "" if minimum is None else f" >= {minimum}"
        expected = f"None or an int{bound}" if allow_none else f"an int{bound}"
        raise ValueError(f"{name} must be {expected}, got {value!r}")
    return int(value)


def require_real(
    name: str, value: Any, *, greater_than: float | None = None, at_least: float | None = None, note: str = ""
) -> float:
    """``value`` as a float, if it is a finite real number ``> greater_than`` / ``>= at_least``.

    ``note``: a hint appended to the message in parentheses (what a boundary value means)."""
    finite = is_real(value) and math.isfinite(value)
    too_small = finite and (
        (greater_than is not None and not value > greater_than) or (at_least is not None and not value >= at_least)
    )
    if not finite or too_small:
        bound = (f" > {greater_than}" if greater_than is not None else "") + (
            f" >= {at_least}" if at_least is not None else ""
        )
        hint = f" ({note})" if note else ""
        raise ValueError(f"{name} must be a finite number{bound}{hint}, got {value!r}")
    return float(value)


def require_bool(name: str, value: Any) -> bool:
    """``value`` as a bool, if it is one (Python or numpy); 0 and 1 are not."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def require_choice(name: str, value: Any, choices: Sequence[Any]) -> Any:
    """``value``, if it is one of ``choices``."""
    if value not in tuple(choices):
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {value!r}")
    return value


def require_known_keys(name: str, data: Any, known: Sequence[str]) -> dict[str, Any]:
    """``data`` (a mapping whose keys are all in ``known``: a config's fields) as a dict."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{name} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"unknown {name} keys {unknown}; known keys: {sorted(known)}")
    return dict(data)


def require_layer_sizes(name: str, value: Any, *, non_empty: bool = False) -> tuple[int, ...]:
    """``value`` (a list or tuple of positive ints: hidden-layer widths) as a tuple of ints."""
    sizes = tuple(value) if isinstance(value, (list, tuple)) else None
    if sizes is None or (non_empty and not sizes) or not all(is_int(v) and v >= 1 for v in sizes):
        what = "a non-empty sequence" if non_empty else "a sequence"
        raise ValueError(f"{name} must be {what} of positive ints, got {value!r}")
    return tuple(int(v) for v in sizes)


# ----------------------------------------------------------------------------- files the tables read


def check_complete_csv(text: str) -> None:
    """A CSV's text as its writer (pandas' ``to_csv``, ``ikrl.io.write_csv``) leaves it: a header, every row
    as many fields as the header, and a newline after the last row (the writer always ends with one). A file
    cut short can still parse: a cut inside the last number leaves a shorter number, a cut inside the last
    row leaves empty values that look like missing ones. ValueError saying which (the caller names the file).
    """
    import csv
    import io

    if not text:
        raise ValueError("it is empty")
    if not text.endswith("\n"):
        raise ValueError("its last line has no newline at its end: the file was cut short (truncated?)")
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader)
    for row in reader:
        if row and len(row) != len(header):
            raise ValueError(
                f"its line {reader.line_num} has {len(row)} fields, its header {len(header)}: "
                f"{'cut short (truncated?)' if len(row) < len(header) else 'a garbled row'}"
            )


def read_complete_csv(path, dtype: Mapping[str, Any] | None = None):
    """A CSV this project's writers left (a history, an evaluation), checked complete (:func:`check_complete_csv`)
    and parsed. OSError or UnicodeDecodeError where it cannot be read; ValueError (or pandas' ParserError) where
    it is cut short or garbled. The caller names the file."""
    import io

    import pandas as pd

    with open(path, encoding="utf-8", newline="") as handle:
        text = handle.read()
    check_complete_csv(text)
    return pd.read_csv(io.StringIO(text), dtype=dtype)


# ----------------------------------------------------------------------------- a workflow config


def config_key(config: Any, path: Sequence[Any]) -> str:
    """The dotted name of the value at ``path`` (keys and list indices, as jsonschema's ``absolute_path``) in
    ``config``: ``latent.experiments[1].latent_dims``, ``sac.by_n_joints.10``; ``(top level)`` for none."""
    name, node = "", config
    for part in path:
        if isinstance(node, list) and isinstance(part, int):
            name += f"[{part}]"
        else:
            name += f".{part}" if name else str(part)
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            node = None
    return name or "(top level)"


def _check_finite(config: Any, node: Any, path: list) -> None:
    """No NaN or infinity at any key (YAML's ``.nan``, ``.inf``): JSON schema's bounds pass NaN (every comparison
    with it is false), and the job that gets it as a flag would fail only when it runs."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ValueError(f"config key {config_key(config, path)}: {node} is not a finite number")
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        _check_finite(config, value, [*path, key])


def check_seeds(seeds: Sequence[int]) -> list[int]:
    """The population's seeds as ints; ValueError for none, a non-integer or a duplicate."""
    seeds = list(seeds)
    if not seeds:
        raise ValueError("a population needs at least one seed")
    out = []
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seeds must be ints >= 0, got {seed!r}")
        out.append(int(seed))
    duplicates = sorted({s for s in out if out.count(s) > 1})
    if duplicates:
        raise ValueError(f"a population's seeds must differ; repeated: {duplicates}")
    return out


def check_workflow_config(config: dict[str, Any], schema: str | Any, *, reused_models: bool = True) -> None:
    """What the workflow checks of its config before any job (the Snakefile runs it): the JSON schema
    ``schema`` (unknown keys, wrong types and limits at any key; its defaults are filled into ``config``, which
    the rules read), then ``ikrl.grid.check_config`` (what the schema cannot say; ``reused_models``: its check
    that the latent models ``latent.selection_from`` reuses exist). ValueError of one line naming the dotted
    key, e.g. ``config key latent.experiments[0].kind: 5 is not one of ['vae', ...]``."""
    from snakemake.exceptions import WorkflowError
    from snakemake.utils import validate

    from ikrl import grid

    _check_finite(config, config, [])
    try:
        validate(config, str(schema))
    except WorkflowError as error:
        cause = error.__context__ if hasattr(error.__context__, "absolute_path") else None  # jsonschema's error
        if cause is None:
            raise ValueError(f"config: {' '.join(str(error).split())}") from None
        message = " ".join(cause.message.split())
        raise ValueError(f"config key {config_key(config, list(cause.absolute_path))}: {message}") from None
    grid.check_config(config, reused_models=reused_models)
