"""What a training job's attempts before its last one cost: the compute Snakemake's benchmark leaves out.

Snakemake's ``benchmark:`` file measures a job's last attempt. A training job killed part-way (a session's end, a
preempted cluster job) resumes from its resume state (``ikrl.resume``), so its benchmark counts only the attempt
that finished. Each workflow training job therefore keeps a ledger beside its benchmark file,
``<benchmark stem>.attempts.json``:

* ``earlier``: the attempts before this one since the job last started over (from no resume state), their number
  and CPU and wall seconds; ``unrecorded``: some of them ran without a ledger (their cost is unknown);
* ``current``: this attempt's CPU seconds (this process's, every thread) and wall seconds so far, rewritten every
  ``interval`` seconds while it runs and once more when it ends, so a SIGKILL loses at most an interval.

A job that resumes folds the ledger's ``current`` into ``earlier``; one that starts over clears it.
:func:`earlier_cost` reads the ``earlier`` of a finished job, which ``ikrl.archive`` adds to its benchmark: the
job's cost over every attempt of the work it kept, its redone episodes included.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from ikrl.io import atomic_output

_log = logging.getLogger(__name__)

LEDGER_SUFFIX = ".attempts.json"
FORMAT = "ikrl.attempts"


def ledger_path(benchmark: str | os.PathLike) -> Path:
    """The ledger beside a job's benchmark file ``<stem>.tsv``: ``<stem>.attempts.json``."""
    benchmark = Path(benchmark)
    return benchmark.with_name(benchmark.stem + LEDGER_SUFFIX)


@dataclass(frozen=True)
class Cost:
    """Attempts of a job and their CPU and wall seconds; ``unrecorded``: some ran without a ledger."""

    attempts: int = 0
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0
    unrecorded: bool = False

    def plus(self, cpu_seconds: float, wall_seconds: float) -> Cost:
        """These attempts and one more."""
        return Cost(self.attempts + 1, self.cpu_seconds + cpu_seconds, self.wall_seconds + wall_seconds,
                    self.unrecorded)  # fmt: skip


def _read(ledger: Path) -> dict | None:
    try:
        data = json.loads(ledger.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == FORMAT else None


def _cost(data: dict) -> Cost:
    earlier = data["earlier"]
    return Cost(int(earlier["attempts"]), float(earlier["cpu_seconds"]), float(earlier["wall_seconds"]),
                bool(earlier["unrecorded"]))  # fmt: skip


def earlier_cost(benchmark: str | os.PathLike) -> Cost:
    """The attempts before the last of the job whose benchmark file this is (none without a ledger)."""
    data = _read(ledger_path(benchmark))
    try:
        return Cost() if data is None else _cost(data)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{ledger_path(benchmark)} is not a ledger of attempts: {error}") from error


def carried_cost(ledger: Path, resumed: bool) -> Cost:
    """What a starting attempt carries: nothing if the job starts over; if it resumes, the ledger's attempts
    including its last (``current``), or one attempt of unknown cost where no ledger was kept."""
    if not resumed:
        return Cost()
    data = _read(ledger)
    if data is None:
        return Cost(1, 0.0, 0.0, unrecorded=True)
    try:
        current = data["current"]
        return _cost(data).plus(float(current["cpu_seconds"]), float(current["wall_seconds"]))
    except (KeyError, TypeError, ValueError):
        return Cost(1, 0.0, 0.0, unrecorded=True)


@contextlib.contextmanager
def recorded(ledger: str | os.PathLike | None, resumed: bool, interval: float = 10.0) -> Iterator[Cost]:
    """Keep ``ledger`` up to date while the block runs one attempt of a job; yield what it carries.

    ``resumed``: the attempt continues from a resume state (else the job starts over and the ledger's earlier
    attempts are dropped). ``ledger`` None: nothing is kept (a job outside the workflow)."""
    if ledger is None:
        yield Cost()
        return
    ledger = Path(ledger)
    earlier = carried_cost(ledger, resumed)
    cpu_start, wall_start = time.process_time(), time.perf_counter()
    lock = threading.Lock()

    def write() -> None:
        with lock:
            current = {"pid": os.getpid(), "cpu_seconds": round(time.process_time() - cpu_start, 3),
                       "wall_seconds": round(time.perf_counter() - wall_start, 3)}  # fmt: skip
            with atomic_output(ledger) as tmp:
                tmp.write_text(json.dumps({"format": FORMAT, "earlier": asdict(earlier), "current": current}))

    stop = threading.Event()

    def keep() -> None:
        while not stop.wait(interval):
            with contextlib.suppress(OSError, ValueError):  # a failed rewrite: the next one, or the final, counts
                write()

    write()
    keeper = threading.Thread(target=keep, name="ikrl-attempts", daemon=True)
    keeper.start()
    try:
        yield earlier
    finally:
        stop.set()
        keeper.join()
        try:
            write()
        except (OSError, ValueError) as error:  # a cost record: the job's outputs do not depend on it
            _log.warning("could not record this attempt's cost in %s: %s", ledger, error)
