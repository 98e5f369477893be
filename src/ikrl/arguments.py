"""What every ``ikrl`` command checks before any work: its numbers, its input files, its output locations.

A user error must cost seconds, not the run: a training command whose ``--out`` is a directory,
or lies under a file, would otherwise train for an hour and fail when it writes. So the parser's
number types refuse values out of range (argparse then exits 2 naming the flag), and
:func:`check_locations` runs before the command (and before its MLflow run): every input a file
that exists, every output a path that can be created and written and is none of the inputs, each
``{seed}`` template expanded over the command's seeds. Errors are :class:`UsageError`
(a ``ValueError``): the CLI prints them as one line and exits 2.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path


class UsageError(ValueError):
    """A user error in a command's arguments or files: one line, exit code 2, no traceback."""


def int_at_least(minimum: int):
    """An argparse ``type``: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
        return value

    return parse


def real_in(low: float, high: float = math.inf, *, include_low: bool = False):
    """An argparse ``type``: a finite number in (low, high) (``[low, high)`` with ``include_low``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        above = value >= low if include_low else value > low
        if not (math.isfinite(value) and above and value < high):
            bounds = f"{'[' if include_low else '('}{low}, {high})"
            raise argparse.ArgumentTypeError(f"must be a finite number in {bounds}, got {text!r}")
        return value

    return parse


def expand(template: str, seeds: Sequence[int]) -> list[Path]:
    """The paths of a ``{seed}`` template, one per seed (the template itself when it has none)."""
    if "{seed}" not in template:
        return [Path(template)]
    return [Path(template.replace("{seed}", str(seed))) for seed in seeds]


def check_input_file(path: Path, flag: str) -> None:
    if not path.exists():
        raise UsageError(f"{flag}: no such file: {path}")
    if not path.is_file():
        raise UsageError(f"{flag}: {path} is a directory, not a file")


def check_output_location(path: Path, flag: str) -> None:
    """``path`` can be written: not a directory, no file among its parents, the nearest existing
    parent a writable directory."""
    if path.is_dir():
        raise UsageError(f"{flag}: {path} is a directory; give a file path")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{flag}: cannot write {path}: {parent} is a file, so no directory can be made under it")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{flag}: cannot write {path}: directory {parent} is not writable")
    _probe_write(parent, path, flag)


def _probe_write(directory: Path, path: Path, flag: str) -> None:
    """Create and remove a file in ``directory``: ``os.access`` says yes to root everywhere, also where nothing
    can be created (``/proc``, a read-only mount), and the job would fail only when it writes, after its work."""
    import tempfile

    try:
        handle, probe = tempfile.mkstemp(prefix=".ikrl-write-probe-", dir=directory)
    except OSError as error:
        raise UsageError(f"{flag}: cannot write {path}: no file can be created in {directory} "
                         f"({error.strerror or error})") from None  # fmt: skip
    os.close(handle)
    os.unlink(probe)


def _paths(args: argparse.Namespace, dests: Iterable[str], seeds: Sequence[int]) -> Iterator[tuple[str, Path]]:
    """(flag, path) of every file the ``dests`` of ``args`` name, ``{seed}`` templates expanded."""
    for dest in dests:
        value = getattr(args, dest, None)
        templates = [] if value is None else [value] if isinstance(value, str) else list(value)
        for template in templates:
            for path in expand(template, seeds):
                yield "--" + dest.replace("_", "-"), path


def check_locations(args: argparse.Namespace, inputs: Iterable[str] = (), outputs: Iterable[str] = ()) -> None:
    """Check the files named by the ``inputs`` and ``outputs`` destinations of ``args`` (see module doc)."""
    if getattr(args, "seeds", None):
        from ikrl.validation import check_seeds

        check_seeds(args.seeds)  # a repeated seed first: its paths would collide below
    seeds = getattr(args, "seeds", None) or [s for s in [getattr(args, "seed", None)] if s is not None]
    read: dict[Path, str] = {}
    for flag, path in _paths(args, inputs, seeds):
        check_input_file(path, flag)
        read[path.resolve()] = flag
    written: dict[Path, str] = {}
    for flag, path in _paths(args, outputs, seeds):
        check_output_location(path, flag)
        key = path.resolve()
        if key in read:
            raise UsageError(f"{flag} {path} is also the input {read[key]}; it would be overwritten")
        if key in written:
            raise UsageError(f"{flag} and {written[key]} both name {path}")
        written[key] = flag


def check_files_beside(outs: Iterable[Path], names: Iterable[str], flag: str = "--out") -> None:
    """The files a training job keeps beside its ``--out`` (``names`` in each output's directory: its resume
    state ``resume.pt`` and ``resume.progress.json``, a latent model's ``last.pt``) must be files or absent:
    a directory there would fail the job when it first reads or writes it (the resume state: at its start,
    or after its first checkpoint interval)."""
    for out in outs:
        for name in names:
            path = Path(out).parent / name
            if path.is_dir():
                raise UsageError(
                    f"{flag} {out}: {path} is a directory, but the job keeps its file {name} there; "
                    "move the directory away"
                )
