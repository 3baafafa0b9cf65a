"""Sampled bearing sensing and communication: settings and compiled kernels.

The semantics (sampling instants, gating, noise, dropout, latency and hold, messages) are
those of docs/sensing.md; the components ``sampled`` of :mod:`slaft.sim.sensors` and
:mod:`slaft.sim.communication` run these kernels in the closed loop.
"""

from .config import CommunicationConfig, SampleTiming, SensingConfig

__all__ = ["CommunicationConfig", "SampleTiming", "SensingConfig"]
