"""Training wrappers for the action parametrisations of ``jointgym.agents.actions``:
``VecActionParametrization`` over stable-baselines3's VecEnv (what ``jointgym train`` uses)
and ``ActionParametrization`` over a single env (rl-baselines3-zoo's ``env_wrapper``).

Two options shape the training reward only (evaluation always scores the unscaled, unshaped J):

``reward_scale`` multiplies the training reward by a constant: the env's per-step reward is ~1e-3
E/E_ref, too small for the value function's default initialisation and learning rate. A config
gives it as ``vec_env_wrapper`` ``VecRewardScale`` (``scale``), which rl-baselines3-zoo
applies to its training envs only, so that what its ``enjoy`` prints is the task's reward.

``lqr_shaping = w`` adds the potential-based shaping term ``Phi(x_{t+1}) - Phi(x_t)`` with
``Phi(x) = -w x^T X x / (2 E_ref T)``, ``x^T X x`` the LQR cost-to-go (``jointgym.agents.lqr``,
about ``2 int E dt`` from ``x`` on) and ``Phi = 0`` at the end of an episode: every episode's
return is unchanged (the terms telescope to ``Phi(x_T) - Phi(x_0) = 0``, the episode starting at
rest), so the optimal policy is the same, but each step's reward now says how much worse than the
LQR cost-to-go the step did, which takes most of the variance (and, with a learned value, the
bias) out of the advantages.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from jointgym.agents.actions import ActionMap, action_map_for, map_input, physical_state
from jointgym.agents.lqr import solve_lqr
from jointgym.dynamics import validation as check
from jointgym.dynamics.model import OneJointStructure

#: the dotted name of ``VecRewardScale``, as a zoo config's ``vec_env_wrapper`` gives it
REWARD_SCALE_NAME = "jointgym.training.ppo.action_wrappers.VecRewardScale"


def lqr_cost_to_go(action_map: ActionMap) -> np.ndarray:
    """``X`` with ``x^T X x`` the LQR cost ``int (x^T P x + R M^2) dt`` from ``x`` [J s]: the
    Riccati solution the action map already holds (``lqr-*`` kinds), else solved for its model."""
    return (action_map.lqr or solve_lqr(OneJointStructure(action_map.system))).cost_to_go


def shaping_potential(batch: Any, x: np.ndarray, cost_to_go: np.ndarray, weight: float) -> np.ndarray:
    """``Phi = -w x^T X x / (2 E_ref T)`` of a jointgym batch's envs (reward units), shape (E,)."""
    cost = np.einsum("ei,ij,ej->e", x, cost_to_go, x)
    return -weight * cost / (2.0 * batch.core.energy_ref * batch.T)


class VecActionParametrization(VecEnvWrapper):
    """An SB3 VecEnv whose actions in [-1, 1] are mapped to the wrapped env's newtons.

    With ``repeat > 1`` one agent decision is held for ``repeat`` env steps (the force is still
    recomputed from the state every step) and their rewards are summed; episodes must last a
    multiple of ``repeat`` steps. Rewards are multiplied by ``reward_scale``; ``lqr_shaping > 0``
    adds the potential-based term of the module docstring (``base`` must be the jointgym SB3
    adapter, whose batch holds ``E_ref`` and ``T``).
    """

    def __init__(
        self, venv: VecEnv, action_map: ActionMap, base: Any, repeat: int = 1, reward_scale: float = 1.0,
        lqr_shaping: float = 0.0,
    ) -> None:
        super().__init__(venv, action_space=action_map.action_space)
        self.action_map = action_map
        self.base = base
        self.repeat = check.positive_int("repeat", repeat)
        self.reward_scale = check.positive("reward_scale", reward_scale)
        self.lqr_shaping = check.nonnegative("lqr_shaping", lqr_shaping)
        self._cost_to_go = lqr_cost_to_go(action_map) if self.lqr_shaping else None
        steps = int(getattr(base, "max_episode_steps", repeat))
        if steps % self.repeat:
            raise ValueError(f"repeat must divide the episode's {steps} steps, got {repeat}")
        self._actions: np.ndarray | None = None

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def potential(self) -> np.ndarray:
        """``Phi`` of every env's current state, in reward units (before ``reward_scale``)."""
        x = physical_state(self.base)
        return shaping_potential(self.base.batch, x, self._cost_to_go, self.lqr_shaping)

    def step_wait(self):
        total = np.zeros(self.num_envs, dtype=np.float32)
        before = self.potential() if self.lqr_shaping else None
        for _ in range(self.repeat):
            force = self.action_map.to_newtons(self._actions, map_input(self.base, self.action_map))
            obs, rewards, dones, infos = self.venv.step(force.astype(np.float32).reshape(len(force), -1))
            total += rewards
            if dones.any():
                break
        if before is not None:  # a finished episode's last state has Phi = 0 (the env is reset)
            total += np.where(dones, 0.0, self.potential()) - before
        return obs, (total * self.reward_scale).astype(np.float32), dones, infos


