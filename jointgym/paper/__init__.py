"""Reproduction of the paper's numerical results (Sec. IV, Figs. 4-11) and its claims.

``cases`` defines the figures, ``envelopes`` measures decay envelopes, ``studies`` runs the
simulations (through :mod:`jointgym.dynamics` only), ``sdof_check`` checks the SDOF sticking
conditions (Eqs. 25-27) by simulation, ``claims`` judges the paper's claims against what was
measured, ``figures`` draws the PNGs and ``reproduce`` ties them together for ``jointgym paper``.
"""
