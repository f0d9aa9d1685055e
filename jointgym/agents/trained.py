"""A trained policy as the evaluator uses it: network, observation statistics, action map.

A policy folder holds only data, and loading it runs no code from it:

* ``policy.json``: the description (env id and kwargs, action parametrisation, observation
  normalisation, the network's class, ``policy_kwargs`` and observation shape, seed, timesteps,
  validation J ...), checked key by key;
* ``weights.pt``: the network's tensors (its ``state_dict``), read with
  ``torch.load(weights_only=True)``, which refuses anything but tensors and plain containers;
* ``obs_stats.npz``: the observation normalisation (``mean``, ``var``, ``clip_obs``,
  ``epsilon``), read with ``np.load(allow_pickle=False)``; only when ``normalize.norm_obs``.

``jointgym train`` also writes stable-baselines3's own ``model.zip`` and ``vecnormalize.pkl``
beside them (``--resume`` needs SB3's full state); those hold pickles and are never read here.
A folder with ``seeds.json`` holds one run per seed, ``seed_<k>/`` (``jointgym train --seeds``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from jointgym.agents.actions import (
    ACTION_KINDS,
    ACTION_OPTIONS,
    VectorActionParametrization,
    action_map_for,
    unit_box,
)
from jointgym.agents.base import require_vector_env
from jointgym.agents.gain import GAIN_ALGO, GAIN_LAW, JOINTS_GAIN_LAW, is_gain_file, load_gain_policy
from jointgym.agents.memory import ObservationMemory
from jointgym.agents.provenance import check_trained_env
from jointgym.archives import ArchiveError, check_archive, read_npz
from jointgym.dynamics.validation import finite_number
from jointgym.envs.config import OBS_MODES
from jointgym.jsonio import read_json, whole_number
from jointgym.outfiles import open_output

META_FILE = "policy.json"
WEIGHTS_FILE = "weights.pt"
OBS_STATS_FILE = "obs_stats.npz"
SEEDS_FILE = "seeds.json"
#: the files a policy folder is read from (``obs_stats.npz`` only with observation normalisation)
POLICY_FILES = (META_FILE, WEIGHTS_FILE, OBS_STATS_FILE)
_OBS_STATS_KEYS = ("mean", "var", "clip_obs", "epsilon")
#: the trainers whose run folders load: ``algo`` of ``policy.json``
TRAINERS = ("ppo", "sac", GAIN_ALGO)


def seed_dir(folder: Path, seed: int) -> Path:
    """The run of one seed in a seeds folder."""
    return Path(folder) / f"seed_{seed}"


def _mapping(meta: dict, key: str, where: str) -> dict:
    value = meta.get(key, {})
    if not isinstance(value, dict):
        raise ValueError(f"{where}key '{key}' must be a mapping, got {value!r}")
    return value


def check_action(action: Any, where: str) -> dict[str, Any]:
    """Validate an action parametrisation entry (``kind`` and its options)."""
    if not isinstance(action, dict):
        raise ValueError(f"{where}key 'action' must be a mapping, got {action!r}")
    kind = action.get("kind")
    if not isinstance(kind, str) or kind not in ACTION_KINDS:
        raise ValueError(f"{where}key 'action.kind' must be one of {', '.join(ACTION_KINDS)}, got {kind!r}")
    checked: dict[str, Any] = {"kind": kind}
    for key, value in action.items():
        if key == "kind":
            continue
        name = f"{where}key 'action.{key}'"
        if key not in ACTION_OPTIONS:
            raise ValueError(f"{name} is unknown; allowed: kind, {', '.join(ACTION_OPTIONS)}")
        if not finite_number(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        if key == "repeat" and (value != int(value) or value < 1):
            raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
        checked[key] = int(value) if key == "repeat" else float(value)
    return checked


#: the most bytes a weights file may hold (a policy here is a few hundred kilobytes)
MAX_WEIGHTS_BYTES = 64 * 2**20
#: the most entries a policy's action may have
MAX_ACTION_SIZE = 64


@dataclass(frozen=True)
class NetworkSpec:
    """What builds the network before its weights are loaded."""

    name: str
    policy_kwargs: dict[str, Any]
    use_sde: bool
    observation_shape: tuple[int, ...]
    #: entries of the action (more than one for the ``reading-gain`` action)
    action_size: int = 1
    #: the learner whose network it is (``ppo``: an actor-critic; ``sac``: SAC's actor and critics)
    algo: str = "ppo"

    def to_json(self) -> dict[str, Any]:
        data = {"class": self.name, "policy_kwargs": self.policy_kwargs, "use_sde": self.use_sde,
                "observation_shape": list(self.observation_shape)}
        if self.action_size != 1:
            data["action_size"] = self.action_size
        if self.algo != "ppo":
            data["algo"] = self.algo
        return data

    @classmethod
    def from_json(cls, data: Any, where: str) -> NetworkSpec:
        from jointgym.agents.networks import (  # torch: networks only
            NETWORK_ALGOS,
            NETWORK_CLASSES,
            check_policy_kwargs,
        )

        if not isinstance(data, dict):
            raise ValueError(f"{where}key 'network' must be a mapping, got {data!r}")
        name = data.get("class")
        if name not in NETWORK_CLASSES:
            raise ValueError(f"{where}key 'network.class' must be one of {', '.join(NETWORK_CLASSES)}, "
                             f"got {name!r}")
        kwargs = check_policy_kwargs(data.get("policy_kwargs", {}), where, "network.policy_kwargs")
        use_sde = data.get("use_sde", False)
        if not isinstance(use_sde, bool):
            raise ValueError(f"{where}key 'network.use_sde' must be true or false, got {use_sde!r}")
        shape = data.get("observation_shape")
        if not isinstance(shape, list) or len(shape) != 1 or not whole_number(shape[0], 1, 4096):
            raise ValueError(f"{where}key 'network.observation_shape' must be [n] with n a whole number "
                             f"in 1..4096, got {shape!r}")
        size = data.get("action_size", 1)
        if not whole_number(size, 1, MAX_ACTION_SIZE):
            raise ValueError(f"{where}key 'network.action_size' must be a whole number in "
                             f"1..{MAX_ACTION_SIZE}, got {str(size)[:40]}")
        algo = data.get("algo", "ppo")
        if algo not in NETWORK_ALGOS:
            raise ValueError(f"{where}key 'network.algo' must be one of {', '.join(NETWORK_ALGOS)}, "
                             f"got {str(algo)[:40]!r}")
        return cls(name, kwargs, use_sde, tuple(shape), size, algo)

    def build(self) -> Any:
        import gymnasium as gym

        from jointgym.agents.networks import build_network

        space = gym.spaces.Box(-np.inf, np.inf, self.observation_shape, np.float32)
        return build_network(self.name, space, unit_box(self.action_size), self.policy_kwargs, self.use_sde,
                             self.algo)


def read_description(path: Path) -> dict[str, Any]:
    """``policy.json``, every key the evaluator reads checked (``ValueError`` naming the key)."""
    where = f"{path}: "
    meta = read_json(path)
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: corrupt (a JSON object is expected, got {type(meta).__name__})")
    meta["action"] = check_action(meta.get("action"), where)
    obs = _mapping(meta, "env_kwargs", where).get("obs", "full")
    if obs not in OBS_MODES:
        raise ValueError(f"{where}key 'env_kwargs.obs' must be one of {', '.join(OBS_MODES)}, got {obs!r}")
    check_trained_env(meta, where)
    normalize = _mapping(meta, "normalize", where)
    if not isinstance(normalize.get("norm_obs", False), bool):
        raise ValueError(f"{where}key 'normalize.norm_obs' must be true or false, "
                         f"got {normalize['norm_obs']!r}")
    if "network" not in meta:
        raise ValueError(f"{where}key 'network' is missing (a run of an earlier jointgym: convert it "
                         "with `python -m jointgym.training.ppo.export FOLDER`, which trusts its pickles)")
    meta["network"] = NetworkSpec.from_json(meta["network"], where)
    meta["memory"] = check_memory(meta.get("memory", {}), meta["network"], where)
    return meta


def check_memory(memory: Any, network: NetworkSpec, where: str) -> dict[str, int]:
    """Validate the ``memory`` entry: ``frames`` stacked readings (0: none) and the network's
    ``privileged`` training-only inputs (``jointgym.agents.memory``)."""
    if not isinstance(memory, dict) or set(memory) - {"frames", "privileged"}:
        raise ValueError(f"{where}key 'memory' must be a mapping with frames and privileged, got {memory!r}")
    checked = {}
    for key in ("frames", "privileged"):
        value = memory.get(key, 0)
        if not whole_number(value, 0, 4096):
            raise ValueError(f"{where}key 'memory.{key}' must be a whole number in 0..4096, got {value!r}")
        checked[key] = value
    if checked["privileged"] != network.policy_kwargs.get("privileged", 0):
        raise ValueError(f"{where}key 'memory.privileged' must equal 'network.policy_kwargs.privileged'")
    if checked["privileged"] and not checked["frames"]:
        raise ValueError(f"{where}key 'memory.privileged' needs memory.frames >= 1")
    return checked


def write_weights(path: Path, network: Any) -> None:
    """The network's ``state_dict`` as tensors only (what ``load_tensors`` accepts)."""
    import torch

    with open_output(path, binary=True) as handle:
        torch.save({k: v.detach().cpu().clone() for k, v in network.state_dict().items()}, handle)


