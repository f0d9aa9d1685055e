"""jointgym: Gymnasium benchmark for semi-active friction-joint damping of flexible beams.

Importing the package registers ``jointgym/TwoBeam-v0`` and ``jointgym/SDOFJoint-v0`` with
Gymnasium (the environment modules themselves load on first use).
"""

__version__ = "0.1.0"

from jointgym.envs.registration import register_envs as _register_envs  # noqa: E402

_register_envs()
