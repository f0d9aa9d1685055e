"""``sb3:PATH[,algo=NAME][,vecnormalize=FILE.npz][,obs=MODE]``: a ``model.zip`` saved by plain
stable-baselines3 (``PPO``, ``A2C``, ``SAC``, ``TD3``; sb3-contrib's ``RecurrentPPO``, ``TQC``;
``MlpPolicy`` or ``MlpLstmPolicy``), scored without unpickling anything.

What is read from the zip, and how:

* ``data``, as JSON: the module of the policy's class (which algorithm's policy it is), the
  ``policy_kwargs`` fields SB3 writes readably (``net_arch``, ``activation_fn`` by name, ...),
  ``use_sde``, and the shapes and bounds of the spaces. The pickles SB3 stores in it
  (``":serialized:"``) are never decoded: a setting found only there (a custom class) is refused.
* ``policy.pth``: the policy's ``state_dict`` through ``torch.load(weights_only=True)``, which
  refuses a pickle of anything but tensors (a payload is refused, never run).
* Nothing else (the optimizers' state, ``pytorch_variables.pth``) is opened.

The observation and action spaces are the task's (checked against the shapes and bounds the zip
records), the policy is SB3's class for the algorithm built with those settings, and the weights
are loaded strictly (every tensor, each of its shape). ``algo=`` names the algorithm when the zip
does not (a policy class outside SB3's modules); it must agree with the zip when the zip does.

A model trained under ``VecNormalize`` sees normalised observations: ``vecnormalize=FILE.npz``
gives its statistics as arrays (``mean``, ``var``, ``clip_obs``, ``epsilon``, the format of a
jointgym run's ``obs_stats.npz``; SB3's ``vecnormalize.pkl`` is a pickle and is not opened)::

    np.savez("stats.npz", mean=venv.obs_rms.mean, var=venv.obs_rms.var, clip_obs=venv.clip_obs,
             epsilon=venv.epsilon)

A model trained on another observation of the task than its own (``obs="normalized"``, as
``jointgym/TwoBeam-normalized-v0`` and rl-baselines3-zoo's route give it) is shown that one:
``obs=normalized`` (or ``full``, ``sensors``).

A model trained under jointgym's action parametrisation (``VecActionParametrization`` or
``ActionParametrization``: actions in [-1, 1] mapped to newtons, held ``repeat`` periods) is
scored with the same map: ``action=KIND`` and its options (``res_base``, ``res_gain``,
``repeat``, ... as the wrapper took them), e.g.
``sb3:model.zip,action=reading-gain,res_base=8,res_gain=6500,repeat=4``.
"""

from __future__ import annotations

import io
import re
import zipfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from jointgym import jsonio
from jointgym.agents.actions import ACTION_OPTIONS, VectorActionParametrization, action_map_for
from jointgym.agents.base import require_vector_env
from jointgym.agents.networks import layer_sizes
from jointgym.agents.spec_grammar import SB3_ALGOS, SB3_FORM
from jointgym.agents.trained import (
    ActionHold,
    check_action,
    load_into,
    load_tensors,
    normalize_observation,
    read_obs_stats,
)
from jointgym.archives import ArchiveError, read_member
from jointgym.dynamics import validation as check
from jointgym.envs.config import OBS_MODES

#: the module of the policy class SB3 records in ``data`` -> the algorithms whose policies it builds
POLICY_MODULES = {
    "stable_baselines3.common.policies": ("PPO", "A2C"),
    "stable_baselines3.sac.policies": ("SAC",),
    "stable_baselines3.td3.policies": ("TD3",),
    "sb3_contrib.common.recurrent.policies": ("RecurrentPPO",),
    "sb3_contrib.tqc.policies": ("TQC",),
}
#: the policy class of each algorithm, in its ``POLICY_MODULES`` module
_POLICY_CLASSES = {"PPO": "ActorCriticPolicy", "A2C": "ActorCriticPolicy", "SAC": "SACPolicy",
                   "TD3": "TD3Policy", "RecurrentPPO": "RecurrentActorCriticPolicy", "TQC": "TQCPolicy"}
