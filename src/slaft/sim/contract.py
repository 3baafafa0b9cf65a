"""The contract between the compiled loop and the components, declared once: generic
functions that the loop calls, each implemented by every component for its own parameter
class (docs/architecture.md, "The loop and the compiled core").

The first argument of each generic function is the component's parameter record (a
``NamedTuple`` of the component's own class, its module's ``Params``).  numba selects the
implementation by that argument's *type* while it compiles the loop (``numba.extending.
overload``): :func:`component` finds the registered component whose ``Params`` it is, and
the overload calls that module's kernel.  So one ordinary, cached loop serves every
combination of components, and numba specialises it per combination.  The templates of
the parts (``slaft/models/plants/template.py``, ``slaft/control/template.py``,
``slaft/sim/sensors/template.py``, ``slaft/sim/communication/template.py``) say what each
module provides.

These functions exist only inside compiled code: calling one from Python raises.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from numba.core.errors import TypingError
from numba.extending import overload

from .._jit import inlined

__all__ = [
    "PARTS",
    "comm_neighbours",
    "comm_step_start",
    "component",
    "controller_command",
    "controller_estimates",
    "controller_estimator",
    "controller_workspace",
    "dim",
    "first_stage",
    "input_columns",
    "modules",
    "plant_columns",
    "plant_dim",
    "plant_end_event",
    "plant_kinematics",
    "plant_project",
    "plant_rates",
    "plant_start_event",
    "reciprocal",
    "sensor_measure",
    "sensor_own_velocity",
    "sensor_step_start",
    "step_start_hooks",
]

#: The parts of a closed loop, in the order of :class:`slaft.sim.signals.Parameters`.
PARTS = ("plant", "controller", "sensor", "comm")


def registries() -> dict[str, dict[str, ModuleType]]:
    """part → its registry (kind → module)."""
    from ..control.config import CONTROLLERS
    from ..models.plants import PLANTS
    from .communication import COMMUNICATION
    from .sensors import SENSORS

    return {"plant": PLANTS, "controller": CONTROLLERS, "sensor": SENSORS, "comm": COMMUNICATION}


def modules(part: str) -> list[ModuleType]:
    """The component modules of ``part`` the loop can meet: its registry's modules, a plant
    of several dimensions as its plant of each (``slaft.models.plants.plant_modules``), no
    Python-stepped plant (its interface record stands for it, ``component``)."""
    if part == "plant":
        from ..models.plants import is_stepping, plant_modules

        return [m for m in plant_modules().values() if not is_stepping(m)]
    return list(registries()[part].values())


def component(part: str, par_type: Any) -> ModuleType:
    """The registered component of ``part`` whose ``Params`` class is the class of the
    numba type ``par_type`` (a named tuple type), or a numba typing error naming it."""
    from ..models.plants.interface import INTERFACES

    cls = getattr(par_type, "instance_class", None)
    for mod in modules(part):
        if cls is not None and getattr(mod, "Params", None) is cls:
            return mod
    if part == "plant" and cls in INTERFACES.values():  # a Python-stepped plant: its DIM
        return cls  # type: ignore[return-value]  # and INPUT (models/plants/interface.py)
    name = getattr(cls, "__qualname__", str(par_type))
    raise TypingError(f"no registered {part} has the parameter class {name}")


def _uncompiled(*args: Any) -> None:
    raise RuntimeError("slaft.sim.contract functions run only inside compiled code")


# --- the loop's constants of a combination -------------------------------------------------


def _combination(par):  # type: ignore[no-untyped-def]
    return tuple(component(p, t) for p, t in zip(PARTS, par.types, strict=True))


def _constant(value):  # type: ignore[no-untyped-def]
    def impl(par):  # type: ignore[no-untyped-def]
        return value

    return impl


def dim(par):  # type: ignore[no-untyped-def]
    """The space dimension d (the plant's ``DIM``) of the combination ``par``
    (:class:`~slaft.sim.signals.Parameters`)."""
    _uncompiled()


@overload(dim, inline="always")
def _dim(par):  # type: ignore[no-untyped-def]
    return _constant(_combination(par)[0].DIM)


def plant_columns(par):  # type: ignore[no-untyped-def]
    """The plant's state columns, ``len(STATE)`` (the controller's follow)."""
    _uncompiled()


@overload(plant_columns, inline="always")
def _plant_columns(par):  # type: ignore[no-untyped-def]
    return _constant(len(_combination(par)[0].STATE))


def input_columns(par):  # type: ignore[no-untyped-def]
    """The plant's recorded input columns, ``len(INPUTS)``."""
    _uncompiled()


@overload(input_columns, inline="always")
def _input_columns(par):  # type: ignore[no-untyped-def]
    return _constant(len(_combination(par)[0].INPUTS))


def reciprocal(par):  # type: ignore[no-untyped-def]
    """The sensor's ``RECIPROCAL``: one row of g per undirected edge."""
    _uncompiled()


