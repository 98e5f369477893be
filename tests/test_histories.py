"""ikrl.histories: training histories keyed by their run, and what Table 5.2 reads of them."""

from __future__ import annotations

import pandas as pd
import pytest

from ikrl.histories import latent_history, read_log_probs, sac_history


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
