"""``sb3:PATH``: a model trained and saved by plain stable-baselines3 is scored without unpickling
anything from its zip."""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import jointgym  # noqa: F401 - registers the ids
from jointgym.agents.sb3_zip import SB3ZipPolicy, load_sb3_policy
from jointgym.cli import main
from jointgym.envs.task_env import make_env
from jointgym.envs.tasks import task_kwargs
from jointgym.evaluation.rollout import rollout
from jointgym.evaluation.scenarios import parse_scenario

TASK = "jointgym/TwoBeam-v0"


def sb3_class(algo: str):
    import sb3_contrib
    import stable_baselines3

    return getattr(stable_baselines3, algo, None) or getattr(sb3_contrib, algo)


#: small networks and budgets: what is tested is the rebuild, not the learning
TINY = {
    "PPO": ("MlpPolicy", {"n_steps": 64, "batch_size": 64, "n_epochs": 1}, {"net_arch": [16]}),
    "A2C": ("MlpPolicy", {"n_steps": 8}, {"net_arch": [16]}),
    "SAC": ("MlpPolicy", {"learning_starts": 32, "batch_size": 32}, {"net_arch": [16]}),
    "TD3": ("MlpPolicy", {"learning_starts": 32, "batch_size": 32}, {"net_arch": [16]}),
    "RecurrentPPO": ("MlpLstmPolicy", {"n_steps": 64, "batch_size": 64, "n_epochs": 1},
                     {"net_arch": [16], "lstm_hidden_size": 8}),
    "TQC": ("MlpPolicy", {"learning_starts": 32, "batch_size": 32},
            {"net_arch": [16], "n_quantiles": 5, "activation_fn": torch.nn.ReLU}),
}


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    """One model.zip per algorithm, trained and saved by plain SB3 on ``gymnasium.make``."""
    root = tmp_path_factory.mktemp("sb3")
    saved = {}
    for algo, (policy, kwargs, policy_kwargs) in TINY.items():
        model = sb3_class(algo)(policy, gym.make(TASK, T=0.05), seed=0, device="cpu",
                                policy_kwargs=policy_kwargs, **kwargs)
        model.learn(96)
        model.save(root / f"{algo}.zip")
        saved[algo] = root / f"{algo}.zip"
    return saved


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory) -> Path:
    """PPO trained by plain SB3 for a few thousand steps on the task."""
    from stable_baselines3 import PPO

    root = tmp_path_factory.mktemp("ppo")
    model = PPO("MlpPolicy", gym.make(TASK), seed=0, device="cpu", n_steps=512, batch_size=128, n_epochs=2,
                policy_kwargs={"net_arch": [32, 32]})
    model.learn(3072)
    model.save(root / "model.zip")
    return root / "model.zip"


class SB3Loaded:
    """SB3's own loader (it unpickles: only for our own files) behind the evaluator's interface."""

    env_kwargs: dict = {}

    def __init__(self, model, obs_rms=None) -> None:
        self.model, self.obs_rms = model, obs_rms

    def bind(self, env) -> None:
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self.obs_rms is not None:
            mean, var, clip, epsilon = self.obs_rms
            scaled = (observation - mean) / np.sqrt(var + epsilon)
            observation = np.clip(scaled, -clip, clip).astype(np.float32)
        return self.model.predict(observation, state, episode_start, deterministic)


def bound(spec_argument: str, task: str = TASK) -> SB3ZipPolicy:
    policy = load_sb3_policy(spec_argument)
    policy.bind(make_env(4, task_kwargs(task)))
    return policy


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.rsplit("\r", 1)[-1].strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("algo", list(TINY))
def test_every_algorithm_acts_as_sb3_loads_it(models, algo) -> None:
    ours = bound(str(models[algo]))
    assert ours.algo == algo
    theirs = sb3_class(algo).load(models[algo], device="cpu")
    observations = np.random.default_rng(0).normal(0, 3, (4, 4)).astype(np.float32)
    state_ours = state_theirs = None
    starts = np.ones(4, dtype=bool)
    for _ in range(3):  # the recurrent policies carry their LSTM state
        action_ours, state_ours = ours.predict(observations, state_ours, starts)
        action_theirs, state_theirs = theirs.predict(observations, state_theirs, starts, deterministic=True)
        np.testing.assert_array_equal(action_ours, action_theirs)
        starts = np.zeros(4, dtype=bool)
    assert action_ours.shape == (4, 1) and np.all((action_ours >= 0) & (action_ours <= 500))


def test_a_model_trained_by_plain_sb3_is_scored_as_sb3_would(ppo_run, tmp_path) -> None:
    from stable_baselines3 import PPO

    out = tmp_path / "eval"
    spec = f"sb3:{ppo_run}"
    assert main(["evaluate", "--task", TASK, "--policy", spec, "--scenario", "paper", "--scenario",
                 "random:3", "--out", str(out)]) == 0
    scored = json.loads((out / "summary.json").read_text())[spec]
    scenarios = [*parse_scenario("paper"), *parse_scenario("random:3", 0)]
    reference = rollout(SB3Loaded(PPO.load(ppo_run, device="cpu")), scenarios, task_kwargs(TASK))
    assert scored["J_mean"] == pytest.approx(float(reference.metrics["J"].mean()), rel=1e-12)
    assert scored["mean_force_mean"] > 0  # the network acts: not the free joint