@overload(reciprocal, inline="always")
def _reciprocal(par):  # type: ignore[no-untyped-def]
    return _constant(_combination(par)[2].RECIPROCAL)


def step_start_hooks(par):  # type: ignore[no-untyped-def]
    """True if the sensor's or the communication's step-start hook does anything."""
    _uncompiled()


@overload(step_start_hooks, inline="always")
def _step_start_hooks(par):  # type: ignore[no-untyped-def]
    _, _, S, M = _combination(par)
    return _constant(S.STEP_START or M.STEP_START)


def first_stage(par):  # type: ignore[no-untyped-def]
    """The loop's first evaluation of a step: -1 (an extra one before the step-start hooks)
    or 0.  A unicycle's velocity is its command: with sampled communication the one it
    gives now, from what it knows before this step's arrivals, goes into its messages."""
    _uncompiled()


@overload(first_stage, inline="always")
def _first_stage(par):  # type: ignore[no-untyped-def]
    P, _, _, M = _combination(par)
    return _constant(-1 if M.STEP_START and P.INPUT == "unicycle" else 0)


# --- plant ----------------------------------------------------------------------------------


def plant_dim(pp):  # type: ignore[no-untyped-def]
    """The plant's ``DIM``."""
    _uncompiled()


@overload(plant_dim, inline="always")
def _plant_dim(pp):  # type: ignore[no-untyped-def]
    d = component("plant", pp).DIM

    def impl(pp):  # type: ignore[no-untyped-def]
        return d

    return impl


def plant_kinematics(pp, X, followers, P, VEL, H, SPD):  # type: ignore[no-untyped-def]
    """The plant's ``kinematics(X, followers, P, VEL, H, SPD)``."""
    _uncompiled()


@overload(plant_kinematics, inline="always")
def _plant_kinematics(pp, X, followers, P, VEL, H, SPD):  # type: ignore[no-untyped-def]
    # inlined, not called: faster (slaft._jit.inlined)
    f = inlined(component("plant", pp).kinematics)

    def impl(pp, X, followers, P, VEL, H, SPD):  # type: ignore[no-untyped-def]
        f(X, followers, P, VEL, H, SPD)

    return impl


def plant_rates(pp, X, CMD, followers, VEL, dX, U, want_u):  # type: ignore[no-untyped-def]
    """The plant's ``rates(X, CMD, followers, par, VEL, dX, U, want_u)``."""
    _uncompiled()


@overload(plant_rates, inline="always")
def _plant_rates(pp, X, CMD, followers, VEL, dX, U, want_u):  # type: ignore[no-untyped-def]
    f = component("plant", pp).rates

    def impl(pp, X, CMD, followers, VEL, dX, U, want_u):  # type: ignore[no-untyped-def]
        f(X, CMD, followers, pp, VEL, dX, U, want_u)

    return impl


def plant_project(pp, X):  # type: ignore[no-untyped-def]
    """The plant's ``project(X)``."""
    _uncompiled()


@overload(plant_project, inline="always")
def _plant_project(pp, X):  # type: ignore[no-untyped-def]
    f = inlined(component("plant", pp).project)  # slaft._jit.inlined

    def impl(pp, X):  # type: ignore[no-untyped-def]
        f(X)

    return impl


