"""Action parametrisations: how a policy's action in [-1, 1] becomes the env's normal force [N].

Each is a pure function of the action and the physical modal state, ``ActionMap``, applied
over the env's newtons by ``VectorActionParametrization`` (Gymnasium vector env, used by the
evaluator); the training wrappers over SB3's VecEnv and the single env are in
``jointgym.training.ppo.action_wrappers``.

* ``force``: ``N = (a + 1) / 2 * N_max`` (raw newtons, rescaled).
* ``damping-gain``: an equivalent viscous gain ``c = (a + 1) / 2 * c_max`` [N/(m/s)],
  ``N = c r |theta_dot|`` — the paper's law with a state-dependent ``K2``.
* ``residual``: ``N = N_paper * B^a`` with ``N_paper = 6000 r |theta_dot|``: the paper's law
  scaled up or down by a factor in [1/B, B] (``res_base = B``, default 4); a zero action is the
  paper's law.
* ``reading-residual``: ``N = K r |theta_dot_read| * B^a`` (``res_gain = K``, default the paper's
  6000 N/(m/s), for instance a K-law tuned on a training set) with ``theta_dot_read`` the task's
  encoder-rate reading in the observation the policy just received (noisy and late where the
  task's readings are): the paper's law as the task can realise it, scaled by a factor in
  [1/B, B]; it reads only the observation, never the plant's state.
* ``reading-gain``: ``N = K r (|theta_dot_read| B^a_0 + g s Sum_i a_i z_i)`` with ``z`` the
  observation's readings (each divided by its scale, of order one), ``s`` the ``theta_dot``
  reading's scale and ``g = lin_gain`` (default 1): the reading residual plus a linear law on the
  current readings chosen by the policy, one entry of the action per reading (the action has
  ``1 + q`` entries for ``q`` readings). Where the linear term is negative the force drops
  toward zero, so the policy can switch the joint free within the period it holds its action; a
  zero action is the K-law on the readings. It reads only the observation.
* ``lqr-residual``: ``N = N_lqr * 4^a`` with ``N_lqr`` the clipped-LQR force
  (``jointgym.agents.lqr``): a zero action is the clipped-optimal baseline.
* ``lqr-additive``: ``N = N_lqr + a * add_frac * N_top`` with ``N_top = |K| sqrt(2 E) / (mu r)``
  the largest unclipped LQR force at the current stored energy ``E`` (``|K|`` the norm of the gain
  in the energy metric, ``E = x^T P x / 2``): unlike the multiplicative residual it can press
  where clipped-LQR applies no force, and it scales with the amplitude as the dynamics do (the
  problem is homogeneous); a zero action is the clipped-optimal baseline.
* ``stick-fraction``: ``N = (a + 1) / 2 * f_max * N_stick`` with ``N_stick = |M*| / (mu r)`` the
  normal force that stops the slip by the end of the control period (from the free response over
  one period, nominal ``mu``); the policy chooses how much of it to apply.

All are clipped to ``[0, N_max]``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from jointgym.agents.base import chain_batch, observed_rate_rows, task_batch
from jointgym.agents.lqr import LQRSolution, clipped_normal_force, solve_lqr
from jointgym.dynamics import libm
from jointgym.dynamics import validation as check
from jointgym.dynamics.fixed_step import ZOHStepper
from jointgym.dynamics.model import LinearJointSystem, OneJointStructure
from jointgym.dynamics.paper_values import PAPER_K2

ACTION_KINDS = ("force", "damping-gain", "residual", "reading-residual", "reading-gain", "stick-fraction",
                "lqr-residual", "lqr-additive")
#: kinds computed from the observation's readings rather than the plant's state
READING_KINDS = ("reading-residual", "reading-gain")
#: wrapper options that are not parameters of ``ActionMap``
WRAPPER_ONLY = ("kind", "repeat", "reward_scale", "lqr_shaping")
#: the options an action entry may give besides ``kind`` (numbers; ``repeat`` a whole number >= 1)
ACTION_OPTIONS = ("c_max", "f_max", "add_frac", "res_base", "res_gain", "lin_gain", "repeat", "reward_scale",
                  "lqr_shaping")


class ActionMap:
    """Map actions in [-1, 1] to normal forces [N] for one parametrisation.

    :param kind: one of ``ACTION_KINDS``
    :param system: the linear model (``D2``, ``r``)
    :param N_max: largest normal force [N]
    :param dt: control period [s] (for ``stick-fraction``)
    :param c_max: largest damping gain [N/(m/s)] (``damping-gain``)
    :param f_max: largest fraction of the sticking force (``stick-fraction``)
    :param add_frac: fraction of ``N_top`` a unit action adds (``lqr-additive``)
    :param res_base: largest factor on the paper's law (``residual``, ``reading-residual``), > 1
    :param res_gain: the base law's gain ``K2`` [N/(m/s)] (``reading-residual``, ``reading-gain``), > 0
    :param lin_gain: the linear term's weight ``g`` (``reading-gain``), > 0
    :param theta_dot_row: ``theta_dot = obs @ theta_dot_row`` [rad/s] (``reading-residual``)
    :param mu: the nominal friction coefficient (default ``system.mu``; a task's is its
        ``nominal_mu``, the middle of its ``mu_range``)
    (the parameters' defaults are those of ``check_params``)
    """

    def __init__(
        self,
        kind: str,
        system: LinearJointSystem,
        N_max: float,
        dt: float,
        theta_dot_row: np.ndarray | None = None,
        mu: float | None = None,
        **params: float,
    ) -> None:
        if kind not in ACTION_KINDS:
            raise ValueError(f"action must be one of {', '.join(ACTION_KINDS)}, got {kind!r}")
        self.kind = kind
        self.system = system
        self.mu = float(system.mu if mu is None else mu)
        self.N_max = check.positive("N_max", N_max)
        (self.c_max, self.f_max, self.add_frac, self.res_base, self.res_gain,
         self.lin_gain) = self.check_params(**params)
        #: the LQR of the ``lqr-*`` kinds (None for the others)
        self.lqr: LQRSolution | None = None
        if kind in ("lqr-residual", "lqr-additive"):
            self.lqr = solve_lqr(OneJointStructure(system))
            gain = self.lqr.gain[0]
            # max of |K x| over x^T P x = 2E is |P^-1/2 K| sqrt(2E)
            self._gain_norm = float(np.sqrt(gain @ np.linalg.solve(system.P, gain)))
        self.theta_dot_row = None if theta_dot_row is None else np.asarray(theta_dot_row, dtype=float)
        if kind in READING_KINDS and self.theta_dot_row is None:
            raise ValueError(f"action {kind!r} needs the observation's theta_dot reading (theta_dot_row)")
        if self.theta_dot_row is not None:
            self._rate_scale = float(np.abs(self.theta_dot_row).max())  # the theta_dot reading's scale
        if kind == "stick-fraction":
            stepper = ZOHStepper(system, dt)
            self._rate_row = system.D2 @ stepper.Phi
            self._per_newton = abs(stepper.g_M) * self.mu * system.r

    @staticmethod
    def check_params(
        c_max: float = 16000.0, f_max: float = 1.0, add_frac: float = 0.5, res_base: float = 4.0,
        res_gain: float = PAPER_K2, lin_gain: float = 1.0,
    ) -> tuple[float, float, float, float, float, float]:
        """The map's parameters (these defaults) checked: ``ValueError`` naming the first bad one;
        returns ``(c_max, f_max, add_frac, res_base, res_gain, lin_gain)``."""
        c_max, f_max, add_frac = (check.positive(name, value) for name, value in
                                  (("c_max", c_max), ("f_max", f_max), ("add_frac", add_frac)))
        if check.finite("res_base", res_base, "a finite number > 1") <= 1.0:
            raise ValueError(f"res_base must be a finite number > 1, got {res_base}")
        return (c_max, f_max, add_frac, float(res_base), check.positive("res_gain", res_gain),
                check.positive("lin_gain", lin_gain))

    @property
    def lever(self) -> float:
        """The joints' radius ``r`` [m] (the moment per unit of friction force)."""
        params = getattr(self.system, "params", None)
        return float(params.r if params is not None else self.system.r)

    @property
    def joints(self) -> int:
        """Active joints the map commands: the rows of a several-joint ``theta_dot_row``, else 1."""
        return 1 if self.theta_dot_row is None or self.theta_dot_row.ndim == 1 else len(self.theta_dot_row)

    @property
    def action_size(self) -> int:
        """Entries of the action: ``1 + q`` for ``reading-gain`` on ``q`` readings, one per active
        joint for ``reading-residual``, else 1."""
        if self.kind == "reading-gain":
            return 1 + len(self.theta_dot_row)
        return self.joints

    @property
    def action_space(self) -> gym.spaces.Box:
        """The policy's action space, ``[-1, 1]^action_size``."""
        return unit_box(self.action_size)

    @property
    def reads_observation(self) -> bool:
        """True when ``to_newtons`` takes the observation, not the physical state."""
        return self.kind in READING_KINDS

    def to_newtons(self, action: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Normal forces (E,) for actions (E, 1) or (E,) and physical states (E, s), or for a
        ``READING_KINDS`` kind the observations (E, q) the policy acted on; on several joints
        (``reading-residual``) the forces (E, joints) of actions (E, joints)."""
        actions = np.clip(np.asarray(action, dtype=float).reshape(len(x), -1), -1.0, 1.0)
        if self.joints > 1:  # N_j = K r |theta_dot_j| B^a_j, joint j's own rate reading
            theta_dot = np.asarray(x, dtype=float) @ self.theta_dot_row.T
            scale = libm.power(self.res_base, actions)
            force = self.res_gain * self.lever * np.abs(theta_dot) * scale
            return np.clip(force, 0.0, self.N_max)
        a = actions[:, 0]
        level = 0.5 * (a + 1.0)
        sys = self.system
        if self.kind == "force":
            force = level * self.N_max
        elif self.kind == "damping-gain":
            force = level * self.c_max * sys.r * np.abs(x @ sys.D2)
        elif self.kind == "residual":
            force = PAPER_K2 * sys.r * np.abs(x @ sys.D2) * libm.power(self.res_base, a)
        elif self.kind == "reading-residual":
            theta_dot = np.asarray(x, dtype=float) @ self.theta_dot_row
            force = self.res_gain * sys.r * np.abs(theta_dot) * libm.power(self.res_base, a)
        elif self.kind == "reading-gain":
            readings = np.asarray(x, dtype=float)
            theta_dot = readings @ self.theta_dot_row
            linear = np.einsum("ei,ei->e", actions[:, 1:], readings) * self.lin_gain * self._rate_scale
            force = self.res_gain * sys.r * (np.abs(theta_dot) * libm.power(self.res_base, a) + linear)
        elif self.kind in ("lqr-residual", "lqr-additive"):
            clipped = clipped_normal_force(x, self.lqr.gain, sys.D2[None], self.mu * sys.r)[:, 0]
            if self.kind == "lqr-residual":
                force = clipped * libm.power(4.0, a)
            else:
                top = self._gain_norm * np.sqrt(2.0 * sys.linear_energy(x)) / (self.mu * sys.r)
                force = clipped + a * self.add_frac * top
        else:
            force = level * self.f_max * np.abs(x @ self._rate_row) / self._per_newton
        return np.clip(force, 0.0, self.N_max)


def map_params(action: dict[str, Any]) -> dict[str, Any]:
    """The ``ActionMap`` keyword arguments of a config's ``action`` entry."""
    return {k: v for k, v in action.items() if k not in WRAPPER_ONLY}


def unit_box(size: int = 1) -> gym.spaces.Box:
    """``[-1, 1]^size``, a policy's action space."""
    return gym.spaces.Box(-1.0, 1.0, (size,), np.float32)


def physical_state(env: Any) -> np.ndarray:
    """The modal state (E, s) of a jointgym vector env or SB3 adapter."""
    base = getattr(env, "unwrapped", env)
    return base.state


def theta_dot_row(env: Any) -> np.ndarray:
    """``r`` with ``theta_dot = obs @ r`` on a task whose observation holds the joint's rate
    reading (``theta_dot``; the SDOF joint's ``x_dot``), its scale undone, or is the plant's state
    (``obs="full"``: ``theta_dot = D2 x``);
    on several joints the rows (joints, q) of every active joint's rate; ``ValueError`` on a task
    without it."""
    rows = observed_rate_rows(env, "a reading action")[0]
    return rows if chain_batch(env) is not None else rows[0]


#: the action kinds of the several-joint tasks (one entry per active joint)
SEVERAL_JOINT_KINDS = ("reading-residual",)


def action_map_for(env: Any, action: dict[str, Any]) -> ActionMap:
    """The ``ActionMap`` of a config's or policy's ``action`` entry on ``env``."""
    if chain_batch(env) is not None and action["kind"] not in SEVERAL_JOINT_KINDS:
        raise ValueError(f"action {action['kind']!r} commands one joint; on several joints the action is "
                         f"{' or '.join(SEVERAL_JOINT_KINDS)} (one entry per active joint)")
    base = getattr(env, "unwrapped", env)
    extra = {"theta_dot_row": theta_dot_row(base)} if action["kind"] in READING_KINDS else {}
    return ActionMap(action["kind"], base.system, base.N_max, base.dt, mu=task_batch(env).config.nominal_mu,
                     **map_params(action), **extra)


def map_input(env: Any, action_map: ActionMap) -> np.ndarray:
    """What ``action_map`` reads on ``env``: the observation the policy last received, or the
    modal state."""
    if action_map.reads_observation:
        return getattr(env, "unwrapped", env).batch.current_observation()
    return physical_state(env)


class VectorActionParametrization(gym.vector.VectorActionWrapper):
    """A Gymnasium vector env whose actions in [-1, 1] are mapped to newtons."""

    def __init__(self, env: gym.vector.VectorEnv, action_map: ActionMap) -> None:
        super().__init__(env)
        self.action_map = action_map
        self.single_action_space = action_map.action_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)

    def actions(self, actions: np.ndarray) -> np.ndarray:
        force = self.action_map.to_newtons(actions, map_input(self.env, self.action_map))
        return force.astype(np.float32).reshape(len(force), -1)
