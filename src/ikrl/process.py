"""Which process a run belongs to, and whether that process still exists.

Every MLflow run ikrl opens is tagged with the host, the pid and the pid's start time
(``process_tags``). A job killed with SIGKILL cannot close its run, which then stays RUNNING
forever; ``ikrl mlflow-cleanup`` finds such runs by asking, on the same host, whether that pid
is still alive *and* still the same process (a pid is reused once its process is gone, so the
start time must match too).

Start times are read from ``/proc/<pid>/stat`` (Linux: clock ticks after boot). Where there is
no ``/proc`` the start time is empty and only the pid's existence is checked.
"""

from __future__ import annotations

import os
import socket

HOST_TAG = "ikrl.host"
PID_TAG = "ikrl.pid"
START_TAG = "ikrl.pid_start"

ALIVE, GONE, UNKNOWN = "alive", "gone", "unknown"


def hostname() -> str:
    return socket.gethostname()


def start_time(pid: int) -> str | None:
    """The process's start time as a string (Linux: field 22 of /proc/<pid>/stat), None if unknown."""
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as handle:
            stat = handle.read().decode(errors="replace")
    except OSError:
        return None
    # the command name (field 2) is in parentheses and may itself contain spaces or ")"
    fields = stat[stat.rfind(")") + 2 :].split()
    return fields[19] if len(fields) > 19 else None


def process_tags() -> dict[str, str]:
    """Tags that identify the current process: host, pid, start time."""
    pid = os.getpid()
    return {HOST_TAG: hostname(), PID_TAG: str(pid), START_TAG: start_time(pid) or ""}


def _pid_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def process_state(tags: dict[str, str]) -> str:
    """ALIVE, GONE or UNKNOWN (another host, or the run has no process tags) for a run's tags."""
    host, pid = tags.get(HOST_TAG), tags.get(PID_TAG, "")
    if not host or not pid.isdigit() or host != hostname():
        return UNKNOWN
    if not _pid_exists(int(pid)):
        return GONE
    saved = tags.get(START_TAG, "")
    current = start_time(int(pid))
    if saved and current is not None and saved != current:
        return GONE  # the pid now belongs to another process
    return ALIVE