def plant_start_event(pp, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
    """The plant's ``start_event(U, k, b, vmin, sin_amax)``."""
    _uncompiled()


@overload(plant_start_event, inline="always")
def _plant_start_event(pp, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
    f = component("plant", pp).start_event

    def impl(pp, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
        return f(U, k, b, vmin, sin_amax)

    return impl


def plant_end_event(pp, X, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
    """The plant's ``end_event(X, U, k, b, vmin, sin_amax)``."""
    _uncompiled()


@overload(plant_end_event, inline="always")
def _plant_end_event(pp, X, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
    f = component("plant", pp).end_event

    def impl(pp, X, U, k, b, vmin, sin_amax):  # type: ignore[no-untyped-def]
        return f(X, U, k, b, vmin, sin_amax)

    return impl


# --- controller -----------------------------------------------------------------------------


def controller_workspace(pc, n, B):  # type: ignore[no-untyped-def]
    """The controller's ``workspace(n, B)``."""
    _uncompiled()


@overload(controller_workspace, inline="always")
def _controller_workspace(pc, n, B):  # type: ignore[no-untyped-def]
    f = component("controller", pc).workspace

    def impl(pc, n, B):  # type: ignore[no-untyped-def]
        return f(n, B)

    return impl


def controller_estimates(pc, X, c0, followers, d, P, PHAT):  # type: ignore[no-untyped-def]
    """The controller's ``estimates(X, c0, followers, d, P, PHAT)``."""
    _uncompiled()


@overload(controller_estimates, inline="always")
def _controller_estimates(pc, X, c0, followers, d, P, PHAT):  # type: ignore[no-untyped-def]
    f = component("controller", pc).estimates

    def impl(pc, X, c0, followers, d, P, PHAT):  # type: ignore[no-untyped-def]
        f(X, c0, followers, d, P, PHAT)

    return impl


def controller_command(pc, pp, t, T, G, bus, meas, nb, ws, CMD):  # type: ignore[no-untyped-def]
    """The controller's command kernel for the plant's command kind, ``command_<kind>(t, T,
    G, par, bus, meas, nb, ws, CMD)``."""
    _uncompiled()


@overload(controller_command, inline="always")
def _controller_command(pc, pp, t, T, G, bus, meas, nb, ws, CMD):  # type: ignore[no-untyped-def]
    C, P = component("controller", pc), component("plant", pp)
    f = getattr(C, "command_" + P.INPUT, None)
    if f is None:
        raise TypingError(f"controller {C.KIND!r} cannot drive plant {P.KIND!r} ({P.INPUT!r})")

    def impl(pc, pp, t, T, G, bus, meas, nb, ws, CMD):  # type: ignore[no-untyped-def]
        f(t, T, G, pc, bus, meas, nb, ws, CMD)

    return impl


def controller_estimator(pc, t, G, bus, meas, nb, ws, c0, d, dX):  # type: ignore[no-untyped-def]
    """The controller's ``estimator(t, G, par, bus, meas, nb, ws, c0, d, dX)``."""
    _uncompiled()


@overload(controller_estimator, inline="always")
def _controller_estimator(pc, t, G, bus, meas, nb, ws, c0, d, dX):  # type: ignore[no-untyped-def]
    f = component("controller", pc).estimator

    def impl(pc, t, G, bus, meas, nb, ws, c0, d, dX):  # type: ignore[no-untyped-def]
        f(t, G, pc, bus, meas, nb, ws, c0, d, dX)

    return impl


# --- sensor ---------------------------------------------------------------------------------


def sensor_step_start(ps, t, step, s, blk, bus, G, mem, draws, g, present):  # type: ignore[no-untyped-def]
    """The sensor's ``step_start(t, step, s, blk, bus, G, par, mem, draws, g, present)``."""
    _uncompiled()


@overload(sensor_step_start, inline="always")
def _sensor_step_start(ps, t, step, s, blk, bus, G, mem, draws, g, present):  # type: ignore[no-untyped-def]
    f = component("sensor", ps).step_start

    def impl(ps, t, step, s, blk, bus, G, mem, draws, g, present):  # type: ignore[no-untyped-def]
        f(t, step, s, blk, bus, G, ps, mem, draws, g, present)

    return impl


def sensor_measure(ps, t, blk, bus, G, mem, g, present):  # type: ignore[no-untyped-def]
    """The sensor's ``measure(t, blk, bus, G, par, mem, g, present)``."""
    _uncompiled()


@overload(sensor_measure, inline="always")
def _sensor_measure(ps, t, blk, bus, G, mem, g, present):  # type: ignore[no-untyped-def]
    f = component("sensor", ps).measure

    def impl(ps, t, blk, bus, G, mem, g, present):  # type: ignore[no-untyped-def]
        f(t, blk, bus, G, ps, mem, g, present)

    return impl


def sensor_own_velocity(ps, blk, bus, mem):  # type: ignore[no-untyped-def]
    """The sensor's ``own_velocity(blk, bus, par, mem)``."""
    _uncompiled()


@overload(sensor_own_velocity, inline="always")
def _sensor_own_velocity(ps, blk, bus, mem):  # type: ignore[no-untyped-def]
    f = component("sensor", ps).own_velocity

    def impl(ps, blk, bus, mem):  # type: ignore[no-untyped-def]
        return f(blk, bus, ps, mem)

    return impl


# --- communication --------------------------------------------------------------------------


def comm_step_start(pm, t, step, s, blk, bus, G, mem, draws):  # type: ignore[no-untyped-def]
    """The communication's ``step_start(t, step, s, blk, bus, G, par, mem, draws)``."""
    _uncompiled()


@overload(comm_step_start, inline="always")
def _comm_step_start(pm, t, step, s, blk, bus, G, mem, draws):  # type: ignore[no-untyped-def]
    f = component("comm", pm).step_start

    def impl(pm, t, step, s, blk, bus, G, mem, draws):  # type: ignore[no-untyped-def]
        f(t, step, s, blk, bus, G, pm, mem, draws)

    return impl


def comm_neighbours(pm, t, blk, bus, mem):  # type: ignore[no-untyped-def]
    """The communication's ``neighbours(t, blk, bus, par, mem)`` -> (phat, vel)."""
    _uncompiled()


@overload(comm_neighbours, inline="always")
def _comm_neighbours(pm, t, blk, bus, mem):  # type: ignore[no-untyped-def]
    f = component("comm", pm).neighbours

    def impl(pm, t, blk, bus, mem):  # type: ignore[no-untyped-def]
        return f(t, blk, bus, pm, mem)

    return impl
