"""A policy folder is data: loading it runs no code, and a bad description is one line naming the key."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jointgym.agents.learned import PPO_DIR
from jointgym.agents.trained import TrainedPolicy
from jointgym.cli import main
from tests.conftest import write_tiny_config


class Payload:
    """Unpickling this creates ``marker``: proof that code from the file ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:

    root = tmp_path_factory.mktemp("policy_files")
    write_tiny_config(root / "tiny.yml", n_timesteps=256, n_epochs=1, policy_kwargs="dict(net_arch=[8])",
                      normalize="{'norm_obs': True, 'norm_reward': False}")
    assert main(["train", "--config", str(root / "tiny.yml"), "--out", str(root / "run"), "--eval-freq",
                 "100000", "--no-progress"]) == 0
    return root / "run"


def plant_in_zip(path: Path, payload: bytes) -> None:
    """Rewrite SB3's model.zip with the payload in every pickled ``data`` entry and as every
    ``.pth`` entry (the policy, the optimizer, the torch variables)."""
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    serialized = [value for value in data.values() if isinstance(value, dict) and ":serialized:" in value]
    assert serialized  # SB3 pickles part of its state here
    for value in serialized:
        value[":serialized:"] = base64.b64encode(payload).decode()
    entries["data"] = json.dumps(data).encode()
    for name in entries:
        if name.endswith(".pth"):
            entries[name] = payload
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)


def evaluate(folder: Path, out: Path) -> int:
    return main(["evaluate", "--policy", f"ppo:{folder}", "--scenario", "paper", "--out", str(out)])


def test_payloads_in_sb3_files_never_run(run, tmp_path, capsys) -> None:
    """model.zip and vecnormalize.pkl carry live payloads (SB3's loader and pickle run them), yet
    the evaluator loads the policy and scores it: it never opens them."""
    marker = tmp_path / "ran"
    payload = pickle.dumps(Payload(marker))
    folder = tmp_path / "planted"
    shutil.copytree(run, folder)
    (folder / "vecnormalize.pkl").write_bytes(payload)
    plant_in_zip(folder / "model.zip", payload)
    # the payloads are live: the unsafe loaders run them
    pickle.loads((folder / "vecnormalize.pkl").read_bytes())
    assert marker.exists()
    marker.unlink()
    from stable_baselines3 import PPO

    try:
        PPO.load(folder / "model.zip", device="cpu")
    except Exception:  # noqa: BLE001 - it may fail after the payload ran
        pass
    assert marker.exists()
    marker.unlink()
    assert evaluate(folder, tmp_path / "eval") == 0
    assert not marker.exists()
    assert json.loads((tmp_path / "eval" / "summary.json").read_text())[f"ppo:{folder}"]["J_mean"] > 0


@pytest.mark.parametrize("target", ["weights.pt", "obs_stats.npz"])
def test_payloads_in_the_policy_files_are_refused_without_running(run, tmp_path, capsys, target) -> None:
    marker = tmp_path / "ran"
    folder = tmp_path / "planted"
    shutil.copytree(run, folder)
    if target == "weights.pt":
        torch.save({"weights": Payload(marker)}, folder / target)  # a real torch file around it
    else:
        with open(folder / target, "wb") as handle:
            np.savez(handle, mean=np.array([Payload(marker)], dtype=object), var=np.ones(5),
                     clip_obs=np.float64(10), epsilon=np.float64(1e-8))
    assert not marker.exists()
    assert evaluate(folder, tmp_path / "eval") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and target in err[0]
    assert not marker.exists()


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda m: m.update(action="residual"), "'action'"),
        (lambda m: m["action"].update(kind=3), "'action.kind'"),
        (lambda m: m["action"].update(repeat="two"), "'action.repeat'"),
        (lambda m: m["action"].update(res_base=[4]), "'action.res_base'"),
        (lambda m: m.update(env_kwargs=["obs"]), "'env_kwargs'"),
        (lambda m: m["env_kwargs"].update(obs=5), "'env_kwargs.obs'"),
        (lambda m: m.update(normalize={"norm_obs": "yes"}), "'normalize.norm_obs'"),
        (lambda m: m.update(network=None), "'network'"),
        (lambda m: m["network"].update({"class": "os.system"}), "'network.class'"),
        (lambda m: m["network"].update(observation_shape="5"), "'network.observation_shape'"),
        (lambda m: m["network"].update(use_sde=1), "'network.use_sde'"),
        (lambda m: m["network"]["policy_kwargs"].update(net_arch="big"), "'network.policy_kwargs.net_arch'"),
        (lambda m: m["network"]["policy_kwargs"].update(net_arch=[10**9]),
         "'network.policy_kwargs.net_arch'"),
        (lambda m: m["network"]["policy_kwargs"].update(activation_fn="os.system"),
         "'network.policy_kwargs.activation_fn'"),
    ],
)
def test_policy_json_of_wrong_types_is_one_line_naming_the_key(run, tmp_path, capsys, change, key) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(run, folder)
    meta = json.loads((folder / "policy.json").read_text())
    change(meta)
    (folder / "policy.json").write_text(json.dumps(meta))
    assert evaluate(folder, tmp_path / "eval") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "policy.json" in err[0], err


def test_obs_stats_of_the_wrong_shape_is_refused(run, tmp_path, capsys) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(run, folder)
    with open(folder / "obs_stats.npz", "wb") as handle:
        np.savez(handle, mean=np.zeros(3), var=np.ones(3), clip_obs=np.float64(10), epsilon=np.float64(1e-8))
    assert evaluate(folder, tmp_path / "eval") == 2
    assert "obs_stats.npz: mean and var must have shape (5,)" in capsys.readouterr().err


@pytest.mark.parametrize("folder", sorted(PPO_DIR.iterdir()), ids=lambda p: p.name)
def test_the_shipped_ppo_policies_are_data_only(folder) -> None:
    """No pickle ships with the package: each folder holds one description, a gain policy PPO
    trained (``algo: ppo``, ``law: gain``, or on a several-joint task ``law: chain-gain``), which
    loads without torch."""
    from jointgym.agents.gain import GainPolicy
    from jointgym.agents.trained import load_policy
    from jointgym.envs.tasks import CHAIN_TASK_IDS

    assert sorted(p.name for p in folder.iterdir()) == ["policy.json"]
    meta = json.loads((folder / "policy.json").read_text())
    chain = meta["env_id"] in CHAIN_TASK_IDS
    assert meta["algo"] == "ppo" and meta["law"] == ("chain-gain" if chain else "gain")
    policy = load_policy(folder)
    assert isinstance(policy, GainPolicy) and policy.joints == (3 if chain else 1)


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                    | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6)
KEYS = ("action", "env_kwargs", "normalize", "network", "kind", "obs", "norm_obs", "class", "policy_kwargs",
        "use_sde", "observation_shape", "net_arch", "log_std_init", "repeat", "res_base")


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.lists(st.sampled_from(KEYS), min_size=1, max_size=3), value=JSON)
def test_any_json_in_policy_json_loads_or_is_one_line_naming_it(run, tmp_path, path, value) -> None:
    """Whatever valid JSON sits at any key: a loaded policy or one ValueError line, never
    another exception."""
    folder = tmp_path / "fuzz"
    if not folder.exists():
        shutil.copytree(run, folder)
    meta = json.loads((run / "policy.json").read_text())
    node = meta
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[path[-1]] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    try:
        TrainedPolicy.load(folder)
    except ValueError as error:
        message = str(error)
        assert len(message.splitlines()) == 1 and ("policy.json" in message or "weights.pt" in message)
