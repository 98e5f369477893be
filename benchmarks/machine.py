"""What every benchmark records about the machine it ran on (imported by the bench_*.py scripts; not a script).

The CPU model and kernel dispatch are the results archive's record (``ikrl.archive.machine``), so a benchmark's
JSON and a published run's ``run.json`` name the host alike.
"""

from __future__ import annotations

import os
import platform

import numpy as np

import ikrl
from ikrl.archive import machine


def machine_info(**versions: str) -> dict[str, object]:
    """Platform, CPU model, load and library versions; ``versions`` adds more (e.g. torch=...)."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        **machine(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "numpy": np.__version__,
        "ikrl": ikrl.__version__,
        **versions,
    }
