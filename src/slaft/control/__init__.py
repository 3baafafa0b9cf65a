"""Controllers as components (each with its on-board estimator): compiled laws, configs and
the registry ``scheme → module`` (contract: :mod:`slaft.control.template`)."""

from __future__ import annotations

from .config import CONTROLLERS, ControllerConfig, ControllerSettings

__all__ = ["CONTROLLERS", "ControllerConfig", "ControllerSettings"]
