"""A teacher at training time only: DAgger (Ross et al. 2011) from a controller that may read what
the deployed policy never does, before PPO learns on its own.

``jointgym train`` runs it when the config's ``callback`` names ``TeacherCallback``: before the
first rollout, for ``iterations`` rounds, the environments run one episode each, driven by the
teacher in the first round and by the policy being trained (its mean action) after it; at every
control period the teacher is asked for the force it would command on the readings so far
(its memory, an observer's command queue included, follows the force that was applied), and
the policy's mean action is then fitted to all the rounds' data by Adam on

    loss = mean_i mean_k (N_k(a(o_i)) - N_k^teacher)^2 / s_i,
    s_i = mean_k ((N_k^teacher)^2 + (K r theta_dot_k)^2)                                   [-]

with ``o_i`` the observation of decision ``i`` (what the policy acts on), ``N_k(a)`` the force of
the action map (``jointgym.agents.actions``) on period ``k`` of the ``repeat`` periods the action
is held (the map reads that period's readings), and ``s_i`` the decision's scale, so that a
decision late in a decaying episode counts as much as an early one (the closed loop is
homogeneous: the best force at twice the amplitude is twice the force). Only the actor is
fitted; the critic and the action's standard deviation are left to PPO.

The teacher is any policy spec of ``jointgym evaluate`` (``cma-es``: the task's shipped CMA-ES
gain policy, whose observer reads the nominal model; ``clipped-lqr``: the full-state oracle); the
deployed policy is the network alone, so it never reads the teacher's inputs. A teacher that keeps
the commands it sent (a Kalman observer's queue) is told the force applied when the policy drove
(its ``commanded(state, force)``).

The learner that starts from the taught actor meets a critic that has learned nothing:
``critic_warmup`` holds the actor fixed for that many decisions after the rounds while the critic
(and SAC's entropy coefficient) learn the taught policy's returns (the updates at those decisions
move the critic only; a run resumed within its warm-up goes on with the actor free).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from jointgym.agents.actions import ActionMap, map_input
from jointgym.dynamics import validation as check

#: the config's dotted name of the callback (``callback`` key)
TEACHER_NAME = "jointgym.training.ppo.teacher.TeacherCallback"
#: the action kinds a teacher can fit (their forces are written in torch below)
TEACHER_KINDS = ("reading-gain", "reading-residual")
#: the callback's options and their defaults
TEACHER_DEFAULTS: dict[str, Any] = {"policy": "cma-es", "iterations": 6, "epochs": 20,
                                    "learning_rate": 1e-3, "batch_size": 4096,
                                    "critic_warmup": 0, "epoch_decisions": 0}
#: the most DAgger rounds and fitting epochs a config may ask for
MAX_ITERATIONS = 100
MAX_EPOCHS = 1000
#: the most decisions a config may hold the actor for its critic's warm-up, or draw in a fit's epoch
MAX_DECISIONS = 10**9


def as_recorded(entry: Any) -> Any:
    """A run's recorded config entry with a bare teacher ``learned`` read as it meant when the run
    was recorded, the CMA-ES gain (``cma-es``); anything else as it is (``--resume`` reads these)."""
    callbacks = entry.get("callback") if isinstance(entry, dict) else None
    if not isinstance(callbacks, list):
        return entry

    def read(name: Any, options: Any) -> Any:
        if name == TEACHER_NAME and isinstance(options, dict) and options.get("policy") == "learned":
            return {**options, "policy": "cma-es"}
        return options

    return {**entry, "callback": [{name: read(name, options) for name, options in item.items()}
                                  if isinstance(item, dict) else item for item in callbacks]}


def check_teacher_options(options: dict[str, Any]) -> dict[str, Any]:
    """The callback's options with their defaults, each checked (``ValueError`` naming it)."""
    unknown = set(options) - set(TEACHER_DEFAULTS)
    if unknown:
        raise ValueError(f"teacher option {sorted(unknown)[0]!r} is unknown; allowed: "
                         f"{', '.join(TEACHER_DEFAULTS)}")
    merged = {**TEACHER_DEFAULTS, **options}
    if not isinstance(merged["policy"], str) or not merged["policy"].strip():
        raise ValueError(f"teacher option 'policy' must be a policy spec such as 'cma-es', "
                         f"got {merged['policy']!r}")
    if merged["policy"].strip() == "learned":
        raise ValueError("teacher option 'policy': a bare 'learned' is the task's chosen learned policy, "
                         "which may be a per-step network of this very recipe; name the teacher: "
                         "cma-es (the CMA-ES gain), ppo, per-step, a law or learned:PATH")
    for name, most in (("iterations", MAX_ITERATIONS), ("epochs", MAX_EPOCHS)):
        value = check.positive_int(name, merged[name])
        if value > most:
            raise ValueError(f"teacher option {name!r} must be a whole number in 1..{most}, got {value}")
        merged[name] = value
    merged["learning_rate"] = check.positive("learning_rate", merged["learning_rate"])
    merged["batch_size"] = check.positive_int("batch_size", merged["batch_size"])
    for name in ("critic_warmup", "epoch_decisions"):
        value = merged[name]
        if value != 0 or isinstance(value, bool):
            try:
                merged[name] = check.positive_int(name, value, MAX_DECISIONS)
            except ValueError:
                raise ValueError(f"teacher option {name!r} must be a whole number of decisions in "
                                 f"0..{MAX_DECISIONS}, got {value!r}") from None
    return merged


