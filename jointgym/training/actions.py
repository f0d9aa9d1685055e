"""Action parametrisations: how a policy's action in [-1, 1] becomes the env's normal force [N].

Each is a pure function of the action and the physical modal state, wrapped over the env's
newtons by :class:`VecActionParametrization` (stable-baselines3 VecEnv) and
:class:`VectorActionParametrization` (Gymnasium vector env, used by the evaluator):

* ``force``: ``N = (a + 1) / 2 * N_max`` (raw newtons, rescaled).
* ``damping-gain``: an equivalent viscous gain ``c = (a + 1) / 2 * c_max`` [N/(m/s)],
  ``N = c r |theta_dot|`` — the paper's law with a state-dependent ``K2``.
* ``residual``: ``N = N_paper * B^a`` with ``N_paper = 6000 r |theta_dot|``: the paper's law
  scaled up or down by a factor in [1/B, B] (``res_base = B``, default 4); a zero action is the
  paper's law.
* ``lqr-residual``: ``N = N_lqr * 4^a`` with ``N_lqr`` the clipped-LQR force
  (:mod:`jointgym.agents.lqr`): a zero action is the clipped-optimal baseline.
* ``lqr-additive``: ``N = N_lqr + a * add_frac * N_top`` with ``N_top = |K| sqrt(2 E) / (mu r)``
  the largest unclipped LQR force at the current stored energy ``E`` (``|K|`` the norm of the gain
  in the energy metric, ``E = x^T P x / 2``): unlike the multiplicative residual it can press
  where clipped-LQR applies no force, and it scales with the amplitude as the dynamics do (the
  problem is homogeneous); a zero action is the clipped-optimal baseline.
* ``stick-fraction``: ``N = (a + 1) / 2 * f_max * N_stick`` with ``N_stick = |M*| / (mu r)`` the
  normal force that stops the slip by the end of the control period (from the free response over
  one period, nominal ``mu``); the policy chooses how much of it to apply.

All are clipped to ``[0, N_max]``.

``reward_scale`` (a wrapper option, not part of the map) multiplies the training reward by a
constant: the env's per-step reward is ~1e-3 E/E_ref, too small for the value function's
default initialisation and learning rate. ``lqr_shaping = w`` (a wrapper option) adds the
potential-based shaping term ``Phi(x_{t+1}) - Phi(x_t)`` with ``Phi(x) = -w x^T X x / (2 E_ref T)``,
``x^T X x`` the LQR cost-to-go (``jointgym.agents.lqr``, about ``2 int E dt`` from ``x`` on) and
``Phi = 0`` at the end of an episode: every episode's return is unchanged (the terms telescope
to ``Phi(x_T) - Phi(x_0) = 0``, the episode starting at rest), so the optimal policy is the same,
but each step's reward now says how much worse than the LQR cost-to-go the step did, which takes
most of the variance (and, with a learned value, the bias) out of the advantages.
Evaluation always scores the unscaled, unshaped J.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import ZOHStepper
from jointgym.dynamics.model import LinearJointSystem
from jointgym.dynamics.paper_values import PAPER_K2

ACTION_KINDS = ("force", "damping-gain", "residual", "stick-fraction", "lqr-residual", "lqr-additive")
#: wrapper options that are not parameters of :class:`ActionMap`
WRAPPER_ONLY = ("kind", "repeat", "reward_scale", "lqr_shaping")


class ActionMap:
    """Map actions in [-1, 1] to normal forces [N] for one parametrisation.

    :param kind: one of :data:`ACTION_KINDS`
    :param system: the linear model (``D2``, ``r``, nominal ``mu``)
    :param N_max: largest normal force [N]
    :param dt: control period [s] (for ``stick-fraction``)
    :param c_max: largest damping gain [N/(m/s)] (``damping-gain``)
    :param f_max: largest fraction of the sticking force (``stick-fraction``)
    :param add_frac: fraction of ``N_top`` a unit action adds (``lqr-additive``)
    :param res_base: largest factor on the paper's law (``residual``), > 1
    """

    def __init__(
        self,
        kind: str,
        system: LinearJointSystem,
        N_max: float,
        dt: float,
        c_max: float = 16000.0,
        f_max: float = 1.0,
        add_frac: float = 0.5,
        res_base: float = 4.0,
    ) -> None:
        if kind not in ACTION_KINDS:
            raise ValueError(f"action must be one of {', '.join(ACTION_KINDS)}, got {kind!r}")
        self.kind = kind
        self.system = system
        self.N_max = check.positive("N_max", N_max)
        self.c_max = check.positive("c_max", c_max)
        self.f_max = check.positive("f_max", f_max)
        self.add_frac = check.positive("add_frac", add_frac)
        if not np.isfinite(res_base) or res_base <= 1.0:
            raise ValueError(f"res_base must be a finite number > 1, got {res_base}")
        self.res_base = float(res_base)
        if kind in ("lqr-residual", "lqr-additive"):
            from jointgym.agents.lqr import lqr_gain

            self._lqr_gain = lqr_gain(system)
            # max of |K x| over x^T P x = 2E is |P^-1/2 K| sqrt(2E)
            self._gain_norm = float(np.sqrt(self._lqr_gain @ np.linalg.solve(system.P, self._lqr_gain)))
        if kind == "stick-fraction":
            stepper = ZOHStepper(system, dt)
            self._rate_row = system.D2 @ stepper.Phi
            self._per_newton = abs(stepper.g_M) * system.mu * system.r

    def to_newtons(self, action: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Normal forces (E,) for actions (E, 1) or (E,) and physical states (E, s)."""
        a = np.clip(np.asarray(action, dtype=float).reshape(len(x), -1)[:, 0], -1.0, 1.0)
        level = 0.5 * (a + 1.0)
        sys = self.system
        if self.kind == "force":
            force = level * self.N_max
        elif self.kind == "damping-gain":
            force = level * self.c_max * sys.r * np.abs(x @ sys.D2)
        elif self.kind == "residual":
            force = PAPER_K2 * sys.r * np.abs(x @ sys.D2) * self.res_base**a
        elif self.kind == "lqr-residual":
            from jointgym.agents.lqr import clipped_normal_force

            force = clipped_normal_force(x, self._lqr_gain, sys) * 4.0**a
        elif self.kind == "lqr-additive":
            from jointgym.agents.lqr import clipped_normal_force

            top = self._gain_norm * np.sqrt(2.0 * sys.linear_energy(x)) / (sys.mu * sys.r)
            force = clipped_normal_force(x, self._lqr_gain, sys) + a * self.add_frac * top
        else:
            force = level * self.f_max * np.abs(x @ self._rate_row) / self._per_newton
        return np.clip(force, 0.0, self.N_max)