def test_a_model_trained_on_the_normalized_view_is_scored_on_it(models, tmp_path, capsys) -> None:
    """A model trained on ``jointgym/TwoBeam-normalized-v0`` (rl-baselines3-zoo's route) is
    scored on the task with ``obs=normalized``, as SB3 would act on that view; without it the
    refusal names the option; a bad one is refused with the modes."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("jointgym/TwoBeam-normalized-v0", T=0.05), seed=0, device="cpu",
                n_steps=64, batch_size=64, n_epochs=1, policy_kwargs={"net_arch": [16]})
    model.learn(64)
    model.save(tmp_path / "normalized.zip")
    out = tmp_path / "eval"
    spec = f"sb3:{tmp_path / 'normalized.zip'},obs=normalized"
    assert main(["evaluate", "--task", TASK, "--policy", spec, "--scenario", "random:2",
                 "--out", str(out)]) == 0
    scored = json.loads((out / "summary.json").read_text())[spec]
    reference = rollout(SB3Loaded(PPO.load(tmp_path / "normalized.zip", device="cpu")),
                        parse_scenario("random:2", 0), {**task_kwargs(TASK), "obs": "normalized"})
    assert scored["J_mean"] == pytest.approx(float(reference.metrics["J"].mean()), rel=1e-12)
    assert main(["evaluate", "--task", TASK, "--policy", f"sb3:{tmp_path / 'normalized.zip'}",
                 "--scenario", "paper", "--out", str(tmp_path / "e2")]) == 2
    assert "give it: obs=normalized" in one_line_error(capsys)
    with pytest.raises(ValueError, match="obs must be one of full, normalized, sensors"):
        load_sb3_policy(f"{models['PPO']},obs=pixels")


def test_a_model_trained_under_vecnormalize_is_scored_with_its_statistics(tmp_path) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(TASK, T=0.05)]), norm_reward=False)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_steps=64, batch_size=64, n_epochs=1,
                policy_kwargs={"net_arch": [16]})
    model.learn(256)
    model.save(tmp_path / "model.zip")
    stats = (venv.obs_rms.mean, venv.obs_rms.var, venv.clip_obs, venv.epsilon)
    np.savez(tmp_path / "stats.npz", mean=stats[0], var=stats[1], clip_obs=stats[2], epsilon=stats[3])
    scenarios = parse_scenario("random:4", 0)
    ours = load_sb3_policy(f"{tmp_path / 'model.zip'},vecnormalize={tmp_path / 'stats.npz'}")
    J = rollout(ours, scenarios, task_kwargs(TASK)).metrics["J"]
    reference = rollout(SB3Loaded(PPO.load(tmp_path / "model.zip", device="cpu"), stats), scenarios,
                        task_kwargs(TASK)).metrics["J"]
    np.testing.assert_allclose(J, reference, rtol=1e-12)
    raw = rollout(load_sb3_policy(str(tmp_path / "model.zip")), scenarios, task_kwargs(TASK)).metrics["J"]
    assert not np.allclose(raw, J)  # the statistics change what the network sees


class SystemPayload:
    """Unpickling this runs ``os.system``, which writes ``marker``: proof that code from the file ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def rewrite_zip(source: Path, target: Path, **entries: bytes) -> Path:
    with zipfile.ZipFile(source) as archive:
        content = {name: archive.read(name) for name in archive.namelist()}
    content.update(entries)
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in content.items():
            archive.writestr(name, data)
    return target


def test_a_payload_in_policy_pth_is_refused_and_never_runs(models, tmp_path, capsys) -> None:
    marker = tmp_path / "ran"
    weights = io.BytesIO()
    torch.save({"log_std": SystemPayload(marker)}, weights)  # a real torch file around the payload
    planted = rewrite_zip(models["PPO"], tmp_path / "planted.zip", **{"policy.pth": weights.getvalue()})
    # the control: the payload is live, an unsafe load (this test's own, never jointgym's) runs it
    with zipfile.ZipFile(planted) as archive:
        torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=False)
    assert marker.exists()
    marker.unlink()
    out = tmp_path / "eval"
    assert main(["evaluate", "--task", TASK, "--policy", f"sb3:{planted}", "--scenario", "paper",
                 "--out", str(out)]) == 2
    error = one_line_error(capsys)
    assert "policy.pth" in error and "would run code: refused" in error, error
    assert not marker.exists() and not out.exists()