def torch_newtons(action_map: ActionMap, actions: Any, readings: Any) -> Any:
    """``ActionMap.to_newtons`` in torch, differentiable in ``actions``: forces (n, k) [N] of
    actions (n, a) held over ``k`` periods whose readings are (n, k, q); on several joints
    (n, k, joints)."""
    import torch

    if action_map.kind not in TEACHER_KINDS:
        raise ValueError(f"a teacher fits the actions {', '.join(TEACHER_KINDS)}, not {action_map.kind!r}")
    a = torch.clamp(actions, -1.0, 1.0)
    row = torch.as_tensor(action_map.theta_dot_row, dtype=readings.dtype)
    gain = action_map.res_gain * action_map.lever
    if action_map.joints > 1:  # (n, k, joints): joint j's own rate, its own entry of the action
        force = torch.abs(readings @ row.T) * action_map.res_base ** a[:, None, :]
        return torch.clamp(gain * force, 0.0, float(action_map.N_max))
    theta_dot = readings @ row
    force = torch.abs(theta_dot) * action_map.res_base ** a[:, :1]
    if action_map.kind == "reading-gain":
        scale = action_map.lin_gain * float(np.abs(action_map.theta_dot_row).max())
        force = force + scale * torch.einsum("na,nka->nk", a[:, 1:], readings)
    return torch.clamp(gain * force, 0.0, float(action_map.N_max))


def mean_action(policy: Any, obs: Any) -> Any:
    """The policy's deterministic action on ``obs``, differentiable: PPO's Gaussian mean, or SAC's
    squashed mean ``tanh(mu)`` (SB3's actor)."""
    if hasattr(policy, "get_distribution"):
        return policy.get_distribution(obs).distribution.mean
    return policy.actor(obs, deterministic=True)


def actor_parameters(policy: Any) -> list[Any]:
    """The actor's parameters: SAC's ``actor``; of PPO's ``ActorCriticPolicy`` the policy branch,
    the action head and the log standard deviation (the value branch and head are the critic's)."""
    import torch

    actor = getattr(policy, "actor", None)
    if actor is not None:
        return list(actor.parameters())
    modules = (policy.mlp_extractor.policy_net, policy.action_net, policy.pi_features_extractor)
    own = [p for module in modules for p in module.parameters()]
    log_std = getattr(policy, "log_std", None)
    return own + ([log_std] if isinstance(log_std, torch.nn.Parameter) else [])


