"""Bearing sensors as components: the registry ``kind → module``
(contract: :mod:`slaft.sim.sensors.template`)."""

from __future__ import annotations

from types import ModuleType

from . import ideal, sampled

__all__ = ["SENSORS"]

#: kind → sensor module.
SENSORS: dict[str, ModuleType] = {ideal.KIND: ideal, sampled.KIND: sampled}
