"""Exception types of slaft.

Every error that bad input can cause is one of these, each a subclass of :class:`ValueError`,
with a message that names the offending item (an agent, an edge, a key, a stage).
"""

from __future__ import annotations

__all__ = [
    "FormationError",
    "ManeuverError",
    "ModelError",
    "OutputError",
    "ResourceError",
    "ScenarioError",
    "SimulationError",
    "SlaftError",
]


class SlaftError(ValueError):
    """Base class of every error raised by slaft for bad input."""


class FormationError(SlaftError):
    """A formation (nominal configuration, graph, leaders, stresses) is invalid."""


class ManeuverError(SlaftError):
    """An affine maneuver (initial transform, stages, cruise) is invalid."""


class ModelError(SlaftError):
    """A plant or airframe parameter is invalid."""


class ScenarioError(SlaftError):
    """A scenario file is invalid; the message names the key (and line where possible)."""


class SimulationError(SlaftError):
    """A simulation set-up (initial conditions, step, options) is invalid."""


class ResourceError(SlaftError):
    """A run would cost more (steps, memory, disk) than the limits allow; the message says
    the figure and how to proceed."""


class OutputError(SlaftError):
    """An output location is unusable (bad run name, symbolic link, not writable, locked by
    another run, disk full)."""
