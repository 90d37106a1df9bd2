"""The references room: classical baselines the quantum search is measured against.

``dp`` (dynamic programming over the exact state lattice, the exhaustive
baseline), ``continuous`` (continuous-control optima by CasADi: receding
horizon, open loop, continuous time; imports CasADi itself).
"""
