"""Simulation: the compiled closed loop, the engine, run status."""

from .engine import InitialConditions, SimConfig, simulate
from .status import RunStatus, StatusReport

__all__ = ["InitialConditions", "RunStatus", "SimConfig", "StatusReport", "simulate"]