def test_payloads_in_the_zips_pickled_data_are_never_decoded(models, tmp_path) -> None:
    import base64

    marker = tmp_path / "ran"
    payload = base64.b64encode(pickle.dumps(SystemPayload(marker))).decode()
    with zipfile.ZipFile(models["SAC"]) as archive:
        data = json.loads(archive.read("data"))
    planted_entries = [value for value in data.values()
                       if isinstance(value, dict) and ":serialized:" in value]
    assert planted_entries
    for value in planted_entries:
        value[":serialized:"] = payload
    planted = rewrite_zip(models["SAC"], tmp_path / "planted.zip", data=json.dumps(data).encode())
    out = tmp_path / "eval"
    assert main(["evaluate", "--task", TASK, "--policy", f"sb3:{planted}", "--scenario", "paper",
                 "--out", str(out)]) == 0
    assert not marker.exists()


def mismatched_weights(models: dict[str, Path], tmp_path: Path) -> str:
    with zipfile.ZipFile(models["PPO"]) as archive:
        state = torch.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)
    state["action_net.weight"] = torch.zeros(1, 7)
    weights = io.BytesIO()
    torch.save(state, weights)
    return f"sb3:{rewrite_zip(models['PPO'], tmp_path / 'shapes.zip', **{'policy.pth': weights.getvalue()})}"


def unknown_class(models: dict[str, Path], tmp_path: Path) -> str:
    with zipfile.ZipFile(models["PPO"]) as archive:
        data = json.loads(archive.read("data"))
    data["policy_class"]["__module__"] = "my_project.policies"
    return f"sb3:{rewrite_zip(models['PPO'], tmp_path / 'custom.zip', data=json.dumps(data).encode())}"


def custom_activation(models: dict[str, Path], tmp_path: Path) -> str:
    with zipfile.ZipFile(models["TQC"]) as archive:
        data = json.loads(archive.read("data"))
    data["policy_kwargs"]["activation_fn"] = "<class 'my_project.Swish'>"
    return f"sb3:{rewrite_zip(models['TQC'], tmp_path / 'act.zip', data=json.dumps(data).encode())}"


def not_a_zip(models: dict[str, Path], tmp_path: Path) -> str:
    (tmp_path / "model.zip").write_text("hello")
    return f"sb3:{tmp_path / 'model.zip'}"


def pkl_statistics(models: dict[str, Path], tmp_path: Path) -> str:
    return f"sb3:{models['PPO']},vecnormalize={tmp_path / 'vecnormalize.pkl'}"


@pytest.mark.parametrize(("make_spec", "task", "message"), [
    (lambda models, tmp: f"sb3:{models['PPO']},algo=SAC", TASK,
     "algo=SAC, but the zip holds a PPO or A2C policy"),
    (lambda models, tmp: f"sb3:{models['PPO']},algo=DQN", TASK, "algo must be one of PPO, A2C, SAC"),
    (lambda models, tmp: f"sb3:{models['SAC']}", "jointgym/TwoBeamField-v0",
     "the model reads observations of shape (4,); this task gives (5,)"),
    (mismatched_weights, TASK, "policy.pth (as a PPO policy): not a readable weights file"),
    (unknown_class, TASK, "does not say its algorithm (policy class from my_project.policies); pass algo="),
    (custom_activation, TASK, "policy_kwargs.activation_fn is \"<class 'my_project.Swish'>\", known only"),
    (not_a_zip, TASK, "not a model.zip saved by stable-baselines3"),
    (pkl_statistics, TASK, "vecnormalize takes a .npz"),
    (lambda models, tmp: f"sb3:{models['PPO']},seed=3", TASK, "allowed keys algo, vecnormalize"),
    (lambda models, tmp: "sb3", TASK, "needs the path of a model.zip"),
    (lambda models, tmp: f"sb3:{tmp}", TASK, "a folder; sb3: takes the model.zip itself"),
    (lambda models, tmp: f"sb3:{models['PPO']},res_gain=6500", TASK,
     "res_gain is an option of the action parametrisation; give its kind too"),
    (lambda models, tmp: f"sb3:{models['PPO']},action=telepathy", TASK, "key 'action.kind' must be one of"),
    (lambda models, tmp: f"sb3:{models['PPO']},action=reading-gain,repeat=0.5", TASK,
     "key 'action.repeat' must be a whole number >= 1"),
    (lambda models, tmp: f"sb3:{models['PPO']},action=reading-gain", TASK,
     "the model acts with shape (1,); this task's action has shape"),
])
def test_wrong_algo_shape_or_file_is_one_line(models, tmp_path, capsys, make_spec, task, message) -> None:
    out = tmp_path / "eval"
    spec = make_spec(models, tmp_path)
    assert main(["evaluate", "--task", task, "--policy", spec, "--scenario", "paper", "--out", str(out)]) == 2
    assert message in one_line_error(capsys)
    assert not out.exists()


def test_an_unreadable_class_loads_with_algo(models, tmp_path) -> None:
    spec = unknown_class(models, tmp_path)
    assert bound(f"{spec.removeprefix('sb3:')},algo=PPO").algo == "PPO"
