"""The policy interface and the base of the classical state-feedback laws."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np


def require_vector_env(env: Any, what: str) -> None:
    """``ValueError`` unless ``env`` is a vector environment, which ``what`` binds to."""
    if not hasattr(env, "single_observation_space"):
        raise ValueError(f"{what} binds to a vector environment: gymnasium.make_vec(id, num_envs=n, "
                         "vectorization_mode='vector_entry_point') (n = 1 for one episode), stepped "
                         "through the policy's wrap_env(env) where it has one; got "
                         f"{type(env).__name__}")


class Policy(Protocol):
    """What the evaluator needs of a policy.

    ``env_kwargs`` are the environment settings the policy needs (its observation layout, or the
    passive plant); ``bind`` hands it the environment it will act in, before the first ``predict``.
    """

    env_kwargs: dict[str, Any]

    def bind(self, env: Any) -> None: ...

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


def as_action(force: np.ndarray, single: bool) -> np.ndarray:
    """Normal forces [N] as the action, float32: one joint's (n,) as (n, 1), several joints'
    (n, joints) as they are; the first row for a single observation."""
    action = np.asarray(force).astype(np.float32)
    if action.ndim == 1:
        action = action[:, None]
    return action[0] if single else action


def observed_rate_rows(env: Any, needs: str) -> tuple[np.ndarray, tuple[str, ...]]:
    """``C`` (active joints, q) with ``theta_dot_j = C_j . y`` [rad/s] for an observation ``y`` of
    ``env`` (its state over its scales, ``obs="full"``, or its readings with each active joint's
    rate reading), and the names of the observation's entries; ``ValueError`` saying what
    ``needs`` it otherwise."""
    batch = task_batch(env)
    model, mode = batch.structure, batch.obs_mode
    if mode == "full":  # the observation is the plant's state over its scales: x = obs * obs_scale
        scale = np.asarray(batch.obs_scale, dtype=float)
        return model.D2[model.active] * scale, tuple(f"x[{i}]" for i in range(len(scale)))
    if mode != "sensors":
        raise ValueError(f"{needs} reads theta_dot from the state (obs='full') or the readings "
                         f"(obs='sensors'), not obs={mode!r}")
    names, scale = tuple(batch.readings.names), batch.readings.scale
    rows = np.zeros((len(model.active), len(names)))
    for j, (_, rate) in enumerate(batch.encoder_names):
        if rate not in names:
            raise ValueError(f"{needs} needs the {rate} reading; the task reads {', '.join(names)}")
        rows[j, names.index(rate)] = scale[names.index(rate)]
    return rows, names


def task_batch(env: Any) -> Any:
    """The batch behind ``env`` (single, vector, wrapped, or the difference reward's shadow view):
    its ``structure``, ``encoder_names``, settings, scales and readings."""
    batch = getattr(getattr(env, "unwrapped", env), "batch", None)
    if batch is None:
        raise ValueError(f"a jointgym environment is expected, got {type(env).__name__}")
    return batch


def chain_batch(env: Any) -> Any:
    """The batch of a several-joint environment (``task_batch``), None for one joint."""
    from jointgym.dynamics.structure import StructureModel

    batch = getattr(getattr(env, "unwrapped", env), "batch", None)
    return batch if isinstance(getattr(batch, "structure", None), StructureModel) else None


class ForcePolicy:
    """The base of the classical laws: ``predict`` returns ``forces`` of the observations
    (n_envs, n_obs), clipped to ``[0, N_max]`` as the environment would, and no recurrent state."""

    env_kwargs: dict[str, Any] = {}
    N_max = np.inf

    def forces(self, observation: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Normal forces [N], shape (n_envs, active joints) float32, and no recurrent state."""
        force = np.clip(self.forces(np.atleast_2d(observation)), 0.0, self.N_max)
        return as_action(force, np.ndim(observation) == 1), None


class StateFeedbackPolicy(ForcePolicy):
    """A law ``N_j = f_j(x)`` of every active joint ``j`` on the modal state. Subclasses implement
    ``normal_force``, (n, s) -> (n, active joints).

    On a task that observes the state (``obs="full"``) it reads ``x = obs * obs_scale``. On any
    other task it is an **oracle**: after ``bind``, ``oracle`` is True and it reads the plant's
    true state (and acts on the plant's model) through the environment — not realisable, and every
    report marks it so. It knows the structure (``model``: ``active``, ``D1``, ``D2``,
    ``matrices``, ``params.r``), the nominal ``mu`` of each active joint and ``N_max``; the
    commanded forces are clipped to ``[0, N_max]`` as the environment would. ``reads_physical``:
    the evaluator shows it the plant's full state where a learner would see the normalized view
    (``obs="normalized"``).
    """

    reads_physical = True

    def __init__(self) -> None:
        self.model: Any = None  # the task's structure (``task_batch(env).structure``)
        self.mu = np.zeros(0)  # the nominal mu at each active joint
        self.obs_scale: np.ndarray | None = None
        self.N_max = np.inf
        self.oracle = False
        self._true_state: Callable[[], np.ndarray] | None = None

    def bind(self, env: Any) -> None:
        batch = task_batch(env)
        mode = batch.obs_mode
        if mode == "normalized":
            raise ValueError(f"{type(self).__name__} reads the state: obs must be 'full' or 'sensors'")
        self.model = batch.structure
        self.obs_scale, self.N_max = np.asarray(batch.obs_scale, dtype=float), float(batch.N_max)
        self.mu = np.full(len(self.model.active), batch.config.nominal_mu)
        self.oracle = mode != "full"
        self._true_state = (lambda: batch.core.x.copy()) if self.oracle else None
        self.on_bind()

    def on_bind(self) -> None:
        """Hook for laws that precompute from the model."""

    def state_from_obs(self, observation: np.ndarray) -> np.ndarray:
        if self.obs_scale is None:
            raise RuntimeError(f"{type(self).__name__}.bind(env) must be called before predict")
        if self._true_state is not None:  # the oracle channel: the plant's true state, not the observation
            return self._true_state()
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        if observation.shape[-1] != self.obs_scale.shape[0]:
            raise ValueError(
                f"{type(self).__name__}: observation has {observation.shape[-1]} entries, the "
                f"environment's full state has {self.obs_scale.shape[0]}"
            )
        return observation * self.obs_scale

    def joint_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``theta`` [rad] and ``theta_dot`` [rad/s] of every active joint, (n, active joints) each."""
        model = self.model
        return x @ model.D1[model.active].T, x @ model.D2[model.active].T

    def normal_force(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def forces(self, observation: np.ndarray) -> np.ndarray:
        return self.normal_force(self.state_from_obs(observation))


class JointReadingPolicy(ForcePolicy):
    """A collocated law ``N_j = f(theta_j, theta_dot_j)`` at every active joint ``j`` on its
    encoder's readings: from the state on a full-state task (``theta = D1 x``), else from the
    task's ``theta`` and ``theta_dot`` readings of the joint (``theta:j``, ``theta_dot:j`` on several
    joints; ``x`` and ``x_dot`` on the SDOF joint), noisy and late where the task's are. A task
    without those readings is refused. With ``obs="normalized"`` (the full state seen at unit
    energy, which hides the amplitude a collocated law needs) it reads ``theta`` and ``theta_dot``
    of the plant's state through the environment: the same encoder readings a full-state task
    gives. Subclasses implement ``normal_force``.
    """

    reads_physical = True

    def __init__(self) -> None:
        self.r = 1.0
        self.N_max = np.inf
        self._joints: tuple[np.ndarray, np.ndarray] | None = None  # (n_obs or s, active joints) each
        self._batch: Any = None  # the batch whose state it reads (obs="normalized"), else None

    def bind(self, env: Any) -> None:
        batch = task_batch(env)
        model, mode = batch.structure, batch.obs_mode
        n_active = len(model.active)
        self._batch = batch if mode == "normalized" else None
        if mode in ("full", "normalized"):
            scale = 1.0 if mode == "normalized" else np.asarray(batch.obs_scale, dtype=float)
            theta = (model.D1[model.active] * scale).T
            rate = (model.D2[model.active] * scale).T
        else:
            names, scale = batch.readings.names, batch.readings.scale
            theta, rate = np.zeros((len(names), n_active)), np.zeros((len(names), n_active))
            missing = [name for wanted in batch.encoder_names for name in wanted if name not in names]
            if missing:
                encoders = " and ".join(name for pair in batch.encoder_names for name in pair)
                raise ValueError(f"{type(self).__name__} reads {encoders}; {', '.join(missing)} missing from "
                                 f"the task's observation ({', '.join(names)})")
            for col, wanted in enumerate(batch.encoder_names):
                for rows, name in zip((theta, rate), wanted, strict=True):
                    rows[names.index(name), col] = scale[names.index(name)]
        self.r, self.N_max, self._joints = float(model.params.r), float(batch.N_max), (theta, rate)

    def joint_readings(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``theta`` [rad] and ``theta_dot`` [rad/s] of each environment from its observation,
        (n, active joints) each."""
        if self._joints is None:
            raise RuntimeError(f"{type(self).__name__}.bind(env) must be called before predict")
        if self._batch is not None:
            observation = self._batch.core.x
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        if observation.shape[-1] != len(self._joints[0]):
            raise ValueError(f"{type(self).__name__}: observation has {observation.shape[-1]} entries, "
                             f"the environment it was bound to gives {len(self._joints[0])}")
        return observation @ self._joints[0], observation @ self._joints[1]

    def normal_force(self, theta: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def forces(self, observation: np.ndarray) -> np.ndarray:
        return self.normal_force(*self.joint_readings(observation))


def restart_rows(state: dict[str, np.ndarray] | None, n: int, episode_start: np.ndarray | None,
                 initial: Callable[[int], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """A recurrent policy's state of ``n`` rows (a dict of arrays, one row per environment):
    ``initial(n)`` when ``state`` is None, else a copy whose rows with ``episode_start`` start
    afresh (as SB3's ``predict(obs, state, episode_start)`` asks)."""
    if state is None:
        return initial(n)
    state = {key: value.copy() for key, value in state.items()}
    if episode_start is not None and np.any(episode_start):
        fresh = initial(n)
        for key in state:
            state[key][episode_start] = fresh[key][episode_start]
    return state
