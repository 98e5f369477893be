"""Writing outputs so that a killed or failed job never leaves a file that looks complete."""

from __future__ import annotations

import contextlib
import contextvars
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any


class OutputWriteError(ValueError):
    """An output file could not be written (a full disk, a file system that refuses it): named, one line."""


# The outputs of the innermost staged all_or_nothing block (absolute path -> its written temporary file, None
# until written): atomic_output keeps such a file's temporary file instead of moving it into place.
_STAGED: contextvars.ContextVar[dict[str, Path | None] | None] = contextvars.ContextVar("ikrl_staged", default=None)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it into place only on success.

    The rename is atomic on one filesystem, so readers (and Snakemake) see either the
    old state or the complete new file, never a partial one. A write that fails (``OSError``, e.g. no
    space left, or torch's writer's ``RuntimeError``) raises :class:`OutputWriteError` naming ``path`` and the
    cause: one line from the CLI. Inside a staged :func:`all_or_nothing` block that holds ``path``, the
    complete temporary file stays under its temporary name until the block moves the block's files into place.
    """
    final = Path(path)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp_name = tempfile.mkstemp(
            prefix=f".{final.name}.", suffix=".partial" + final.suffix, dir=final.parent
        )
    except OSError as error:  # an unwritable or missing place: named, as a failed write is
        raise OutputWriteError(f"cannot write {final}: {error.strerror or error}") from error
    os.close(handle)
    tmp = Path(tmp_name)
    staging = _STAGED.get()
    key = os.path.abspath(final)
    kept = False
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        if staging is not None and key in staging:
            previous, staging[key] = staging[key], tmp  # moved into place with the block's other outputs
            kept = True
            if previous is not None:  # written twice in the block: the later write counts
                previous.unlink(missing_ok=True)
        else:
            os.replace(tmp, final)
    except (OSError, RuntimeError) as error:
        if not _failed_write(error):
            raise
        if isinstance(error, OSError):
            cause = error.strerror or str(error)
        else:  # torch's zip writer does not say why; the free space usually does
            free = shutil.disk_usage(final.parent).free
            cause = f"torch's writer failed with {free:,} bytes free there (a full disk?): {str(error).splitlines()[0]}"
        raise OutputWriteError(f"cannot write {final}: {cause}") from error
    finally:
        if not kept:
            tmp.unlink(missing_ok=True)


def _failed_write(error: BaseException) -> bool:
    """An OSError, or torch.save's RuntimeError for a file it could not write (its zip writer's "enforce fail at
    inline_container.cc" on a full disk)."""
    text = str(error)
    return isinstance(error, OSError) or "inline_container" in text or "PytorchStreamWriter" in text


@contextlib.contextmanager
def all_or_nothing(paths: Iterable[str | os.PathLike], *, staged: bool = False) -> Iterator[None]:
    """A block that writes a job's output files ``paths`` (each with :func:`atomic_output`): if it fails, none of
    them is left, not even those written before the failure, so no output of a failed job looks complete.

    ``staged``: none of them appears before all are written either. Each file stays under its temporary name
    (``.NAME.*.partial*``, what :func:`remove_partial_files` deletes after a SIGKILL) until the block ends,
    then all are moved into place together; for a job of many files each of which alone looks complete (a
    figure batch's PNGs), which a kill between two of them would otherwise leave half-made."""
    paths = [Path(path) for path in paths]
    staging: dict[str, Path | None] | None = {os.path.abspath(path): None for path in paths} if staged else None
    token = _STAGED.set(staging) if staged else None
    try:
        try:
            yield
        finally:
            if token is not None:
                _STAGED.reset(token)
        for final, tmp in (staging or {}).items():
            if tmp is not None:
                try:
                    os.replace(tmp, final)
                except OSError as error:
                    raise OutputWriteError(f"cannot write {final}: {error.strerror or error}") from error
    except BaseException:
        for path in paths:
            path.unlink(missing_ok=True)
        raise
    finally:
        for tmp in (staging or {}).values():
            if tmp is not None:
                tmp.unlink(missing_ok=True)


