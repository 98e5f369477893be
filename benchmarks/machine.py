"""What every benchmark records about the machine it ran on (imported by the bench_*.py scripts)."""

from __future__ import annotations

import os
import platform

import numpy as np

import ikrl


def machine_info(**versions: str) -> dict[str, object]:
    """Platform, CPU, load and library versions; ``versions`` adds more (e.g. torch=...)."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "numpy": np.__version__,
        "ikrl": ikrl.__version__,
        **versions,
    }
