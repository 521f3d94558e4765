"""Numba kernels of the world: ORCA, robot dynamics, scenarios. No torch, no gym."""
