"""The physics of jointgym: the paper's modal two-beam model and SDOF joint, joint laws,
the batched fixed-step solver and the event-driven reference solver. Knows nothing of Gymnasium."""

from jointgym.dynamics.core import JointCore, reference_energy
from jointgym.dynamics.event_driven import simulate_exact
from jointgym.dynamics.fixed_step import ZOHStepper
from jointgym.dynamics.joints import ActiveLaw, PassiveLaw, clip_normal_force
from jointgym.dynamics.model import LinearJointSystem, TwoBeamModel, sdof_force_vector, sdof_system
from jointgym.dynamics.params import SDOFParams, TwoBeamParams
from jointgym.dynamics.pulse import NO_PULSE, PAPER_PULSE, Pulse
from jointgym.dynamics.simulate import Trajectory, simulate_sdof, simulate_two_beam

__all__ = [
    "ActiveLaw", "JointCore", "LinearJointSystem", "NO_PULSE", "PAPER_PULSE", "PassiveLaw",
    "Pulse", "SDOFParams", "Trajectory", "TwoBeamModel", "TwoBeamParams", "ZOHStepper",
    "clip_normal_force", "reference_energy", "sdof_force_vector", "sdof_system",
    "simulate_exact", "simulate_sdof", "simulate_two_beam",
]
