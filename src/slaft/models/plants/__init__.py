"""Plants as components: one module per kind, a registry ``kind → module``.

Every module follows the contract of :mod:`slaft.models.plants.template` (a compiled plant,
or a Python-stepped one: ``STEPPING = True``); adding a plant is one module and one line here
(``docs/architecture.md``).
"""

from __future__ import annotations

from types import ModuleType
from typing import Annotated, Any, Union

from pydantic import Discriminator, Tag

from . import double_integrator, double_integrator_numpy, matrix, sixstate, unicycle

__all__ = [
    "PLANTS",
    "PlantSettings",
    "default_kind",
    "dimension_mismatch",
    "get_plant",
    "is_stepping",
]

#: kind → plant module.
PLANTS: dict[str, ModuleType] = {
    unicycle.KIND: unicycle,
    matrix.KIND: matrix,
    sixstate.KIND: sixstate,
    double_integrator.KIND: double_integrator,
    double_integrator_numpy.KIND: double_integrator_numpy,  # Python-stepped (STEPPING)
}


def default_kind(d: int) -> str:
    """The plant of a run or a scenario that names none: ``"matrix"`` (eq.
    3D_unicycle_matrix) in 3-D, ``"unicycle"`` otherwise."""
    return matrix.KIND if d == 3 else unicycle.KIND


def is_stepping(plant: ModuleType) -> bool:
    """True for a plant that steps itself in Python (``STEPPING``; run by
    :mod:`slaft.sim.stepping`), False for a compiled one."""
    return bool(getattr(plant, "STEPPING", False))


def get_plant(kind: str) -> ModuleType:
    """The plant module of ``kind`` (a :class:`~slaft.errors.SimulationError` if unknown)."""
    from ...errors import SimulationError

    try:
        return PLANTS[kind]
    except KeyError:
        raise SimulationError(f"plant must be one of {sorted(PLANTS)}, got {kind!r}") from None


def dimension_mismatch(kind: str, d: int) -> str | None:
    """Why plant ``kind`` does not fit a d-D scenario, naming the plants that do (None: it
    fits, or ``kind`` is not registered)."""
    P = PLANTS.get(kind)
    if P is None or P.DIM == d:
        return None
    fits = [f'"{k}"' for k, m in PLANTS.items() if m.DIM == d]
    names = fits[0] if len(fits) == 1 else f"{', '.join(fits[:-1])} or {fits[-1]}"
    return f'"{kind}" is a {P.DIM}-D plant; a {d}-D scenario uses {names}'


def _kind(v: Any) -> Any:
    return v.get("kind") if isinstance(v, dict) else getattr(v, "kind", None)


#: Any plant config (``[plant]``), discriminated on ``kind``.
PlantSettings = Annotated[
    Union[tuple(Annotated[m.Config, Tag(k)] for k, m in PLANTS.items())],  # noqa: UP007
    Discriminator(_kind),
]
