"""The project's prose speaks of the project: no status word that goes stale once the work it describes is done.

Over every git-tracked Markdown page and every config comment, outside the blocks ``ikrl render-docs`` generates
(``<!-- render: ... -->`` ... ``<!-- end render -->``, rebuilt from data, so a status there is current by
construction). Fast and without a subprocess: the tracked pages come from the git index itself.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import pytest
from workflow_run import PROJECT

from ikrl.render import BLOCK

# Phrases that report the state of work in progress ("the run is still running", "queued", "results as they
# finish"): true on the day they are typed, wrong once the work ends. Lower case only, so MLflow's run status
# RUNNING (a name, not a report) and a title such as "Running on a cluster" stay allowed.
STALE_STATUS = re.compile(
    r"\b(?:still|now|currently)\s+(?:running|queued|in progress|under way)\b"
    r"|\bqueued\b"
    r"|\bas (?:they|it|each|the (?:runs?|jobs?|seeds?|cells?)) finish(?:es)?\b"
    r"|\b(?:running|queued) (?:now|at the moment|as (?:of|we speak))\b"
    r"|\|\s*(?:running|queued|pending|in progress)\s*\|"
    # and no tracker's issue numbers ("(issue 14)"): a reader has no tracker; the text says what was asked
    r"|\b[Ii]ssues? #?\d+\b"
)

# What git does not track but a checkout may hold (where there is no readable index to ask).
_UNTRACKED = {".git", ".venv", ".snakemake", ".pytest_cache", ".ruff_cache", "results", "reports", "logs", "mlruns",
              "mlartifacts", "shared", "node_modules", "__pycache__"}  # fmt: skip


def _index_paths(index: Path) -> list[str] | None:
    """The paths in a git index (versions 2 and 3), or None where it cannot be read that way."""
    data = index.read_bytes()
    if len(data) < 12 or data[:4] != b"DIRC":
        return None
    version, count = struct.unpack(">II", data[4:12])
    if version not in (2, 3):
        return None
    paths, offset = [], 12
    for _ in range(count):
        flags = struct.unpack(">H", data[offset + 60 : offset + 62])[0]
        start = offset + 62 + (2 if version == 3 and flags & 0x4000 else 0)
        end = data.index(b"\0", start)
        paths.append(data[start:end].decode())
        offset += (end - offset + 8) // 8 * 8
    return paths


def tracked_markdown() -> list[Path]:
    index = PROJECT / ".git" / "index"
    paths = _index_paths(index) if index.is_file() else None
    if paths is None:  # not a plain git checkout: every page outside what git ignores
        return sorted(p for p in PROJECT.rglob("*.md") if not _UNTRACKED & set(p.relative_to(PROJECT).parts))
    return sorted(PROJECT / p for p in paths if p.endswith(".md") and (PROJECT / p).is_file())


def prose(text: str) -> str:
    """The page without its generated blocks (each replaced by as many newlines, so line numbers hold)."""
    return BLOCK.sub(lambda m: "\n" * m.group(0).count("\n"), text)


def yaml_comments(text: str) -> str:
    """The comments of a YAML file, line for line (a '#' that starts the line or follows whitespace)."""
    return "\n".join(m.group(1) if (m := re.search(r"(?:^|\s)(#.*)$", line)) else "" for line in text.split("\n"))


def stale_lines(text: str, name: str) -> list[str]:
    return [f"{name}:{number}: {line.strip()}" for number, line in enumerate(text.split("\n"), 1)
            if STALE_STATUS.search(line)]  # fmt: skip


def test_the_pages_and_config_comments_carry_no_stale_status():
    pages = tracked_markdown()
    assert PROJECT / "README.md" in pages
    found = [hit for page in pages for hit in stale_lines(prose(page.read_text()), str(page.relative_to(PROJECT)))]
    for config in sorted((PROJECT / "config").glob("*.yaml")):
        found += stale_lines(yaml_comments(config.read_text()), str(config.relative_to(PROJECT)))
    assert found == [], "status words that go stale (say what was measured, at which commit):\n" + "\n".join(found)


@pytest.mark.parametrize(
    "line",
    ["The run is still running.", "Seeds 5-9 are queued.", "The table fills in as they finish.",
     "| thesis_her | running |", "N = 20 is currently in progress.", "10 seeds (issue 14):"],
)  # fmt: skip
def test_a_status_word_is_found(line):
    assert stale_lines(prose(f"# A page\n\n{line}\n"), "page.md") == [f"page.md:3: {line}"]


@pytest.mark.parametrize(
    "line",
    ["Its run stays RUNNING with no end time.", "# Running on a cluster", "Running the thesis config leaves both.",
     "A job killed while running leaves no output.", "redoes every job that was running", "training is still improving when the budget ends"],
)  # fmt: skip
def test_project_prose_is_not_a_status(line):
    assert stale_lines(prose(line), "page.md") == []


def test_a_generated_block_may_say_running():
    page = "text\n<!-- render: status results/a -->\n| run | running |\n<!-- end render -->\nafter\n"
    assert stale_lines(prose(page), "page.md") == []
    assert prose(page).count("\n") == page.count("\n")


def test_config_comments_are_read_and_values_are_not():
    text = 'name: queued  # the name\n# the runs are queued\nurl: "http://x#queued"\n'
    assert stale_lines(yaml_comments(text), "c.yaml") == ["c.yaml:2: # the runs are queued"]
