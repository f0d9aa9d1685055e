"""`jointgym train` end to end on a tiny budget: train, save, reload, evaluate, resume, refuse."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from jointgym.cli import main
from jointgym.training.ppo.config import WRAPPER_NAME
from tests.conftest import write_tiny_config


def write_config(path, **changes) -> str:
    return write_tiny_config(path, **{"gamma": 0.99, **changes})


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    config = write_config(root / "tiny.yml")
    run = root / "run"
    code = main(["train", "--config", config, "--out", str(run), "--seed", "3", "--eval-freq", "512",
                 "--checkpoint-freq", "512", "--no-progress"])
    assert code == 0
    return root, config, run


def test_train_saves_a_loadable_run(trained) -> None:
    _, _, run = trained
    names = ("model.zip", "vecnormalize.pkl", "policy.json", "config.yml", "eval.csv", "learning_curve.png")
    for name in names:
        assert (run / name).is_file(), name
    meta = json.loads((run / "policy.json").read_text())
    assert meta["timesteps"] == 1024 and meta["seed"] == 3
    assert meta["action"] == {"kind": "residual"}
    assert meta["final_validation_J"] > 0 and meta["wall_time_s"] > 0
    assert (run / "checkpoints" / "step_512" / "model.zip").is_file()
    assert (run / "eval.csv").read_text().splitlines()[0] == "timesteps,validation_J,wall_s"
    rows = np.loadtxt(run / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape[0] >= 2 and np.all(rows[:, 1] > 0)


def test_evaluator_reproduces_the_validation_J_of_training(trained) -> None:
    """The evaluator applies the training's observation statistics and action map: the saved
    policy scores exactly the final validation J that training logged."""
    from jointgym.agents.trained import TrainedPolicy
    from jointgym.evaluation.rollout import rollout
    from jointgym.evaluation.scenarios import parse_scenario
    from jointgym.training.records import VALIDATION_SEED, VALIDATION_SPEC

    _, _, run = trained
    meta = json.loads((run / "policy.json").read_text())
    policy = TrainedPolicy.load(run)
    assert policy.env_kwargs == {"obs": "normalized"}
    J = rollout(policy, parse_scenario(VALIDATION_SPEC, VALIDATION_SEED), {"T": 0.2}).metrics["J"].mean()
    assert J == pytest.approx(meta["final_validation_J"], rel=1e-12)


def test_missing_normalisation_statistics_is_an_error(trained, tmp_path) -> None:
    import shutil

    from jointgym.agents import parse_policy

    _, _, run = trained
    copy = tmp_path / "copy"
    shutil.copytree(run / "checkpoints" / "step_512", copy)
    (copy / "obs_stats.npz").unlink()
    with pytest.raises(ValueError, match="obs_stats.npz: missing"):
        parse_policy(f"ppo:{copy}")


def test_resume_refuses_to_overwrite_another_run(trained, tmp_path, capsys) -> None:
    root, config, run = trained
    other = tmp_path / "other"
    other.mkdir()
    (other / "policy.json").write_text("{}")
    code = main(["train", "--config", config, "--resume", str(run / "checkpoints" / "step_512"),
                 "--out", str(other), "--no-progress"])
    assert code == 2 and "already holds a run" in capsys.readouterr().err
    assert (other / "policy.json").read_text() == "{}"


def test_a_resume_with_nothing_left_to_train_is_one_line_and_changes_nothing(trained, tmp_path, capsys):
    """A resume whose budget the checkpoint already reached is refused: no \"trained\" line that
    reads like a result, no row added to the learning curve."""
    root, config, run = trained
    curve = (run / "eval.csv").read_text()
    code = main(["train", "--config", config, "--resume", str(run / "checkpoints" / "step_512"),
                 "--timesteps", "512", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "nothing to train (give --timesteps above 512)" in err and err.count("\n") == 1
    assert (run / "eval.csv").read_text() == curve


def test_trained_policy_evaluates_through_the_cli(trained, tmp_path) -> None:
    _, _, run = trained
    out = tmp_path / "eval"
    assert main(["evaluate", "--policy", f"ppo:{run}", "--scenario", "paper", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary[f"ppo:{run}"]["J_mean"] > 0


def test_resume_continues_the_timestep_count(trained) -> None:
    root, config, run = trained
    checkpoint = run / "checkpoints" / "step_512"
    code = main(["train", "--config", config, "--resume", str(checkpoint), "--timesteps", "1536",
                 "--out", str(root / "resumed"), "--eval-freq", "100000", "--no-progress"])
    assert code == 0
    meta = json.loads((root / "resumed" / "policy.json").read_text())
    assert meta["timesteps"] == 1536
    from jointgym.training.ppo.train import NORMALIZE_FILE

    def count(folder):
        import pickle

        with open(folder / NORMALIZE_FILE, "rb") as handle:
            return pickle.load(handle).obs_rms.count

    assert count(root / "resumed") > count(checkpoint)  # the statistics carried on, not restarted
    assert count(root / "resumed") >= 1536  # one count per env step, before and after resuming


def test_same_seed_gives_the_same_policy(tmp_path) -> None:
    config = write_config(tmp_path / "c.yml", n_timesteps=256)
    params = []
    for name in ("a", "b"):
        assert main(["train", "--config", config, "--out", str(tmp_path / name), "--seed", "11",
                     "--eval-freq", "100000", "--no-progress"]) == 0
        from stable_baselines3 import PPO

        model = PPO.load(tmp_path / name / "model.zip", device="cpu")
        params.append(np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()]))
    np.testing.assert_array_equal(params[0], params[1])


@pytest.mark.parametrize(
    ("changes", "needle"),
    [({"learning_rat": 0.1}, "'learning_rat' is unknown"), ({"n_steps": "many"}, "'n_steps' must be"),
     ({"env_wrapper": [{WRAPPER_NAME: {"kind": "magic"}}]},
      "env_wrapper.kind"),
     ({"policy_kwargs": "dict(net_arch=__import__('os'))"}, "policy_kwargs")],
)
def test_config_errors_are_one_line(changes, needle, tmp_path, capsys) -> None:
    config = write_config(tmp_path / "bad.yml", **changes)
    assert main(["train", "--config", config, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_refuses_a_folder_holding_a_run(trained, capsys) -> None:
    _, config, run = trained
    assert main(["train", "--config", config, "--out", str(run)]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_resume_from_a_checkpoint_of_another_layout_says_what_differs(trained, tmp_path, capsys) -> None:
    _, _, run = trained
    other = write_config(tmp_path / "other.yml", env_kwargs={"obs": "full", "T": 0.2})
    assert main(["train", "--config", other, "--resume", str(run), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "obs='normalized'" in err and "obs='full'" in err


def test_trains_and_validates_without_observation_normalisation(tmp_path) -> None:
    config = write_config(tmp_path / "plain.yml", n_timesteps=256,
                          normalize="{'norm_obs': False, 'norm_reward': False}")
    assert main(["train", "--config", config, "--out", str(tmp_path / "run"), "--eval-freq", "128",
                 "--no-progress"]) == 0
    meta = json.loads((tmp_path / "run" / "policy.json").read_text())
    assert meta["normalize"] == {"norm_obs": False} and meta["final_validation_J"] > 0
    assert main(["evaluate", "--policy", f"ppo:{tmp_path / 'run'}", "--scenario", "paper",
                 "--out", str(tmp_path / "eval")]) == 0


def test_lqr_additive_starts_at_clipped_lqr_and_can_press_where_it_does_not() -> None:
    """Zero action is exactly the clipped-LQR force; a positive action adds force even where
    clipped-LQR applies none (which the multiplicative residual cannot), in proportion to
    sqrt(E) (the problem is homogeneous in the amplitude)."""
    from jointgym.agents.actions import ActionMap
    from jointgym.agents.lqr import clipped_normal_force, solve_lqr
    from jointgym.dynamics.model import OneJointStructure
    from jointgym.envs import make_sb3_vec_env

    base = make_sb3_vec_env("jointgym/TwoBeam-v0", 2, seed=0)
    system = base.system
    additive = ActionMap("lqr-additive", system, base.N_max, base.dt, add_frac=0.2)
    x = np.random.default_rng(4).normal(size=(400, system.A.shape[0])) * base.obs_scale * 0.3
    gain = solve_lqr(OneJointStructure(system)).gain
    lqr = np.clip(clipped_normal_force(x, gain, system.D2[None], system.mu * system.r)[:, 0], 0.0, base.N_max)
    np.testing.assert_array_equal(additive.to_newtons(np.zeros(400), x), lqr)
    idle = lqr == 0.0
    assert idle.sum() > 50
    pressed = additive.to_newtons(np.full(400, 0.5), x)
    assert np.all(pressed[idle] > 0.0) and np.all(pressed <= base.N_max)
    free = idle & (pressed < base.N_max)
    np.testing.assert_allclose(additive.to_newtons(np.full(400, 0.5), 0.01 * x)[free], 0.01 * pressed[free],
                               rtol=1e-9)
    assert np.all(additive.to_newtons(np.full(400, -1.0), x) <= lqr)


def test_reward_scale_multiplies_the_training_reward_only() -> None:
    from jointgym.agents.actions import ActionMap
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.action_wrappers import VecActionParametrization

    rewards = []
    for scale in (1.0, 250.0):
        base = make_sb3_vec_env("jointgym/TwoBeam-v0", 3, seed=5, obs="normalized")
        venv = VecActionParametrization(base, ActionMap("residual", base.system, base.N_max, base.dt), base,
                                        reward_scale=scale)
        venv.reset()
        venv.step_async(np.zeros((3, 1)))
        rewards.append(venv.step_wait()[1])
    assert np.all(rewards[0] < 0)
    np.testing.assert_allclose(rewards[1], 250.0 * rewards[0], rtol=1e-6)
    with pytest.raises(ValueError, match="reward_scale"):
        VecActionParametrization(base, venv.action_map, base, reward_scale=0.0)


def test_linear_learning_rate_schedule_and_its_config_error(tmp_path, capsys) -> None:
    from jointgym.training.ppo.config import LinearSchedule, load_config

    config = load_config(write_config(tmp_path / "lin.yml", learning_rate="lin_3e-4"), "jointgym/TwoBeam-v0")
    schedule = config.algo_kwargs["learning_rate"]
    assert isinstance(schedule, LinearSchedule)
    assert schedule(1.0) == pytest.approx(3e-4) and schedule(0.25) == pytest.approx(7.5e-5)
    bad = write_config(tmp_path / "bad.yml", learning_rate="lin_fast")
    assert main(["train", "--config", bad, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lin_<number>" in err[0]


@pytest.mark.parametrize("vectorised", [True, False])
def test_lqr_shaping_leaves_every_episode_return_unchanged(vectorised) -> None:
    """The potential-based term telescopes: per step it differs from the env's reward, but the
    return of a whole episode (which starts at rest) is the unshaped one, here for random actions."""
    import gymnasium as gym

    from jointgym.agents.actions import ActionMap
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.action_wrappers import ActionParametrization, VecActionParametrization

    kwargs = {"obs": "normalized", "T": 0.05}
    returns, differs = [], []
    for shaping in (0.0, 1.0):
        if vectorised:
            base = make_sb3_vec_env("jointgym/TwoBeam-v0", 3, seed=9, **kwargs)
            venv = VecActionParametrization(base, ActionMap("lqr-additive", base.system, base.N_max, base.dt),
                                            base, lqr_shaping=shaping, reward_scale=10.0)
            venv.reset()
            total, rewards = np.zeros(3), []
            actions = np.random.default_rng(2).uniform(-0.3, 0.3, size=(50, 3, 1))
            for a in actions:
                venv.step_async(a)
                _, reward, dones, _ = venv.step_wait()
                total += reward
                rewards.append(reward)
            assert dones.all()
        else:
            env = ActionParametrization(gym.make("jointgym/TwoBeam-v0", **kwargs), kind="lqr-additive",
                                        lqr_shaping=shaping)
            env.reset(seed=9)
            total, rewards = 0.0, []
            for a in np.random.default_rng(2).uniform(-0.3, 0.3, size=(50, 1)):
                _, reward, _, truncated, _ = env.step(a.astype(np.float32))
                total += reward
                rewards.append(reward)
            assert truncated
        returns.append(total)
        differs.append(np.asarray(rewards))
    assert np.all(np.asarray(returns[0]) < 0)
    np.testing.assert_allclose(returns[1], returns[0], rtol=1e-4)
    assert np.max(np.abs(differs[1] - differs[0])) > 1e-2 * np.max(np.abs(differs[0]))


def test_energy_scaled_critic_multiplies_the_network_by_the_energy_fraction(tmp_path, capsys) -> None:
    """V(obs) = (E/E_ref) MLP(obs) in every path SB3 takes (predict_values, forward,
    evaluate_actions), on observations from the env mid-episode; the policy needs obs=normalized."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    from jointgym.agents.networks import POLICY_NAME, EnergyScaledValuePolicy
    from jointgym.envs import make_sb3_vec_env

    venv = make_sb3_vec_env("jointgym/TwoBeam-v0", 4, seed=0, obs="normalized")
    model = PPO(EnergyScaledValuePolicy, venv, n_steps=8, batch_size=8, seed=0, device="cpu")
    venv.reset()
    for _ in range(30):
        venv.step_async(np.full((4, 1), 20.0))
        obs, *_ = venv.step_wait()
    obs = torch.as_tensor(obs)
    fraction = np.exp(obs[:, -1:].numpy().astype(float))
    assert np.all((fraction > 1e-3) & (fraction < 2.0))
    plain = ActorCriticPolicy.predict_values(model.policy, obs).detach().numpy()
    with torch.no_grad():
        expected = plain * fraction
        np.testing.assert_allclose(model.policy.predict_values(obs).numpy(), expected, rtol=1e-5)
        np.testing.assert_allclose(model.policy(obs)[1].numpy(), expected, rtol=1e-5)
        actions = torch.zeros((4, 1))
        np.testing.assert_allclose(model.policy.evaluate_actions(obs, actions)[0].numpy(), expected,
                                   rtol=1e-5)
    bad = write_config(tmp_path / "full.yml", policy=POLICY_NAME, env_kwargs={"obs": "full", "T": 0.2})
    assert main(["train", "--config", bad, "--out", str(tmp_path / "r")]) == 2
    assert "obs: normalized" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("changes", "needle"),
    [({"policy_kwargs": "dict(activation_fn_name='tanh')"}, "'policy_kwargs.activation_fn_name' is unknown"),
     ({"n_steps": 0}, "'n_steps' must be in [1,"), ({"n_timesteps": float("inf")}, "'n_timesteps' must be"),
     ({"n_timesteps": float("nan")}, "'n_timesteps' must be"), ({"n_steps": 10**400}, "'n_steps' must be"),
     ({"policy_kwargs": "dict(net_arch=[1000000000])"}, "'policy_kwargs.net_arch' must be"),
     ({"policy_kwargs": f"dict(net_arch=dict(pi=[{', '.join(['64'] * 50)}]))"},
      "'policy_kwargs.net_arch.pi' must be"),
     ({"policy_kwargs": "dict(net_arch=dict(qf=[64]))"}, "'policy_kwargs.net_arch' takes"),
     ({"policy_kwargs": "dict(log_std_init='low')"}, "'policy_kwargs.log_std_init'"),
     ({"policy_kwargs": "dict(squash_output=True)"}, "'policy_kwargs.squash_output' needs use_sde"),
     ({"n_envs": 16384, "n_steps": 100000}, "'n_envs' x 'n_steps'"),
     ({"gamma": 1.5}, "'gamma' must be in [0, 1]"), ({"batch_size": 1}, "'batch_size' must be in [2,"),
     ({"normalize": "{'norm_obs': True, 'clip_obs': -1}"}, "'normalize.clip_obs' must be > 0"),
     ({"normalize": "{'norm_obs': 'yes'}"}, "'normalize.norm_obs' must be true or false"),
     ({"env_wrapper": [{WRAPPER_NAME: {"kind": "residual",
                                                                           "res_base": 0.5}}]},
      "'env_wrapper': res_base must be"),
     ({"env_kwargs": {"obs": "normalized", "T": 0.2, "N_max": -1}}, "N_max")],
)
def test_more_config_errors_are_one_line_and_leave_no_run_behind(changes, needle, tmp_path, capsys) -> None:
    config = write_config(tmp_path / "bad.yml", **changes)
    assert main(["train", "--config", config, "--out", str(tmp_path / "r"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "r").exists()  # refused before anything was written


def test_cli_sizes_beyond_the_caps_are_one_line(tmp_path, capsys) -> None:
    config = write_config(tmp_path / "c.yml")
    assert main(["train", "--config", config, "--out", str(tmp_path / "r"), "--n-envs", "10000000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--n-envs must be in [1, 16384]" in err[0]
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--config", config, "--out", str(tmp_path / "r"), "--timesteps", "inf"])
    assert exit_.value.code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_failed_train_leaves_no_marker_that_blocks_the_retry(tmp_path, capsys, monkeypatch) -> None:
    from stable_baselines3 import PPO

    config = write_config(tmp_path / "c.yml", n_timesteps=256)
    run = tmp_path / "run"

    def explode(self, *args, **kwargs):
        raise ValueError("Expected parameter loc to satisfy the constraint Real(), but found nan")

    with monkeypatch.context() as patch:
        patch.setattr(PPO, "learn", explode)
        assert main(["train", "--config", config, "--out", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "training failed at step 0" in err[0] and "nan" in err[0]
    assert run.is_dir() and not (run / "policy.json").exists()
    assert main(["train", "--config", config, "--out", str(run), "--eval-freq", "100000",
                 "--no-progress"]) == 0
    assert (run / "policy.json").is_file() and (run / "weights.pt").is_file()
    rows = np.loadtxt(run / "eval.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape[0] == 2  # this run's first and final validation, nothing of the failed one


def test_train_runs_torch_on_one_thread_unless_told(tmp_path) -> None:
    import torch

    config = write_config(tmp_path / "c.yml", n_timesteps=256)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        assert main(["train", "--config", config, "--out", str(tmp_path / "a"), "--eval-freq", "100000",
                     "--no-progress"]) == 0
        assert json.loads((tmp_path / "a" / "policy.json").read_text())["torch_threads"] == 1
        assert main(["train", "--config", config, "--out", str(tmp_path / "b"), "--eval-freq", "100000",
                     "--torch-threads", "2", "--no-progress"]) == 0
        assert json.loads((tmp_path / "b" / "policy.json").read_text())["torch_threads"] == 2
    finally:
        torch.set_num_threads(before)


def test_resume_says_it_trusts_the_folder(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--resume" in text and "can run code" in text and "you trust" in text


def test_lqr_cost_to_go_is_the_riccati_solution_behind_the_gain() -> None:
    """One Riccati solve: the shaping's cost-to-go is the action map's own solution, which solves
    A^T X + X A - X B R^-1 B^T X + P = 0 and gives the clipped-LQR gain K = B^T X / R."""
    from jointgym.agents.actions import ActionMap
    from jointgym.agents.lqr import DEFAULT_R, solve_lqr
    from jointgym.dynamics.model import OneJointStructure
    from jointgym.envs import make_sb3_vec_env
    from jointgym.training.ppo.action_wrappers import lqr_cost_to_go

    base = make_sb3_vec_env("jointgym/TwoBeam-v0", 1, seed=0)
    system = base.system
    action_map = ActionMap("lqr-residual", system, base.N_max, base.dt)
    X = lqr_cost_to_go(action_map)
    assert X is action_map.lqr.cost_to_go
    B = system.B[:, None]
    residual = system.A.T @ X + X @ system.A - X @ B @ B.T @ X / DEFAULT_R + system.P
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(system.P))
    np.testing.assert_array_equal(action_map.lqr.gain, solve_lqr(OneJointStructure(system)).gain)
    np.testing.assert_allclose(action_map.lqr.gain, B.T @ X / DEFAULT_R, rtol=1e-12)
    # a map without an LQR of its own gets the same solution for its model
    np.testing.assert_array_equal(lqr_cost_to_go(ActionMap("residual", system, base.N_max, base.dt)), X)


def test_a_resumed_run_reads_its_own_config_and_budget(tmp_path) -> None:
    """The command a Ctrl-C prints, ``--resume CHECKPOINT`` alone, continues the run with the run's
    own config (not the shipped one) to the budget it was started with (``--timesteps``
    included), and the run's records hold that budget."""
    config = write_config(tmp_path / "tiny.yml")
    run = tmp_path / "run"
    assert main(["train", "--config", config, "--timesteps", "1536", "--out", str(run), "--eval-freq", "512",
                 "--checkpoint-freq", "512", "--no-progress"]) == 0
    recorded = yaml.safe_load((run / "config.yml").read_text())["jointgym/TwoBeam-v0"]
    assert recorded["n_timesteps"] == 1536
    resumed = tmp_path / "resumed"
    assert main(["train", "--resume", str(run / "checkpoints" / "step_512"), "--out", str(resumed),
                 "--eval-freq", "512", "--no-progress"]) == 0
    meta = json.loads((resumed / "policy.json").read_text())
    assert meta["env_id"] == "jointgym/TwoBeam-v0" and meta["timesteps"] == 1536
    assert yaml.safe_load((resumed / "config.yml").read_text())["jointgym/TwoBeam-v0"]["n_timesteps"] == 1536


def test_sigterm_ends_a_run_like_ctrl_c(tmp_path) -> None:
    """``kill PID`` saves a checkpoint, says where, and exits 130, as Ctrl-C does."""
    import os
    import signal
    import subprocess
    import sys
    import time

    config = write_config(tmp_path / "tiny.yml")
    run = tmp_path / "run"
    command = [sys.executable, "-m", "jointgym.cli", "train", "--config", config, "--timesteps", "1e8",
               "--out", str(run), "--eval-freq", "256", "--no-progress"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len((run / "eval.csv").read_text().splitlines()
                                              if (run / "eval.csv").exists() else []) < 3:
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err[-2000:]
    assert "interrupted: checkpoint saved to" in err
    (checkpoint,) = (run / "checkpoints").glob("interrupted_*")
    assert (checkpoint / "model.zip").is_file()


def test_a_failed_save_names_the_file_and_leaves_nothing_partial(tmp_path) -> None:
    """A full disk while saving: the error names the file, the partial file is removed and the
    folder the save created is gone, so a retry is not refused for them."""
    import errno

    from jointgym.training.ppo.train import TrainingError, save_run

    class FullDisk:
        def save(self, path) -> None:
            Path(path).write_bytes(b"half a model")
            raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(TrainingError, match=r"best/model\.zip: cannot write \(No space left on device\)"):
        save_run(tmp_path / "best", FullDisk(), venv=None, meta={})
    assert not (tmp_path / "best").exists()


def test_resuming_twice_from_one_checkpoint_repeats_no_rows_and_keeps_its_config(tmp_path) -> None:
    """The second resume reads the checkpoint's own config (not the config.yml the first resume
    rewrote with its --n-envs) and keeps the learning curve up to the checkpoint only."""
    config = write_config(tmp_path / "c.yml", n_timesteps=512)
    run = tmp_path / "run"
    assert main(["train", "--config", config, "--out", str(run), "--eval-freq", "128",
                 "--checkpoint-freq", "256", "--no-progress"]) == 0
    checkpoint = tmp_path / "step_256"
    import shutil

    shutil.copytree(run / "checkpoints" / "step_256", checkpoint)
    shutil.copytree(checkpoint, run / "checkpoints" / "kept_256")
    resumed = run / "checkpoints" / "kept_256"
    for n_envs in ("8", None):
        extra = ["--n-envs", n_envs] if n_envs else []
        assert main(["train", "--resume", str(resumed), *extra, "--eval-freq", "128", "--no-progress"]) == 0
    rows = [int(line.split(",")[0]) for line in (run / "eval.csv").read_text().splitlines()[1:]]
    # no step twice, but for the last: the final policy, after the update that follows the last
    # rollout's validation at the same step count
    assert rows[:-1] == sorted(set(rows[:-1])) and rows[-2:] == [512, 512], rows
    meta = json.loads((run / "policy.json").read_text())
    assert meta["config"]["n_envs"] == 4  # the checkpoint's, not the first resume's 8


@pytest.mark.parametrize("env", ["jointgym/TwoBeamField-v0", "TwoBeamField-v0"])
def test_the_default_configs_missing_entry_names_the_shipped_configs_with_one(env: str) -> None:
    """A task with no entry in ppo.yml: the message names the shipped configs that have one, for
    the id and the task's bare name alike (the configs' entries are read as ``entry_id`` reads them)."""
    from jointgym.training.entries import ConfigError
    from jointgym.training.ppo.config import load_config

    named = r"shipped configs with one: .*configs/per-step\.yml.* \(pass --config\)"
    with pytest.raises(ConfigError, match=named):
        load_config(None, env)
