"""The physics of jointgym: the structure of every beam task (``StructureParams``,
``StructureModel``; the paper's two beams, ``TwoBeamModel``, are its two-span case) and the SDOF
joint, joint laws, the batched fixed-step solver (``JointCore`` for one friction joint,
``LCPKernelCore`` for joints that interact, ``structure_core`` picking between them) with their
numpy references, and the event-driven reference (``simulate_exact`` on one joint,
``simulate_structure_exact`` on a structure). Knows nothing of Gymnasium.

The names below load on first use (PEP 562), so importing a light submodule such as
``jointgym.dynamics.pulse`` or ``jointgym.dynamics.validation`` does not load the solvers.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: public name -> submodule defining it
_EXPORTS = {
    "StructureModel": "structure", "StructureParams": "structure",
    "LCPCore": "lcp_step", "LCPKernelCore": "lcp_step", "structure_core": "lcp_step",
    "simulate_structure_exact": "event_driven",
    "JointCore": "core", "reference_energy": "core",
    "simulate_exact": "event_driven",
    "ZOHStepper": "fixed_step",
    "ActiveLaw": "joints", "PassiveLaw": "joints", "clip_normal_force": "joints",
    "LinearJointSystem": "model", "TwoBeamModel": "model", "sdof_force_vector": "model",
    "sdof_system": "model",
    "SDOFParams": "params", "TwoBeamParams": "params",
    "NO_PULSE": "pulse", "PAPER_PULSE": "pulse", "Pulse": "pulse",
    "Trajectory": "simulate", "simulate_sdof": "simulate", "simulate_two_beam": "simulate",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:
    from jointgym.dynamics.core import JointCore, reference_energy  # noqa: F401
    from jointgym.dynamics.event_driven import simulate_exact, simulate_structure_exact  # noqa: F401
    from jointgym.dynamics.fixed_step import ZOHStepper  # noqa: F401
    from jointgym.dynamics.joints import ActiveLaw, PassiveLaw, clip_normal_force  # noqa: F401
    from jointgym.dynamics.lcp_step import LCPCore, LCPKernelCore, structure_core  # noqa: F401
    from jointgym.dynamics.model import (  # noqa: F401
        LinearJointSystem,
        TwoBeamModel,
        sdof_force_vector,
        sdof_system,
    )
    from jointgym.dynamics.params import SDOFParams, TwoBeamParams  # noqa: F401
    from jointgym.dynamics.pulse import NO_PULSE, PAPER_PULSE, Pulse  # noqa: F401
    from jointgym.dynamics.simulate import Trajectory, simulate_sdof, simulate_two_beam  # noqa: F401
    from jointgym.dynamics.structure import StructureModel, StructureParams  # noqa: F401


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
