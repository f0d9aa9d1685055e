"""``python -m jointgym.training.ppo.export``: a run folder of an earlier jointgym (SB3's files
only) becomes policy files the evaluator loads; anything else is one line."""

from __future__ import annotations

import json

import numpy as np

from jointgym.agents.trained import TrainedPolicy
from jointgym.cli import main as jointgym
from jointgym.training.ppo.export import main
from tests.conftest import write_tiny_config


def test_an_old_run_folder_is_converted_to_the_same_policy(tmp_path) -> None:
    run = tmp_path / "run"
    assert jointgym(["train", "--config", write_tiny_config(tmp_path / "tiny.yml", n_timesteps=256),
                     "--out", str(run), "--eval-freq", "256", "--no-progress"]) == 0
    before = TrainedPolicy.load(run)
    # what an earlier jointgym left: no weights.pt nor obs_stats.npz, no network entry
    (run / "weights.pt").unlink()
    (run / "obs_stats.npz").unlink()
    meta = json.loads((run / "policy.json").read_text())
    del meta["network"]
    (run / "policy.json").write_text(json.dumps(meta))
    assert main([str(run)]) == 0
    after = TrainedPolicy.load(run)
    weights = after.model.state_dict()
    for key, value in before.model.state_dict().items():
        np.testing.assert_array_equal(weights[key].numpy(), value.numpy(), err_msg=key)
    for new, old in zip(after.obs_stats, before.obs_stats, strict=True):
        np.testing.assert_array_equal(new, old)


def test_a_folder_that_is_not_an_old_run_is_one_line(tmp_path, capsys) -> None:
    (tmp_path / "model.zip").write_bytes(b"PK")
    assert main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sb3:PATH" in err
