"""slaft — bearing-based simultaneous localization and affine formation tracking (SLAFT)
of fixed-wing UAV swarms, after Li, Sun, Chen, Wang and Shen.

Layers (each imports only from those below it): ``formation`` → ``maneuver`` → ``models`` →
``control`` → ``sim`` → ``analysis`` → ``scenario`` → ``viz`` → ``cli``.
"""

from .errors import (
    FormationError,
    ManeuverError,
    ModelError,
    OutputError,
    ResourceError,
    ScenarioError,
    SimulationError,
    SlaftError,
)

__version__ = "0.1.0"

__all__ = [
    "FormationError",
    "ManeuverError",
    "ModelError",
    "OutputError",
    "ResourceError",
    "ScenarioError",
    "SimulationError",
    "SlaftError",
    "__version__",
]
