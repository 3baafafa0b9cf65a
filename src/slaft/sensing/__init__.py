"""Sampled bearing sensing and communication: settings, random streams, compiled kernels.

The semantics (sampling instants, gating, noise, dropout, latency and hold, messages) are
those of docs/sensing.md.
"""

from .config import CommunicationConfig, SampleTiming, SensingConfig
from .streams import PURPOSES, RunStreams, check_seed

__all__ = [
    "PURPOSES",
    "CommunicationConfig",
    "RunStreams",
    "SampleTiming",
    "SensingConfig",
    "check_seed",
]
