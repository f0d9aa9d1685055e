"""jointgym: Gymnasium benchmark for semi-active friction-joint damping of flexible beams."""

__version__ = "0.1.0"