#: the algorithms whose policy takes ``use_sde`` from the algorithm rather than ``policy_kwargs``
_ON_POLICY = ("PPO", "A2C", "RecurrentPPO")
#: the action parametrisation's options a spec may give (with ``action=KIND``)
_ACTION_SPEC_OPTIONS = tuple(o for o in ACTION_OPTIONS if o not in ("reward_scale", "lqr_shaping"))
#: the options of the spec after its path
SPEC_OPTIONS = ("algo", "vecnormalize", "obs", "action", *_ACTION_SPEC_OPTIONS)
#: the most bytes of the zip's ``data`` and ``policy.pth`` read (a zip bomb is refused)
MAX_DATA_BYTES = 4 * 2**20
MAX_WEIGHTS_BYTES = 64 * 2**20
#: the activations an ``activation_fn`` may name (torch.nn classes)
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "Mish", "SELU",
               "Identity")
#: ``policy_kwargs`` that only matter for training (the optimizer): not rebuilt
_TRAINING_ONLY = ("optimizer_class", "optimizer_kwargs")
#: ``policy_kwargs`` that are true or false
_BOOL_KWARGS = ("normalize_images", "share_features_extractor", "ortho_init", "use_sde", "full_std",
                "use_expln", "squash_output", "shared_lstm", "enable_critic_lstm")
#: ``policy_kwargs`` that are whole numbers, and their ranges
_INT_KWARGS = {"n_critics": (1, 16), "n_quantiles": (1, 1024), "lstm_hidden_size": (1, 1024),
               "n_lstm_layers": (1, 8)}
#: ``policy_kwargs`` that are numbers, and their ranges
_FLOAT_KWARGS = {"log_std_init": (-20.0, 5.0), "clip_mean": (0.0, 100.0)}
#: the feature extractor a ``MlpPolicy`` uses (any other would be code jointgym does not have)
_FLATTEN = "<class 'stable_baselines3.common.torch_layers.FlattenExtractor'>"
_CLASS_NAME = re.compile(r"^<class '([A-Za-z0-9_.]+)'>$")


def parse_sb3_spec(argument: str) -> tuple[Path, str | None, Path | None, dict[str, Any] | None, str | None]:
    """``PATH[,algo=NAME][,vecnormalize=FILE][,obs=MODE][,action=KIND,..]`` as ``(path, algo or
    None, statistics or None, action parametrisation or None, observation or None)``;
    ``ValueError`` with the form for anything else."""
    path, _, options = argument.partition(",")
    if not path.strip():
        raise ValueError(f"policy spec sb3 needs the path of a model.zip; form: {SB3_FORM}")
    values = check.key_values("policy spec sb3", options, SPEC_OPTIONS, f"form: {SB3_FORM}",
                              ("algo", "vecnormalize", "obs", "action")) if options else {}
    algo = values.get("algo")
    if algo is not None:
        names = {name.lower(): name for name in SB3_ALGOS}
        if algo.lower() not in names:
            raise ValueError(f"policy spec sb3: algo must be one of {', '.join(SB3_ALGOS)}, got {algo!r}")
        algo = names[algo.lower()]
    stats = values.get("vecnormalize")
    if stats is not None and not stats.endswith(".npz"):
        raise ValueError(f"policy spec sb3: vecnormalize takes a .npz of mean, var, clip_obs and epsilon, "
                         f"got {stats!r} (SB3's vecnormalize.pkl is a pickle, never opened)")
    given = {key: values[key] for key in _ACTION_SPEC_OPTIONS if key in values}
    action = None
    if "action" in values:
        action = check_action({"kind": values["action"], **given}, "policy spec sb3: ")
    elif given:
        raise ValueError(f"policy spec sb3: {sorted(given)[0]} is an option of the action parametrisation; "
                         f"give its kind too (action=reading-gain, ...); form: {SB3_FORM}")
    obs = values.get("obs")
    if obs is not None and obs not in OBS_MODES:
        raise ValueError(f"policy spec sb3: obs must be one of {', '.join(OBS_MODES)} (the observation it "
                         f"was trained on), got {obs!r}")
    return Path(path.strip()), algo, Path(stats) if stats else None, action, obs