def _reason(error: BaseException) -> str:
    """The first line of ``error`` (at most 160 characters), for a one-line message."""
    text = str(error).strip().splitlines()[0] if str(error).strip() else ""
    return f"{type(error).__name__}{': ' + text[:160] if text else ''}"


def load_tensors(source: str | Path | IO[bytes], name: str) -> dict[str, Any]:
    """A ``state_dict`` of finite tensors from ``source`` (a path or a binary file), read with
    ``torch.load(weights_only=True)``: a pickle of anything but tensors and plain containers is
    refused, never run. ``ValueError`` naming ``name`` otherwise."""
    import pickle

    import torch

    try:
        check_archive(source, MAX_WEIGHTS_BYTES)
    except ArchiveError as error:
        raise ValueError(f"{name}: not a readable weights file ({error})") from None
    try:
        state = torch.load(source, map_location="cpu", weights_only=True)
        if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
            raise TypeError("not a mapping of tensors")
        if not all(bool(torch.isfinite(v).all()) for v in state.values()):
            raise ValueError("weights that are NaN or inf")
    except pickle.UnpicklingError:
        raise ValueError(f"{name}: not a readable weights file (it pickles objects other than tensors, "
                         "whose loading would run code: refused)") from None
    except Exception as error:  # noqa: BLE001 - any failure to read it is a corrupt file
        raise ValueError(f"{name}: not a readable weights file ({_reason(error)})") from None
    return state


