"""Communication as a component: the registry ``kind → module``
(contract: :mod:`slaft.sim.communication.template`)."""

from __future__ import annotations

from types import ModuleType

from . import ideal, sampled

__all__ = ["COMMUNICATION"]

#: kind → communication module.
COMMUNICATION: dict[str, ModuleType] = {ideal.KIND: ideal, sampled.KIND: sampled}
