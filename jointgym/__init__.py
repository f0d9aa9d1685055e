"""jointgym."""