def load_into(network: Any, state: dict[str, Any], name: str) -> None:
    """``network.load_state_dict(state, strict=True)``; ``ValueError`` naming ``name`` when the
    tensors do not fit the network (missing, unexpected or differently shaped)."""
    try:
        network.load_state_dict(state, strict=True)
    except Exception as error:  # noqa: BLE001
        raise ValueError(f"{name}: not a readable weights file ({_reason(error)})") from None


def write_obs_stats(path: Path, mean: np.ndarray, var: np.ndarray, clip_obs: float, epsilon: float) -> None:
    """Observation statistics as plain arrays (what ``read_obs_stats`` accepts)."""
    with open_output(path, binary=True) as handle:
        np.savez(handle, mean=np.asarray(mean, dtype=np.float64), var=np.asarray(var, dtype=np.float64),
                 clip_obs=np.float64(clip_obs), epsilon=np.float64(epsilon))


def read_obs_stats(path: Path, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``(mean, var, clip_obs, epsilon)`` from ``obs_stats.npz``: numbers only (no pickles), each
    array's declared size checked against ``shape`` before it is read
    (``jointgym.archives.read_npz``)."""
    try:
        data = read_npz(path, _OBS_STATS_KEYS, max(math.prod(shape), 1))
    except ArchiveError as error:
        raise ValueError(f"{path}: corrupt observation statistics ({error})") from None
    mean, var, clip_obs, epsilon = (np.asarray(data[k], dtype=np.float64) for k in _OBS_STATS_KEYS)
    if mean.shape != shape or var.shape != shape:
        raise ValueError(f"{path}: mean and var must have shape {shape}, got {mean.shape} and {var.shape}")
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)):
        raise ValueError(f"{path}: mean must be finite and var finite and >= 0")
    for name, value in (("clip_obs", clip_obs), ("epsilon", epsilon)):
        if value.shape != () or not np.isfinite(value) or value <= 0:
            raise ValueError(f"{path}: {name} must be one finite number > 0, got {value!r}")
    return mean, var, float(clip_obs), float(epsilon)


def normalize_observation(observation: np.ndarray, stats: tuple | None) -> np.ndarray:
    """``observation`` as VecNormalize shows it to the network: ``(obs - mean) / sqrt(var + epsilon)``
    clipped to ``[-clip, clip]``, with ``stats = (mean, var, clip, epsilon)``; as it is when None."""
    if stats is None:
        return observation
    mean, var, clip, epsilon = stats
    return np.clip((observation - mean) / np.sqrt(var + epsilon), -clip, clip).astype(np.float32)


class ActionHold:
    """An action decided every ``repeat`` calls and held in between, as the training's action
    wrapper held it; a new decision at every episode start."""

    def __init__(self, repeat: int) -> None:
        self.repeat = repeat
        self._held: Any = None
        self._age = 0

    def __call__(self, decide: Any, episode_start: np.ndarray | None) -> Any:
        """The held action, or ``decide()``'s when one is due."""
        restart = episode_start is not None and bool(np.any(episode_start))
        if self._held is None or restart or self._age >= self.repeat:
            self._held = decide()
            self._age = 0
        self._age += 1
        return self._held


class TrainedPolicy:
    """``predict`` maps observations through the training's running mean and variance to the
    network, whose action in [-1, 1] the wrapped environment turns into newtons.

    :param model: anything with SB3's ``predict`` and ``observation_space`` (the actor-critic
        network, or a PPO model during training)
    :param meta: the run's ``policy.json`` (env id, env kwargs, action parametrisation, ...)
    :param obs_stats: ``(mean, var, clip, epsilon)`` of the observation normalisation, or None
    """

    def __init__(self, model: Any, meta: dict[str, Any], obs_stats: tuple | None) -> None:
        self.model = model
        self.meta = meta
        self.obs_stats = obs_stats
        self.action = dict(meta["action"])
        self._hold = ActionHold(int(self.action.get("repeat", 1)))
        memory = meta.get("memory", {})
        self.frames = int(memory.get("frames", 0))
        self.privileged = int(memory.get("privileged", 0))
        self.memory: ObservationMemory | None = None
        # only the observation layout comes from training: the evaluation sets everything else
        # (T, dt, N_max, modes, ...), the same for every policy it scores
        trained_with = meta.get("env_kwargs", {})
        self.env_kwargs: dict[str, Any] = {"obs": trained_with.get("obs", "full")}

    @classmethod
    def load(cls, folder: str | Path) -> TrainedPolicy:
        """Load a run folder or checkpoint holding policy.json, weights.pt (and obs_stats.npz)."""
        import torch

        # a 64x64 MLP on a few dozen observations: one thread is fastest (more only contend)
        torch.set_num_threads(1)
        folder = run_folder(folder)
        for name in (META_FILE, WEIGHTS_FILE):
            if not (folder / name).is_file():
                raise ValueError(f"{folder / name}: missing (a jointgym policy folder holds "
                                 f"{', '.join(POLICY_FILES)})")
        meta = read_description(folder / META_FILE)
        spec: NetworkSpec = meta["network"]
        try:
            network = spec.build()
        except Exception as error:  # noqa: BLE001 - SB3 refusing the described network
            raise ValueError(f"{folder / META_FILE}: key 'network' describes no buildable network "
                             f"({type(error).__name__}: {error})") from None
        weights = folder / WEIGHTS_FILE
        load_into(network, load_tensors(weights, str(weights)), str(weights))
        network.set_training_mode(False)
        meta["network"] = spec.to_json()
        stats = None
        if meta.get("normalize", {}).get("norm_obs", False):
            if not (folder / OBS_STATS_FILE).is_file():
                raise ValueError(f"{folder / OBS_STATS_FILE}: missing (the policy was trained on "
                                 "normalised observations)")
            stats = read_obs_stats(folder / OBS_STATS_FILE, spec.observation_shape)
        return cls(network, meta, stats)

    def bind(self, env: Any) -> None:
        require_vector_env(env, "a trained network policy")
        expected = tuple(self.model.observation_space.shape)
        got = tuple(env.single_observation_space.shape)
        if self.frames:
            self.memory = ObservationMemory(self.frames, int(got[0]))
            got = (self.memory.size + self.privileged,)
        if expected != got:
            raise ValueError(
                f"PPO policy observation shape {expected} does not match the environment's {got} "
                f"(trained with env_kwargs {self.env_kwargs})"
            )
        mode = getattr(env, "obs_mode", None)
        if mode is not None and mode != self.env_kwargs.get("obs", "full"):
            raise ValueError(f"PPO policy was trained with obs={self.env_kwargs.get('obs', 'full')!r}, "
                             f"environment has obs={mode!r}")

    def wrap_env(self, env: Any) -> Any:
        return VectorActionParametrization(env, action_map_for(env, self.action))

    def remember(self, observation: np.ndarray, episode_start: np.ndarray | None) -> np.ndarray:
        """The memory features of the newest readings, zeros for the critic's training-only
        inputs (the actor does not read them)."""
        if self.memory is None:
            self.memory = ObservationMemory(self.frames, int(np.shape(observation)[-1]))
        single = np.ndim(observation) == 1
        features = self.memory.push(np.atleast_2d(observation), episode_start)
        if self.privileged:
            blank = np.zeros((len(features), self.privileged), np.float32)
            features = np.concatenate((features, blank), axis=1)
        return features[0] if single else features

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The network's action in [-1, 1], held for ``repeat`` calls as in training."""
        if self.frames:
            observation = self.remember(observation, episode_start)
        def decide() -> np.ndarray:
            normalized = normalize_observation(observation, self.obs_stats)
            return self.model.predict(normalized, deterministic=deterministic)[0]

        return self._hold(decide, episode_start), None


@dataclass(frozen=True)
class SeedSet:
    """The runs of one config trained with several seeds: ``folder/seed_<k>/`` per seed."""

    folder: Path
    seeds: tuple[int, ...]
    policies: tuple[Any, ...]


def read_seeds(folder: Path) -> tuple[int, ...]:
    """The seeds listed in ``folder/seeds.json`` (distinct whole numbers >= 0, at least one)."""
    path = Path(folder) / SEEDS_FILE
    data = read_json(path)
    seeds = data.get("seeds") if isinstance(data, dict) else None
    if (not isinstance(seeds, list) or not seeds or len(set(map(repr, seeds))) != len(seeds)
            or not all(whole_number(s) for s in seeds)):
        raise ValueError(f"{path}: key 'seeds' must be a non-empty list of distinct whole numbers >= 0, "
                         f"got {seeds!r}")
    return tuple(seeds)


def run_folder(path: str | Path) -> Path:
    """The run folder ``path`` names: the folder itself, or the one whose ``policy.json`` it is;
    ``ValueError`` for any other file (a user's ``learned:run/eval.csv`` is no policy)."""
    path = Path(path)
    if path.is_file() and path.name != META_FILE:
        raise ValueError(f"{path}: a file, not a policy folder (give the run folder, which holds "
                         f"{META_FILE})")
    return path.parent if path.is_file() else path


def policy_algo(folder: str | Path) -> str:
    """The trainer of a run folder: its ``policy.json``'s ``algo`` (``ppo`` when absent, as in
    every PPO run); ``ValueError`` if there is no readable ``policy.json``."""
    path = run_folder(folder) / META_FILE
    if not path.is_file():
        raise ValueError(f"{path}: missing (a jointgym policy folder holds {META_FILE}, and for a "
                         f"network {WEIGHTS_FILE} and, with norm_obs, {OBS_STATS_FILE})")
    meta = read_json(path)
    algo = meta.get("algo", "ppo") if isinstance(meta, dict) else None
    if algo not in TRAINERS:
        raise ValueError(f"{path}: key 'algo' must be one of {', '.join(TRAINERS)}, got {algo!r}")
    return algo


def load_policy(folder: str | Path) -> Any:
    """The policy of a run folder, whichever trainer made it (``TRAINERS``): a gain policy
    (CMA-ES's, or PPO's, with ``law: gain``, or ``chain-gain`` on several joints) or a PPO
    network."""
    policy_algo(folder)
    run = run_folder(folder)
    meta = read_json(run / META_FILE)
    law = meta.get("law") if isinstance(meta, dict) else None
    if law is not None and law not in (GAIN_LAW, JOINTS_GAIN_LAW):
        raise ValueError(f"{run / META_FILE}: key 'law' must be {GAIN_LAW} or {JOINTS_GAIN_LAW}, got {law!r}")
    if is_gain_file(meta):
        return load_gain_policy(run)
    return TrainedPolicy.load(folder)


def load_seed_set(folder: str | Path) -> SeedSet:
    """Every seed's policy of a seeds folder (each loaded as ``load_policy``)."""
    folder = Path(folder)
    seeds = read_seeds(folder)
    policies = []
    for seed in seeds:
        run = seed_dir(folder, seed)
        if not run.is_dir():
            raise ValueError(f"{run}: missing (listed in {folder / SEEDS_FILE})")
        policies.append(load_policy(run))
    return SeedSet(folder, seeds, tuple(policies))