def find_parametrization(venv: Any) -> Any:
    """The ``VecActionParametrization`` in an SB3 wrapper stack (``ValueError`` without one)."""
    from jointgym.training.ppo.action_wrappers import VecActionParametrization

    layer = venv
    while layer is not None:
        if isinstance(layer, VecActionParametrization):
            return layer
        layer = getattr(layer, "venv", None)
    raise ValueError("the teacher runs under jointgym train, whose environments map the policy's "
                     "actions to forces (VecActionParametrization)")


class TeacherCallback(BaseCallback):
    """DAgger from a teacher before the learner's first rollout (module docstring); PPO's or
    SAC's actor.

    :param task: the environment id, whose shipped policies ``cma-es`` and ``ppo`` name
        (default: the id the environments were made with)
    :param validate: called after each round, returns the policy's validation J (logged)
    :param options: ``TEACHER_DEFAULTS``' keys: ``policy``, the teacher's policy spec
        (``cma-es``: the task's shipped CMA-ES gain policy); ``iterations``, DAgger rounds (the first
        driven by the teacher), one episode per env each; ``epochs``, passes over the data
        gathered so far after each round; ``learning_rate``, Adam's step size for the fit;
        ``batch_size``, decisions per gradient step; ``critic_warmup``, decisions after the
        rounds during which the actor is held while the critic learns (0: none);
        ``epoch_decisions``, the most decisions an epoch draws at random from the rounds' data,
        so that a round's fit costs the same however many rounds came before (0: all of them)
    """

    def __init__(self, task: str | None = None, validate: Callable[[], float] | None = None,
                 **options: Any) -> None:
        super().__init__()
        self.options = check_teacher_options(options)
        self.task = task
        self.validate = validate
        #: per round: the fit's final loss and the validation J after it
        self.history: list[dict[str, float]] = []
        self._param: Any = None
        self._teacher: Any = None
        self._frozen_until: int | None = None

    def prepare(self, venv: Any) -> None:
        """Find the action map in ``venv``'s stack and bind the teacher to its environments
        (``ValueError`` if either cannot be done): before anything is written."""
        from jointgym.agents.learned import task_policy_spec
        from jointgym.agents.specs import parse_policy

        param = find_parametrization(venv)
        if param.action_map.kind not in TEACHER_KINDS:
            raise ValueError(f"a teacher fits the actions {', '.join(TEACHER_KINDS)}, "
                             f"not {param.action_map.kind!r}")
        task = self.task or param.base.vector_env.spec.id
        teacher = parse_policy(task_policy_spec(self.options["policy"], task), task)
        teacher.bind(param.base.vector_env)
        self._param, self._teacher = param, teacher

    def _on_step(self) -> bool:
        # SB3 counts a step before the update it precedes: the actor is freed only after the
        # update at the warm-up's last decision
        if self._frozen_until is not None and self.num_timesteps > self._frozen_until:
            self._set_actor_trainable(True)
        return True

    def _set_actor_trainable(self, trainable: bool) -> None:
        for parameter in actor_parameters(self.model.policy):
            parameter.requires_grad_(trainable)
        self._frozen_until = None if trainable else self.num_timesteps + self.options["critic_warmup"]

    def _on_training_start(self) -> None:
        if self.history:  # a resumed or continued run has had its teacher
            return
        self.teach()
        # the rounds stepped the environments: PPO starts from fresh episodes
        self.model._last_obs = self.training_env.reset()
        self.model._last_episode_starts = np.ones((self.training_env.num_envs,), dtype=bool)
        normalizer = getattr(self.model, "_vec_normalize_env", None)
        if normalizer is not None and hasattr(self.model, "_last_original_obs"):  # an off-policy buffer's
            self.model._last_original_obs = normalizer.get_original_obs()
        if self.options["critic_warmup"]:
            self._set_actor_trainable(False)

    def teach(self) -> None:
        import torch

        if self._param is None:
            self.prepare(self.training_env)
        param, teacher = self._param, self._teacher
        policy = self.model.policy
        optimizer = torch.optim.Adam(actor_parameters(policy), lr=self.options["learning_rate"])
        data: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        generator = torch.Generator().manual_seed(int(self.model.seed or 0))
        for iteration in range(self.options["iterations"]):
            data.append(self.collect(param, teacher, by_teacher=iteration == 0))
            loss = self.fit(param.action_map, data, optimizer, generator)
            record = {"iteration": iteration, "loss": loss}
            if self.validate is not None:
                record["validation_J"] = float(self.validate())
            self.history.append(record)
            print("teacher " + ", ".join(f"{k} {v:.4g}" for k, v in record.items()), flush=True)

    def collect(self, param: Any, teacher: Any, by_teacher: bool) -> tuple[np.ndarray, ...]:
        """One episode of every env: the decisions' observations (D, f), the readings of the
        periods each holds (D, repeat, q) and the teacher's forces on them (D, repeat)."""
        base, inner, repeat = param.base, param.venv, param.repeat
        normalize = getattr(self.training_env, "normalize_obs", lambda o: o)
        obs = normalize(inner.reset())
        starts = np.ones(inner.num_envs, dtype=bool)
        state = None
        observations, readings, forces = [], [], []
        for _ in range(int(base.max_episode_steps) // repeat):
            action, _ = self.model.policy.predict(obs, deterministic=True)
            observations.append(obs)
            held_readings, held_forces = [], []
            for _ in range(repeat):
                y = map_input(base, param.action_map)
                wanted, state = teacher.predict(base.batch.current_observation(), state, starts)
                wanted = np.asarray(wanted, dtype=float).reshape(len(y), -1)[:, : param.action_map.joints]
                wanted = wanted[:, 0] if param.action_map.joints == 1 else wanted
                force = (wanted if by_teacher else param.action_map.to_newtons(action, y)).astype(np.float32)
                if not by_teacher and hasattr(teacher, "commanded"):
                    state = teacher.commanded(state, force)
                held_readings.append(y)
                held_forces.append(wanted)
                obs, _, dones, _ = inner.step(force.reshape(len(force), -1))
                starts = dones
            obs = normalize(obs)
            readings.append(np.stack(held_readings, axis=1))
            forces.append(np.stack(held_forces, axis=1))
        return np.concatenate(observations), np.concatenate(readings), np.concatenate(forces)

    def fit(self, action_map: ActionMap, data: list, optimizer: Any, generator: Any) -> float:
        """Adam on the loss of the module docstring over every round's data; the last epoch's
        mean loss."""
        import torch

        policy = self.model.policy
        obs = torch.as_tensor(np.concatenate([d[0] for d in data]), dtype=torch.float32)
        readings = torch.as_tensor(np.concatenate([d[1] for d in data]), dtype=torch.float64)
        wanted = torch.as_tensor(np.concatenate([d[2] for d in data]), dtype=torch.float64)
        rows = torch.as_tensor(action_map.theta_dot_row, dtype=torch.float64)
        rates = readings @ (rows.T if action_map.joints > 1 else rows)
        k_law = action_map.res_gain * action_map.lever * rates
        scale = (wanted**2 + k_law**2).reshape(len(obs), -1).mean(dim=1) + 1e-12
        size = self.options["batch_size"]
        policy.set_training_mode(True)
        loss_value = float("nan")
        for _ in range(self.options["epochs"]):
            order = torch.randperm(len(obs), generator=generator)[: self.options["epoch_decisions"] or None]
            total = 0.0
            for start in range(0, len(order), size):
                index = order[start:start + size]
                mean = mean_action(policy, obs[index]).double()
                force = torch_newtons(action_map, mean, readings[index])
                error = ((force - wanted[index]) ** 2).reshape(len(index), -1).mean(dim=1)
                loss = (error / scale[index]).mean()
                loss = loss + torch.relu(mean.abs() - 1.0).pow(2).mean()  # keep it inside the box
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                total += float(loss.detach()) * len(index)
            loss_value = total / len(order)
        policy.set_training_mode(False)
        return loss_value
