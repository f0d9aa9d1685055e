"""An actor-critic whose value is homogeneous in the stored energy, for ``obs="normalized"``.

The dynamics are linear and the friction bound scales with the normal force, so with an
amplitude-proportional force (every residual and gain action) the cost-to-go of a state is
``E / E_ref`` times a function of its direction: ``V(x) = (E / E_ref) v(x / |x|)``. The
normalised observation gives the direction and, last, ``log(E / E_ref)``; a plain MLP must build
``exp`` of that over 10+ decades to fit ``V``, and its errors, of the size of the actions' effects
or larger, bias the GAE advantages. Here the critic's network learns ``v`` and its output is
multiplied by ``exp(obs[-1]) = E / E_ref``; the actor is SB3's.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from jointgym.jsonio import whole_number

#: the config name of ``EnergyScaledValuePolicy``
POLICY_NAME = "jointgym.agents.networks.EnergyScaledValuePolicy"


def energy_fraction(obs: torch.Tensor) -> torch.Tensor:
    """``E / E_ref`` (n, 1) from normalised observations (last entry ``log(E / E_ref)``)."""
    return torch.exp(obs[:, -1:].clamp(max=5.0))


class EnergyScaledValuePolicy(ActorCriticPolicy):
    """SB3 ``ActorCriticPolicy`` with ``V(obs) = exp(obs[-1]) * MLP(obs)`` (module docstring)."""

    def forward(self, obs: torch.Tensor, deterministic: bool = False):
        actions, values, log_prob = super().forward(obs, deterministic)
        return actions, values * energy_fraction(obs.float()), log_prob

    def evaluate_actions(self, obs: torch.Tensor, actions: torch.Tensor):
        values, log_prob, entropy = super().evaluate_actions(obs, actions)
        return values * energy_fraction(obs.float()), log_prob, entropy

    def predict_values(self, obs: torch.Tensor) -> torch.Tensor:
        return super().predict_values(obs) * energy_fraction(obs.float())


class _ActorView(torch.nn.Module):
    """The actor's features: the observation with its last ``privileged`` entries zeroed, so the
    actor cannot depend on them (the shape stays that of the critic's input)."""

    def __init__(self, features_dim: int, privileged: int) -> None:
        super().__init__()
        self.features_dim = features_dim
        self.privileged = privileged

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        obs = torch.flatten(obs.float(), start_dim=1)
        return torch.cat((obs[:, : -self.privileged], torch.zeros_like(obs[:, -self.privileged:])), dim=1)


class AsymmetricCriticPolicy(EnergyScaledValuePolicy):
    """An asymmetric actor-critic: the observation's last ``privileged`` entries are training-time
    information (the plant's true state, friction coefficient and, last, ``log(E / E_ref)``,
    ``jointgym.training.ppo.memory_wrappers``) that only the critic reads; the critic is energy-scaled
    (``V = exp(obs[-1]) * MLP(obs)``). The actor sees them as zeros, so at evaluation, where
    they do not exist, zeros are passed and the actions are the same."""

    def __init__(self, *args: Any, privileged: int = 1, **kwargs: Any) -> None:
        if not whole_number(privileged, 1):
            raise ValueError(f"privileged must be a whole number >= 1, got {privileged!r}")
        self.privileged = privileged
        super().__init__(*args, share_features_extractor=False, **kwargs)
        self.pi_features_extractor = _ActorView(self.features_dim, privileged)


#: the config name of ``AsymmetricCriticPolicy``
ASYMMETRIC_NAME = "jointgym.agents.networks.AsymmetricCriticPolicy"
#: the network classes a trained policy may name (config ``policy`` names)
NETWORK_CLASSES = ("MlpPolicy", POLICY_NAME, ASYMMETRIC_NAME)
#: SB3 ``policy_kwargs`` a config or policy description may give (``privileged``: the
#: asymmetric critic's count of training-only entries)
POLICY_KWARGS = ("net_arch", "log_std_init", "ortho_init", "squash_output", "full_std", "use_expln",
                 "privileged")
#: the largest hidden layer and the most hidden layers per network: beyond them building the
#: network takes minutes and gigabytes, for no benefit on a problem with a few dozen inputs
MAX_LAYER_SIZE = 1024
MAX_LAYERS = 8


def layer_sizes(name: str, value: Any) -> list[int]:
    if (not isinstance(value, (list, tuple)) or len(value) > MAX_LAYERS
            or not all(whole_number(n, 1, MAX_LAYER_SIZE) for n in value)):
        raise ValueError(f"{name} must be a list of at most {MAX_LAYERS} layer sizes, each a whole "
                         f"number in 1..{MAX_LAYER_SIZE}, got {value!r}")
    return list(value)


def check_policy_kwargs(kwargs: Any, where: str, path: str = "policy_kwargs") -> dict[str, Any]:
    """Validate SB3 ``policy_kwargs`` (the keys of ``POLICY_KWARGS``) before SB3 sees them.

    :param where: what holds them, for the message (``"config "``, ``"run/policy.json: "``)
    :param path: their key there; messages read ``{where}key '{path}.net_arch' must be ...``
    :raises ValueError: naming the first bad key
    """
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}key '{path}' must be a mapping, got {kwargs!r}")
    checked: dict[str, Any] = {}
    for key, value in kwargs.items():
        name = f"{where}key '{path}.{key}'"
        if key not in POLICY_KWARGS:
            raise ValueError(f"{name} is unknown; allowed: {', '.join(POLICY_KWARGS)}")
        if key == "net_arch":
            if isinstance(value, dict):
                if not value or set(value) - {"pi", "vf"}:
                    raise ValueError(f"{name} takes the keys pi and vf, got {sorted(value)}")
                value = {part: layer_sizes(f"{where}key '{path}.{key}.{part}'", layers)
                         for part, layers in value.items()}
            else:
                value = layer_sizes(name, value)
        elif key == "privileged":
            if not whole_number(value, 1, 4096):
                raise ValueError(f"{name} must be a whole number in 1..4096, got {value!r}")
        elif key == "log_std_init":
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not -20 <= value <= 5:
                raise ValueError(f"{name} must be a number in [-20, 5], got {value!r}")
            value = float(value)
        elif not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        checked[key] = value
    return checked


def network_class(name: str) -> type[ActorCriticPolicy]:
    """The policy class of a ``NETWORK_CLASSES`` name."""
    return {POLICY_NAME: EnergyScaledValuePolicy, ASYMMETRIC_NAME: AsymmetricCriticPolicy}.get(
        name, ActorCriticPolicy)


#: the learners whose networks a policy file may describe (``network.algo``)
NETWORK_ALGOS = ("ppo", "sac")


def build_network(name: str, observation_space: Any, action_space: Any, policy_kwargs: dict[str, Any],
                  use_sde: bool = False, algo: str = "ppo") -> Any:
    """The actor-critic SB3's PPO (or SAC, whose ``MlpPolicy`` is its actor and twin critics)
    builds for these arguments (weights still to be loaded)."""
    if algo == "sac":
        from stable_baselines3.sac.policies import SACPolicy

        return SACPolicy(observation_space, action_space, lambda _: 0.0, use_sde=use_sde, **policy_kwargs)
    return network_class(name)(observation_space, action_space, lambda _: 0.0, use_sde=use_sde,
                               **policy_kwargs)
