"""Writing outputs so that a killed or failed job never leaves a file that looks complete."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from collections.abc import Iterable
from pathlib import Path


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it into place only on success.

    The rename is atomic on one filesystem, so readers (and Snakemake) see either the
    old state or the complete new file, never a partial one.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".partial" + final.suffix, dir=final.parent)
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def read_table(path: str | os.PathLike, columns: Iterable[str] = (), what: str = "table"):
    """Read a CSV that a job needs; an unreadable file or a missing column is named."""
    import pandas as pd

    try:
        frame = pd.read_csv(path)
    except Exception as error:  # truncated, garbled, missing: say which file
        raise ValueError(f"cannot read {what} {path}: {error}") from error
    if missing := sorted(set(columns) - set(frame.columns)):
        raise ValueError(f"{what} {path} lacks columns {missing}")
    return frame


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