def read_sb3_zip(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The zip's ``data`` (parsed JSON, its pickles left encoded) and ``policy.pth``'s tensors;
    ``ValueError`` naming the file for anything else."""
    where = f"sb3:{path}"
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as error:
        raise ValueError(f"{where}: not a model.zip saved by stable-baselines3 "
                         f"({getattr(error, 'strerror', None) or error})") from None
    with archive:
        try:
            raw_data = read_member(archive, "data", MAX_DATA_BYTES)
            weights = read_member(archive, "policy.pth", MAX_WEIGHTS_BYTES)
        except ArchiveError as error:
            raise ValueError(f"{where}: {error} (a model.save of stable-baselines3 holds data and "
                             "policy.pth)") from None
    try:
        data = jsonio.loads_strict(raw_data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as error:
        raise ValueError(f"{where}: its 'data' is not readable JSON ({type(error).__name__})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{where}: its 'data' is not a JSON object")
    return data, load_tensors(io.BytesIO(weights), f"{where}:policy.pth")


def zip_algo(data: dict[str, Any], given: str | None, where: str) -> str:
    """The algorithm whose policy the zip holds: from the module of its policy class (PPO and
    A2C share a policy; PPO's data has ``clip_range``), checked against ``algo=`` when given."""
    policy_class = data.get("policy_class")
    module = policy_class.get("__module__") if isinstance(policy_class, dict) else None
    algos = POLICY_MODULES.get(module) if isinstance(module, str) else None
    if given is not None:
        if algos is not None and given not in algos:
            raise ValueError(f"{where}: algo={given}, but the zip holds a {' or '.join(algos)} policy "
                             f"({module})")
        return given
    if algos is None:
        raise ValueError(f"{where}: the zip does not say its algorithm (policy class from "
                         f"{module if isinstance(module, str) else 'nowhere readable'}); pass "
                         f"algo={'|'.join(SB3_ALGOS)}: {SB3_FORM}")
    if algos == ("PPO", "A2C"):
        return "PPO" if "clip_range" in data else "A2C"
    return algos[0]


def _activation(value: Any, name: str) -> Any:
    import torch

    match = _CLASS_NAME.match(value) if isinstance(value, str) else None
    short = match.group(1).rsplit(".", 1)[-1] if match else None
    if match is None or not match.group(1).startswith("torch.nn.") or short not in ACTIVATIONS:
        raise ValueError(f"{name} is {value!r}, known only from the zip's pickle (not run); allowed: "
                         f"torch.nn's {', '.join(ACTIVATIONS)}")
    return getattr(torch.nn, short)


def policy_settings(data: dict[str, Any], algo: str, where: str) -> dict[str, Any]:
    """The keyword arguments of the algorithm's policy class, from the readable ``policy_kwargs``
    and ``use_sde`` of ``data``; ``ValueError`` naming a setting jointgym cannot rebuild."""
    raw = data.get("policy_kwargs") or {}
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: its policy_kwargs are not readable ({raw!r})")
    settings: dict[str, Any] = {}
    if algo in _ON_POLICY:
        use_sde = data.get("use_sde", False)
        if not isinstance(use_sde, bool):
            raise ValueError(f"{where}: its use_sde must be true or false, got {use_sde!r}")
        settings["use_sde"] = use_sde
    for key, value in raw.items():
        name = f"{where}: policy_kwargs.{key}"
        if key in (":type:", ":serialized:", *_TRAINING_ONLY):
            continue
        if key == "net_arch":
            if isinstance(value, dict):
                if not value or set(value) - {"pi", "vf", "qf"}:
                    raise ValueError(f"{name} takes the keys pi, vf and qf, got {sorted(value)}")
                value = {part: layer_sizes(f"{name}.{part}", layers) for part, layers in value.items()}
            else:
                value = layer_sizes(name, value)
        elif key == "activation_fn":
            value = _activation(value, name)
        elif key == "features_extractor_class":
            if value != _FLATTEN:
                raise ValueError(f"{name} is {value!r}; only an MlpPolicy's FlattenExtractor is rebuilt")
            continue
        elif key in ("features_extractor_kwargs", "lstm_kwargs"):
            if value not in (None, {}):
                raise ValueError(f"{name} must be empty, got {value!r}")
            continue
        elif key in _BOOL_KWARGS:
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be true or false, got {value!r}")
        elif key in _INT_KWARGS:
            low, high = _INT_KWARGS[key]
            if not jsonio.whole_number(value, low, high):
                raise ValueError(f"{name} must be a whole number in {low}..{high}, got {value!r}")
        elif key in _FLOAT_KWARGS:
            low, high = _FLOAT_KWARGS[key]
            if not check.finite_number(value) or not low <= value <= high:
                raise ValueError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}")
            value = float(value)
        else:
            known = ("net_arch", "activation_fn", *_BOOL_KWARGS, *_INT_KWARGS, *_FLOAT_KWARGS)
            raise ValueError(f"{name} is not rebuilt by jointgym; allowed: {', '.join(known)}")
        settings[key] = value
    return settings


def policy_class(algo: str) -> type:
    """SB3's policy class of ``algo`` (its ``MlpPolicy``; ``MlpLstmPolicy`` for RecurrentPPO),
    imported from its ``POLICY_MODULES`` module when asked for."""
    import importlib

    module = next(name for name, algos in POLICY_MODULES.items() if algo in algos)
    return getattr(importlib.import_module(module), _POLICY_CLASSES[algo])


def _recorded_box(data: dict[str, Any], key: str) -> tuple[tuple[int, ...] | None, np.ndarray | None,
                                                          np.ndarray | None]:
    """The shape and bounds the zip records for a Box space (None where not readable)."""
    space = data.get(key)
    if not isinstance(space, dict):
        return None, None, None
    shape = space.get("_shape")
    shape = tuple(shape) if isinstance(shape, list) and all(isinstance(n, int) for n in shape) else None

    def bound(text: Any) -> np.ndarray | None:
        if not isinstance(text, str) or not re.fullmatch(r"\[[-+0-9.eEinf \n]*\]", text):
            return None
        try:
            return np.array(text.strip("[]").split(), dtype=float)
        except ValueError:
            return None

    return shape, bound(space.get("low")), bound(space.get("high"))


def check_spaces(data: dict[str, Any], env: Any, where: str) -> None:
    """``ValueError`` when the zip records observations or actions other than the task's."""
    observation, action = env.single_observation_space, env.single_action_space
    shape, _, _ = _recorded_box(data, "observation_space")
    if shape is not None and shape != tuple(observation.shape):
        hint = (" (trained on obs='normalized', as TwoBeam-normalized-v0? give it: obs=normalized)"
                if len(shape) == 1 and shape[0] == observation.shape[0] + 1 else
                " (trained on another task or observation? give the one it was trained on: "
                "obs=full|normalized|sensors)")
        raise ValueError(f"{where}: the model reads observations of shape {shape}; this task gives "
                         f"{tuple(observation.shape)}{hint}")
    shape, low, high = _recorded_box(data, "action_space")
    if shape is not None and shape != tuple(action.shape):
        raise ValueError(f"{where}: the model acts with shape {shape}; this task's action has shape "
                         f"{tuple(action.shape)} (trained under jointgym's action parametrisation? give "
                         "it: action=reading-gain,res_base=8,res_gain=6500,repeat=4, as the wrapper had it)")
    for recorded, task in ((low, action.low), (high, action.high)):
        if recorded is not None and (recorded.shape != task.shape or not np.allclose(recorded, task)):
            raise ValueError(f"{where}: the model acts in [{low}, {high}]; this task's action is the normal "
                             f"force in [{action.low}, {action.high}] N (trained under an action wrapper?)")


class SB3ZipPolicy:
    """A policy saved by plain SB3, rebuilt from data only (module docstring). SB3's ``predict``
    maps its output to the task's action (clipped, or unscaled from a squashed output); a
    recurrent policy's ``state`` is its LSTM state, reset at ``episode_start``.

    :param path: the zip
    :param algo: the algorithm whose policy it is (``SB3_ALGOS``)
    :param data: the zip's ``data``; :param state: ``policy.pth``'s tensors
    :param stats_path: the VecNormalize statistics (``.npz``), or None
    :param action: the action parametrisation it was trained under (``jointgym.agents.actions``),
        or None for a model acting in newtons
    :param obs: the observation it was trained on where not the task's (``obs="normalized"``,
        ``TwoBeam-normalized-v0``): the evaluator shows it that (``env_kwargs``)
    """

    def __init__(self, path: Path, algo: str, data: dict[str, Any], state: dict[str, Any],
                 stats_path: Path | None = None, action: dict[str, Any] | None = None,
                 obs: str | None = None) -> None:
        self.path = path
        self.env_kwargs: dict[str, Any] = {} if obs is None else {"obs": obs}
        self.action = action
        self._hold = ActionHold(int(action.get("repeat", 1))) if action else None
        if action and algo == "RecurrentPPO":
            raise ValueError(f"sb3:{path}: action= is for a feed-forward policy (RecurrentPPO's memory "
                             "would see only the periods it decides)")
        self.algo = algo
        self.data = data
        self.state = state
        self.stats_path = stats_path
        self.settings = policy_settings(data, algo, f"sb3:{path}")
        self.obs_stats: tuple | None = None
        self.policy: Any = None

    def bind(self, env: Any) -> None:
        """Build the policy on the task's spaces and load its weights (``ValueError`` when they do
        not fit); read the VecNormalize statistics for the task's observation."""
        import torch

        torch.set_num_threads(1)  # a small MLP: one thread is fastest
        where = f"sb3:{self.path}"
        require_vector_env(env, where)
        acting = env if self.action is None else SimpleNamespace(  # the spaces behind the action map
            single_observation_space=env.single_observation_space,
            single_action_space=action_map_for(env, self.action).action_space)
        check_spaces(self.data, acting, where)
        observation, action = acting.single_observation_space, acting.single_action_space
        try:
            policy = policy_class(self.algo)(observation, action, lambda _: 0.0, **self.settings)
        except Exception as error:  # noqa: BLE001 - SB3 refusing the recorded settings
            raise ValueError(f"{where}: its policy_kwargs build no {self.algo} policy "
                             f"({type(error).__name__}: {str(error).splitlines()[0][:160]})") from None
        load_into(policy, self.state, f"{where}:policy.pth (as a {self.algo} policy)")
        policy.set_training_mode(False)
        self.policy = policy
        if self.stats_path is not None:
            self.obs_stats = read_obs_stats(self.stats_path, tuple(observation.shape))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The task's action for the (normalised) observations, and the recurrent state."""
        if self.policy is None:
            raise RuntimeError("SB3ZipPolicy.bind(env) must be called before predict")
        normalized = normalize_observation(observation, self.obs_stats)
        if self._hold is None:
            return self.policy.predict(normalized, state, episode_start, deterministic)
        return self._hold(lambda: self.policy.predict(normalized, deterministic=deterministic)[0],
                          episode_start), None

    def wrap_env(self, env: Any) -> Any:
        """The task's env with the training's action map in front (the env itself without one)."""
        if self.action is None:
            return env
        return VectorActionParametrization(env, action_map_for(env, self.action))


def load_sb3_policy(argument: str) -> SB3ZipPolicy:
    """The policy of ``sb3:`` ``argument`` (``SB3_FORM``): the zip read and checked, the policy
    built when bound to a task."""
    path, algo, stats, action, obs = parse_sb3_spec(argument)
    if not path.is_file():
        what = ("a folder; sb3: takes the model.zip itself (a jointgym train run folder is per-step:PATH "
                "or learned:PATH)") if path.is_dir() else "no such file"
        raise ValueError(f"sb3:{path}: {what}")
    if stats is not None and not stats.is_file():
        raise ValueError(f"sb3:{path}: vecnormalize={stats}: no such file")
    data, state = read_sb3_zip(path)
    return SB3ZipPolicy(path, zip_algo(data, algo, f"sb3:{path}"), data, state, stats, action, obs)
