"""Waiting for something a test started (import: ``from polling import poll``).

One loop for the daemons (``mlflow_server.py``, ``slurm_cluster.py``) and the workflow runs
(``workflow_run.py``): each says what it waits for, how to tell the thing died, and what to show
when it times out.
"""

from __future__ import annotations

import time
from collections.abc import Callable


def poll(
    condition: Callable[[], object],
    timeout: float,
    what: str,
    *,
    alive: Callable[[], None] | None = None,
    interval: float = 0.05,
    details: Callable[[], str] = str,
):
    """Call ``condition`` until it returns something truthy, and return that.

    ``alive`` raises when what is being waited on has died (checked after each miss); on timeout,
    TimeoutError names ``what`` and appends ``details()`` (e.g. a log's tail).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        if alive is not None:
            alive()
        time.sleep(interval)
    raise TimeoutError(f"timed out after {timeout} s waiting for {what}{details()}")
