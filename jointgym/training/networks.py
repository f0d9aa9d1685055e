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

import torch
from stable_baselines3.common.policies import ActorCriticPolicy

#: the config name of :class:`EnergyScaledValuePolicy`
POLICY_NAME = "jointgym.training.networks.EnergyScaledValuePolicy"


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
