"""ikrl.histories: training histories keyed by their run, and what Table 5.2 reads of them."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from ikrl.histories import latent_history, read_log_probs, sac_history
from ikrl.io import write_csv


def test_histories_carry_their_run_keys_first():
    history = pd.DataFrame({"episode": [1, 2], "log_prob": [-1.0, -2.0]})
    keyed = sac_history(history, "baseline", 5, 3)
    assert list(keyed.columns) == ["variant", "n_joints", "seed", "episode", "log_prob"]
    assert keyed[["variant", "n_joints", "seed"]].drop_duplicates().values.tolist() == [["baseline", 5, 3]]
    assert list(history.columns) == ["episode", "log_prob"]  # the trainer's frame is left alone
    latent = latent_history(pd.DataFrame({"epoch": [0]}), "vae", 2, "distance", 4, 1)
    assert latent.iloc[0].to_dict() == {"kind": "vae", "n_joints": 2, "loss": "distance", "latent_dim": 4, "seed": 1,
                                        "epoch": 0}  # fmt: skip


def test_read_log_probs_keeps_the_keys_and_names_a_history_without_them(tmp_path):
    good = tmp_path / "h.csv"
    sac_history(pd.DataFrame({"episode": [1], "log_prob": [-1.0], "alpha": [0.2]}), "baseline", 2, 0).to_csv(
        good, index=False
    )
    assert list(read_log_probs([good, good]).columns) == ["variant", "n_joints", "seed", "episode", "log_prob"]
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"episode": [1], "log_prob": [-1.0]}).to_csv(bad, index=False)
    with pytest.raises(ValueError, match="bad.csv"):
        read_log_probs([good, bad])


def _history(tmp_path, episodes: int = 6) -> Path:
    """A SAC history as the trainer writes it (``ikrl.io.write_csv``): a row per episode 1 .. ``episodes``."""
    rows = pd.DataFrame(
        {
            "episode": range(1, episodes + 1),
            "env_steps": [20 * e for e in range(1, episodes + 1)],
            "log_prob": [0.1234567, 0.2345678, 0.3456789, 0.4567891, 0.5678912, 0.6789123][:episodes],
            "alpha": 0.2,
        }
    )
    return write_csv(sac_history(rows, "baseline", 2, 0), tmp_path / "history.csv")


def _cut(path: Path, text: str, name: str) -> Path:
    out = path.with_name(name)
    out.write_text(text)
    return out


def test_a_history_cut_mid_row_is_refused_naming_the_file(tmp_path):
    """The symptom of issue 29: a history.csv cut inside its last row was read, and Table 5.2's mean moved."""
    path = _history(tmp_path)
    text = path.read_text()
    assert read_log_probs([path])["log_prob"].mean() == pytest.approx(0.401216)
    last = text.splitlines(keepends=True)[-1]
    cuts = {
        "inside-a-number.csv": text[: text.rindex(",0.2\n")][:-4],  # "...,0.678" of 0.6789123: parses as a number
        "short-last-row.csv": text[: len(text) - len(last)] + "baseline,2,0,6,120\n",  # a row of fewer fields
        "half-a-row.csv": text[: len(text) - len(last) // 2],
    }
    for name, cut_text in cuts.items():
        cut = _cut(path, cut_text, name)
        with pytest.raises(ValueError, match=f"training history {cut} is unreadable or incomplete: its "):
            read_log_probs([path, cut])
    # what pandas alone makes of the first: every row, the last number shorter
    wrong = pd.read_csv(tmp_path / "inside-a-number.csv")
    assert len(wrong) == 6 and wrong["log_prob"].iloc[-1] == pytest.approx(0.678)


@pytest.mark.parametrize(
    ("drop", "repeat", "named"),
    [
        ([2], [], "its 5 rows disagree with its episode count (episodes 1 to 6"),
        ([], [3], "its 7 rows disagree with its episode count"),
        ([0], [], "its 5 rows disagree with its episode count (episodes 2 to 6"),
    ],
    ids=["a-lost-row", "a-repeated-row", "the-first-row-lost"],
)
def test_a_history_whose_rows_disagree_with_its_episodes_is_refused(tmp_path, drop, repeat, named):
    path = _history(tmp_path)
    lines = path.read_text().splitlines(keepends=True)
    rows = [line for i, line in enumerate(lines[1:]) if i not in drop]
    for i in repeat:
        rows.insert(i, lines[1 + i])
    cut = _cut(path, lines[0] + "".join(rows), "gaps.csv")
    with pytest.raises(ValueError, match=re.escape(f"training history {cut} is incomplete: {named}")):
        read_log_probs([cut])


def test_a_history_of_two_runs_or_no_rows_is_refused(tmp_path):
    path = _history(tmp_path)
    text = path.read_text()
    mixed = _cut(path, text.replace("baseline,2,0,6,", "baseline,2,1,6,"), "mixed.csv")
    with pytest.raises(ValueError, match="mixed.csv mixes runs"):
        read_log_probs([mixed])
    header = _cut(path, text.splitlines(keepends=True)[0], "header.csv")
    with pytest.raises(ValueError, match="header.csv has a header and no rows"):
        read_log_probs([header])
    with pytest.raises(ValueError, match="empty.csv is unreadable or incomplete: it is empty"):
        read_log_probs([_cut(path, "", "empty.csv")])