def lqr_cost_to_go(system: LinearJointSystem) -> np.ndarray:
    """``X`` with ``x^T X x`` the LQR cost ``int (x^T P x + R M^2) dt`` from ``x`` [J s]."""
    from scipy.linalg import solve_continuous_are

    from jointgym.agents.lqr import DEFAULT_R

    return solve_continuous_are(system.A, system.B[:, None], system.P, np.array([[DEFAULT_R]]))


def shaping_potential(batch: Any, x: np.ndarray, cost_to_go: np.ndarray, weight: float) -> np.ndarray:
    """``Phi = -w x^T X x / (2 E_ref T)`` of a jointgym batch's envs (reward units), shape (E,)."""
    cost = np.einsum("ei,ij,ej->e", x, cost_to_go, x)
    return -weight * cost / (2.0 * batch.core.energy_ref * batch.T)


def map_params(action: dict[str, Any]) -> dict[str, Any]:
    """The :class:`ActionMap` keyword arguments of a config's ``action`` entry."""
    return {k: v for k, v in action.items() if k not in WRAPPER_ONLY}


UNIT_BOX = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


def physical_state(env: Any) -> np.ndarray:
    """The modal state (E, s) of a jointgym vector env or SB3 adapter."""
    base = getattr(env, "unwrapped", env)
    return base.state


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
        super().__init__(venv, action_space=UNIT_BOX)
        self.action_map = action_map
        self.base = base
        self.repeat = check.positive_int("repeat", repeat)
        self.reward_scale = check.positive("reward_scale", reward_scale)
        self.lqr_shaping = check.nonnegative("lqr_shaping", lqr_shaping)
        self._cost_to_go = lqr_cost_to_go(action_map.system) if self.lqr_shaping else None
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
            force = self.action_map.to_newtons(self._actions, physical_state(self.base))
            obs, rewards, dones, infos = self.venv.step(force.astype(np.float32)[:, None])
            total += rewards
            if dones.any():
                break
        if before is not None:  # a finished episode's last state has Phi = 0 (the env is reset)
            total += np.where(dones, 0.0, self.potential()) - before
        return obs, (total * self.reward_scale).astype(np.float32), dones, infos


class VectorActionParametrization(gym.vector.VectorActionWrapper):
    """A Gymnasium vector env whose actions in [-1, 1] are mapped to newtons."""

    def __init__(self, env: gym.vector.VectorEnv, action_map: ActionMap) -> None:
        super().__init__(env)
        self.action_map = action_map
        self.single_action_space = UNIT_BOX
        self.action_space = gym.vector.utils.batch_space(UNIT_BOX, env.num_envs)

    def actions(self, actions: np.ndarray) -> np.ndarray:
        force = self.action_map.to_newtons(actions, physical_state(self.env))
        return force.astype(np.float32)[:, None]


class ActionParametrization(gym.ActionWrapper):
    """Single-env version (rl-baselines3-zoo's ``env_wrapper``): actions in [-1, 1] -> newtons.

    :param kind: one of :data:`ACTION_KINDS`; ``c_max``, ``f_max``, ``add_frac`` as in
        :class:`ActionMap`
    :param reward_scale: constant factor on the reward (training only)
    :param lqr_shaping: weight of the potential-based shaping term (module docstring)
    """

    def __init__(self, env: gym.Env, kind: str = "force", reward_scale: float = 1.0, lqr_shaping: float = 0.0,
                 **params: float) -> None:
        super().__init__(env)
        base = env.unwrapped
        self.action_map = ActionMap(kind, base.system, base.N_max, base.dt, **params)
        self.action_space = UNIT_BOX
        self.reward_scale = check.positive("reward_scale", reward_scale)
        self.lqr_shaping = check.nonnegative("lqr_shaping", lqr_shaping)
        self._cost_to_go = lqr_cost_to_go(base.system) if self.lqr_shaping else None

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
        state = np.asarray(self.env.unwrapped.state, dtype=float).reshape(1, -1)
        return self.action_map.to_newtons(action, state).astype(np.float32)