def remove_partial_files(directory: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of ``atomic_output`` writes that a SIGKILL cut short in ``directory``
    (``.<name>.*.partial*``: nothing else can remove them); return what was deleted.

    For a job's own output directory at the job's start: only that job writes there, so a partial file
    is never a write in progress."""
    folder = Path(directory)
    stale = sorted(folder.glob(".*.partial*")) if folder.is_dir() else []
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def write_csv(frame, path: str | os.PathLike) -> Path:
    """A pandas DataFrame as a CSV at ``path`` (no index), atomically."""
    with atomic_output(path) as tmp:
        frame.to_csv(tmp, index=False)
    return Path(path)


def read_table(path: str | os.PathLike, columns: Iterable[str] = (), what: str = "table"):
    """A CSV this project wrote that a job needs, as its writer left it: complete (``ikrl.validation.
    read_complete_csv``: a file cut inside its last row still parses, into a shorter number or empty values),
    with ``columns`` and at least one row. ValueError naming ``what`` and the file otherwise."""
    import pandas as pd

    from ikrl.validation import read_complete_csv

    try:
        frame = read_complete_csv(path)
    except OSError as error:
        raise ValueError(f"cannot read {what} {path}: {error.strerror or error}") from error
    except (ValueError, pd.errors.ParserError) as error:  # cut short, garbled, not text
        raise ValueError(f"{what} {path} is unreadable or incomplete: {error}") from error
    if missing := sorted(set(columns) - set(frame.columns)):
        raise ValueError(f"{what} {path} lacks columns {missing}")
    if frame.empty:
        raise ValueError(f"{what} {path} has a header and no rows")
    return frame


def numpy_load_error(error: BaseException) -> str:
    """What ``np.load(..., allow_pickle=False)``'s error means, in words for a message naming the file: a file
    that is no .npy or .npz (a CSV, text) reaches numpy's pickle fallback, whose refusal would invite the user
    to load it "unsafely" (``allow_pickle=True``, which runs code in the file)."""
    if isinstance(error, ValueError) and "allow_pickle" in str(error):
        return "neither an .npy nor an .npz file (numpy would read it as pickled objects, which are refused)"
    return f"{type(error).__name__}: {error}"


def load_weights_only(path: str | os.PathLike, what: str = "checkpoint"):
    """``torch.load(path, weights_only=True)`` with errors that name the file and say why.

    A truncated or garbage file, and one holding pickled Python objects (code a plain
    ``torch.load`` would run, e.g. through ``__reduce__``), raise ValueError, and so does a
    directory at ``path``; nothing in the file is executed. A missing file stays FileNotFoundError.
    """
    import pickle

    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except IsADirectoryError:
        raise ValueError(f"{what} {path} is a directory, not a file") from None
    except (FileNotFoundError, PermissionError):
        raise
    except pickle.UnpicklingError as error:
        # torch names a refused class or function as a "GLOBAL"; other unpickling errors are garbage bytes
        refused = [line.strip() for line in str(error).splitlines() if "global" in line.lower()]
        if refused:
            raise ValueError(
                f"{what} {path} refused: it holds pickled Python objects, not only tensors and plain values, "
                f"and weights_only loading does not run them (a foreign or tampered file?): {refused[0]}"
            ) from error
        reason = next((line.strip() for line in str(error).splitlines() if "Unsupported" in line), "UnpicklingError")
        raise ValueError(f"{what} {path} is unreadable (corrupt or truncated?): {reason}") from error
    except Exception as error:  # truncated zip, garbage bytes, ...
        raise ValueError(
            f"{what} {path} is unreadable (corrupt or truncated?): {type(error).__name__}: {error}"
        ) from error


def first_non_finite(tree: Any, prefix: str) -> str | None:
    """The dotted name of the first floating tensor in ``tree`` (nested dicts, lists, tuples of torch
    tensors, as a checkpoint's state holds them) with a NaN or infinite entry, with the count; None if all
    are finite. For refusing a diverged run's checkpoint when it is loaded, not when its policy acts."""
    import torch

    if isinstance(tree, torch.Tensor):
        if tree.is_floating_point() or tree.is_complex():
            bad = int((~torch.isfinite(tree)).sum())
            if bad:
                return f"{prefix} has {bad} NaN/inf of its {tree.numel()} entries"
        return None
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, (list, tuple)) else ()
    for key, value in items:
        found = first_non_finite(value, f"{prefix}.{key}")
        if found is not None:
            return found
    return None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def load_yaml(path: str | os.PathLike):
    """A YAML file's contents; ValueError naming the file, line and column of a syntax error.

    Snakemake's own message for a broken ``--configfile`` names neither ("not valid JSON or
    YAML"), so ``ikrl check-config`` and the Snakefile read configs through this first.
    """
    import yaml

    try:
        with open(path, encoding="utf-8") as handle:
            return yaml.safe_load(handle)
    except OSError as error:
        raise ValueError(f"config file {path}: {error.strerror or error}") from None
    except UnicodeDecodeError as error:
        raise ValueError(f"config file {path}: not UTF-8 text ({error.reason} at byte {error.start})") from None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f", line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ValueError(f"config file {path}{where}: YAML syntax error: {problem}") from None