class VecRewardScale(VecEnvWrapper):
    """rl-baselines3-zoo's ``vec_env_wrapper`` for ``reward_scale``: the training reward times
    ``scale``. The zoo's ``enjoy`` and its evaluation do not apply it, so what they print and log
    is the task's own reward, whose episode sum is ``-J``.

    :param scale: constant factor on the reward, > 0
    """

    def __init__(self, venv: VecEnv, scale: float = 1.0) -> None:
        self.scale = check.positive("scale", scale)
        super().__init__(venv)

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, (rewards * self.scale).astype(np.float32), dones, infos


class ActionParametrization(gym.ActionWrapper):
    """Single-env version (rl-baselines3-zoo's ``env_wrapper``): actions in [-1, 1] -> newtons.

    The zoo applies this wrapper in ``enjoy`` too, so it leaves the reward as the task gives it;
    a reward scale for training goes in ``vec_env_wrapper`` (``VecRewardScale``).

    :param kind: one of ``ACTION_KINDS``; ``c_max``, ``f_max``, ``add_frac`` as in
        ``jointgym.agents.actions.ActionMap``
    :param reward_scale: refused unless 1 (a training detail: ``VecRewardScale``)
    :param lqr_shaping: weight of the potential-based shaping term (module docstring)
    """

    def __init__(self, env: gym.Env, kind: str = "force", reward_scale: float = 1.0, lqr_shaping: float = 0.0,
                 **params: float) -> None:
        if reward_scale != 1.0:
            raise ValueError(f"env_wrapper reward_scale={reward_scale!r}: give the training reward's "
                             f"scale as vec_env_wrapper {REWARD_SCALE_NAME} with scale=..., so that "
                             "what rl-zoo3 prints and logs stays the task's reward")
        super().__init__(env)
        self.action_map = action_map_for(env, {"kind": kind, **params})
        self.action_space = self.action_map.action_space
        self.reward_scale = 1.0
        self.lqr_shaping = check.nonnegative("lqr_shaping", lqr_shaping)
        self._cost_to_go = lqr_cost_to_go(self.action_map) if self.lqr_shaping else None

    def _potential(self) -> float:
        base = self.env.unwrapped
        state = np.asarray(base.state, dtype=float).reshape(1, -1)
        return float(shaping_potential(base.batch, state, self._cost_to_go, self.lqr_shaping)[0])

    def step(self, action: Any):
        before = self._potential() if self.lqr_shaping else 0.0
        obs, reward, terminated, truncated, info = super().step(action)
        if self.lqr_shaping:
            reward = reward + (0.0 if terminated or truncated else self._potential()) - before
        return obs, reward * self.reward_scale, terminated, truncated, info

    def action(self, action: np.ndarray) -> np.ndarray:
        state = np.asarray(map_input(self.env, self.action_map), dtype=float).reshape(1, -1)
        return self.action_map.to_newtons(action, state).astype(np.float32).reshape(-1)
