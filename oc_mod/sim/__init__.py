"""Simulation: fixed-step integration with an input delay, one entry point, one result."""

from oc_mod.sim.batch import simulate_batch
from oc_mod.sim.result import SimulationResult
from oc_mod.sim.run import simulate

__all__ = ["SimulationResult", "simulate", "simulate_batch"]
