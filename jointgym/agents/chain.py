"""State-feedback controllers of the several-joint tasks: the paper's law at each active joint
from its own joint's true state, and the clipped-optimal LQR on the full state (centralised). Both
read the modal state of ``jointgym/BeamChain-v0`` (``obs="full"``: ``x = obs * obs_scale``; an
oracle on a task with readings) and return one normal force per active joint, as the
environment's action. The laws that read each joint's own encoder, and the constant force, are
the one-joint ones (``jointgym.agents.laws``), which act at every active joint."""

from __future__ import annotations

from typing import Any

import numpy as np

from jointgym.agents.lqr import DEFAULT_R, R_MAX, R_MIN, solve_care
from jointgym.dynamics import validation as check
from jointgym.dynamics.chain import ChainModel
from jointgym.dynamics.joints import ActiveLaw
from jointgym.dynamics.paper_values import PAPER_ACTIVE_LAW


class ChainStatePolicy:
    """The base of the chain laws: bound to a chain environment with the modal state observed,
    ``predict`` maps observations (n_envs, 2 m) or (2 m,) to forces (n_envs, nA) or (nA,)
    float32 in ``[0, N_max]``. Subclasses implement ``normal_forces`` on the states."""

    env_kwargs: dict[str, Any] = {}

    def __init__(self) -> None:
        self.oracle = False
        self._batch: Any = None
        self.model: ChainModel | None = None
        self.obs_scale: np.ndarray | None = None
        self.mu = np.zeros(0)
        self.N_max = np.inf

    def bind(self, env: Any) -> None:
        """Take the model, the observation scales, ``N_max`` and the nominal ``mu`` of ``env`` (a
        chain environment, single or vector). With ``obs="sensors"`` the law is an **oracle**
        (``oracle`` True): it reads the plant's true state through the environment, which no
        realisable controller can."""
        batch = env.unwrapped.batch if hasattr(env, "unwrapped") else env.batch
        self.oracle = batch.obs_mode != "full"
        self._batch = batch if self.oracle else None
        self.model = batch.model
        self.obs_scale = np.asarray(batch.obs_scale, dtype=float)
        self.N_max = float(batch.N_max)
        self.mu = np.full(len(self.model.active), batch.config.nominal_mu)
        self.on_bind()

    def on_bind(self) -> None:
        """Hook for laws that precompute from the model."""

    def normal_forces(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if self.obs_scale is None:
            raise RuntimeError(f"{type(self).__name__}.bind(env) must be called before predict")
        single = np.ndim(observation) == 1
        if self.oracle:  # the oracle channel: the plant's true state, not the observation
            x = self._batch.core.x.copy()
        else:
            x = np.atleast_2d(np.asarray(observation, dtype=float)) * self.obs_scale
        force = np.clip(self.normal_forces(x), 0.0, self.N_max).astype(np.float32)
        return (force[0] if single else force), None


class ChainLawPolicy(ChainStatePolicy):
    """The paper's law, Eq. 3, at every active joint from its own joint's slip:
    ``N_j = K0 + K1 r |theta_j| + K2 r |theta_dot_j|`` (decentralised and collocated).

    :param law: the gains (default the paper's Fig. 11 law, ``K2 = 6000 N/(m/s)``)
    """

    def __init__(self, law: ActiveLaw = PAPER_ACTIVE_LAW) -> None:
        super().__init__()
        if not isinstance(law, ActiveLaw):
            raise ValueError(f"law must be an ActiveLaw, got {type(law).__name__}")
        self.law = law

    def normal_forces(self, x: np.ndarray) -> np.ndarray:
        model = self.model
        theta = x @ model.D1[model.active].T
        theta_dot = x @ model.D2[model.active].T
        return self.law.normal_force(theta, theta_dot, model.params.r)


class ChainClippedLQR(ChainStatePolicy):
    """Clipped-optimal control on the full state (centralised): ``M_d = -K x`` from the LQR of
    ``x' = A x + B_a M`` (``B_a`` the active joints' inputs, the passive joints' linear stiffness in
    ``A``, their friction left out) with cost ``int (x^T P x + R |M|^2) dt``; joint ``j`` presses
    ``N_j = |M_d,j| / (mu r)`` where that moment dissipates (``M_d,j theta_dot_j > 0``), else 0.

    :param R: weight on the squared moments, in ``[R_MIN, R_MAX]`` (default the one-joint
        default of ``jointgym.agents.lqr``, not tuned for the chain)
    """

    def __init__(self, R: float = DEFAULT_R) -> None:
        super().__init__()
        self.R = check.positive("R", R, R_MIN, R_MAX)
        self.gain: np.ndarray | None = None

    def on_bind(self) -> None:
        model = self.model
        if len(model.locked):
            raise ValueError("ChainClippedLQR: the design model has no locked joints (their constraint "
                             "leaves uncontrollable zero modes); use passive or free joints")
        A, B, P = model.matrices
        B_a = B[:, model.active]
        try:
            X = solve_care(A, B_a, P, self.R * np.eye(B_a.shape[1]))
        except (ValueError, np.linalg.LinAlgError):
            raise ValueError(f"R = {self.R:g}: the chain LQR's Riccati equation has no solution the solver "
                             f"can find") from None
        self.gain = B_a.T @ X / self.R

    def normal_forces(self, x: np.ndarray) -> np.ndarray:
        model = self.model
        desired = -(x @ self.gain.T)
        theta_dot = x @ model.D2[model.active].T
        dissipates = desired * theta_dot > 0.0
        return np.where(dissipates, np.abs(desired) / (self.mu * model.params.r), 0.0)
