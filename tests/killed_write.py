"""What a SIGKILL inside a write leaves (import: ``from killed_write import kill_inside_a_write``).

Shared by ``test_io.py`` and ``test_faults.py``: a real process killed within ``ikrl.io.atomic_output``.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

_KILLED_WRITE = (
    "import os, signal, sys\n"
    "from ikrl.io import atomic_output\n"
    "with atomic_output(sys.argv[1]) as tmp:\n"
    "    tmp.write_text('half written')\n"
    "    os.kill(os.getpid(), signal.SIGKILL)\n"
)


def kill_inside_a_write(target: Path) -> Path:
    """Start a write of ``target``, SIGKILL it midway; return the temporary file it left beside ``target``."""
    assert subprocess.run([sys.executable, "-c", _KILLED_WRITE, str(target)]).returncode == -signal.SIGKILL
    (partial,) = target.parent.glob(f".{target.name}.*.partial*")
    return partial
