"""Which CPU kernels compute the floats: the environment variables that choose them, and the pinned setting.

MKL, oneDNN and ATen pick their kernels for the CPU they run on, and each kernel orders its sums its own way,
so the same seed gives other last bits, and after a few thousand SAC updates other numbers, on another CPU
kind (docs/reproducibility.md). A config's ``kernels: pinned`` sets ``PINNED`` in the workflow's environment
before any job starts, so every job's MKL takes the one code path it has on every x86-64 CPU; the variables
are read when the libraries load, so they must be set before ``torch`` is imported.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping

# The variables that choose the kernels (each results archive and MLflow run records those set).
DISPATCH_VARIABLES = ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "DNNL_MAX_CPU_ISA")
# MKL's conditional numerical reproducibility: its COMPATIBLE path is the same on every x86-64 CPU.
PINNED = {"MKL_CBWR": "COMPATIBLE"}
SETTINGS = ("default", "pinned")


def dispatch(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The dispatch variables set in ``environ`` (default: this process's environment)."""
    environ = os.environ if environ is None else environ
    return {name: environ[name] for name in DISPATCH_VARIABLES if name in environ}


def describe(environ: Mapping[str, str] | None = None) -> str:
    """``"default"`` or the set variables as ``KEY=VALUE`` words, e.g. ``"MKL_CBWR=COMPATIBLE"``."""
    return " ".join(f"{k}={v}" for k, v in sorted(dispatch(environ).items())) or "default"


def apply(setting: str, environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Put a config's ``kernels`` setting into ``environ`` (default: this process's, which jobs inherit).

    ``"pinned"`` sets ``PINNED``, and refuses a different value already set there (the config asks for one
    code path, the shell for another); ``"default"`` leaves the environment as it is. Returns what was set."""
    environ = os.environ if environ is None else environ
    if setting not in SETTINGS:
        raise ValueError(f"kernels must be one of {', '.join(SETTINGS)}, got {setting!r}")
    if setting == "default":
        return {}
    for name, value in PINNED.items():
        if environ.get(name, value) != value:
            raise ValueError(
                f"kernels: pinned sets {name}={value}, but the environment has {name}={environ[name]}: "
                f"unset it or drop the config's kernels key"
            )
    environ.update(PINNED)
    return dict(PINNED)
