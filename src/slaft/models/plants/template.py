"""The plant contract: what a plant module provides (copy this file to add a plant).

A plant is one module in :mod:`slaft.models.plants` and one line in its registry
(``PLANTS`` in ``slaft/models/plants/__init__.py``).  The engine and the compiled loop know a
plant only through the names below; ``tests/test_components.py`` checks every registered plant
against this contract.  See ``docs/architecture.md`` ("Adding a component").

Module constants
----------------
KIND : str
    The registry key and the value of ``[plant] kind``.
DIM : int
    Space dimension (2 or 3).  A plant of several dimensions defines ``DIMS`` instead (the
    dimensions it flies in, e.g. ``(2, 3)``) and ``variant(d)``, which returns, for each d of
    ``DIMS``, a module with this whole contract and ``DIM = d`` (its own ``STATE``,
    ``INPUTS``, ``Params`` class and kernels; ``KIND``, ``INPUT``, ``V_MIN``, ``Config`` as
    the plant's).  The registry holds the plant; ``get_plant(kind, d)`` gives its module of
    dimension d (see ``double_integrator.py``).
INPUT : str
    The command kind the plant accepts from a controller, a key of :data:`COMMANDS`
    (``"unicycle"``, ``"fixedwing"``, ``"acceleration"``).  A controller that drives it lists
    it in its ``INPUTS`` and provides ``command_<INPUT>``; any other pair is refused.
STATE : tuple of str
    Names of the follower state columns (the plant's part of ``X[k, :, b]``; the first
    ``DIM`` are the position).  Column indices are derived from it, never written by hand.
INPUTS : tuple of str
    Names of the recorded input columns ``U[k, :, b]`` (``""`` for an unused column); the
    loop records ``len(INPUTS)`` columns.
V_MIN : float
    Default stall speed ``sim.v_min`` [m/s].
Config : pydantic model
    The ``[plant]`` table of this kind (``kind`` literal + keys), the single definition of
    its defaults and validation.

Params : NamedTuple class
    The class of its parameter record, its own (no other component's): the compiled loop
    selects this plant's kernels by it (docs/architecture.md, "The loop and the compiled
    core").

Python functions
----------------
params(config) -> Params
    Parameters by name for the compiled kernels.
initial_state(positions, headings, speeds) -> ndarray (B, n_f, len(STATE))
    From initial positions, headings (2-D θ; 3-D (α, β)) and speeds (3-D).
record_velocity(recX, recU) -> ndarray (B, R, n_f, d)
    The followers' velocities ṗ of the record.
result_variables(recX, recU, star, followers, stopped, speed, vel, config) -> dict
    The plant's extra result variables (``docs/results.md``), name -> (array (B, R, n), attrs),
    vectorised over the record.

Compiled kernels (``@kernel``, arrays with the run axis last)
-------------------------------------------------------------
(:func:`slaft._jit.kernel`: no Python wrapper; small per-agent glue may be
``@inline``)
kinematics(X, followers, P, VEL, H, SPD)
    Write true positions ``P[a]``, unit headings ``H[a]``, speeds ``SPD[a, 0]`` and, when the
    state determines it, velocities ``VEL[a]`` of the followers (rows a = followers[k]).
rates(X, CMD, followers, par, VEL, dX, U, want_u)
    State derivative ``dX[k, :len(STATE)]`` under the command ``CMD``; the velocity rows if
    they depend on the command; the recorded inputs ``U`` (always, or only if ``want_u``).
project(X)
    After a step: map the state back onto its manifold (e.g. renormalise a heading vector).
    The loop inlines ``kinematics`` and ``project`` at numba-IR level
    (:func:`slaft._jit.inlined`): no branch on a ``None`` argument in them, and no
    ``@inline`` helper with a loop whose bounds depend on a literal argument (numba's SSA
    check warns on that when it is inlined twice; call a ``@kernel`` for it).
start_event(U, k, b, vmin, sin_amax) -> int
    Event code of follower k in run b checked at a step start (after the first evaluation).
end_event(X, U, k, b, vmin, sin_amax) -> int
    Event code after a step.  Codes: :data:`EVENT_NONE`, :data:`EVENT_STALL`,
    :data:`EVENT_SINGULAR` (non-finite states and collisions are checked by the loop).

Python-stepped plants
---------------------
A plant written in Python (numpy, or a wrapper of an external simulator) sets
``STEPPING = True`` and provides, instead of ``Params``, ``params`` and the kernels
(:data:`REQUIRED_STEPPING`): the module constants and record functions above, ``Config``,
``initial_state`` (its own state layout), and

CONTROL_DT : float, optional
    The ``sim.control_dt`` of a run that sets none (a plant flown by an on-board computer:
    the 6-DOF plant's 0.02 s).

stepper(config, formation, maneuver, sim) -> SteppingPlant
    A new stepping object for one run (:class:`slaft.sim.stepping.SteppingPlant`: ``reset(X0)``
    with the followers' rows of ``initial_state``, ``state()``, ``signals(cmd)``,
    ``step(cmd, h)`` advancing itself by h with the command held, ``inputs(cmd)``).

The engine runs it through :mod:`slaft.sim.stepping`; the compiled sensing, communication
and controller know it by its ``DIM`` and ``INPUT`` only (:mod:`slaft.models.plants.interface`).
"""

from __future__ import annotations

__all__ = [
    "COMMANDS", "EVENT_DIVERGED", "EVENT_NONE", "EVENT_SINGULAR", "EVENT_STALL", "REQUIRED",
    "REQUIRED_DIMS",
    "REQUIRED_STEPPING",
]  # fmt: skip

#: The command kinds a plant may take (``INPUT``): what ``CMD[k, :, b]`` holds, and whether
#: it commands a velocity (first order: the tracking loop p̃̇ = -k_p Ω_ff p̃) or an
#: acceleration (second order).  A new kind is one entry here and a ``command_<kind>`` in
#: each controller that drives it.
COMMANDS: dict[str, tuple[str, int]] = {
    "unicycle": ("(v, ω, 0, 0): speed and turn rate (eq. 2D_unicycle)", 1),
    "fixedwing": ("(τ, ω_x, ω_y, ω_z): the virtual inputs of eq. 3D_unicycle_matrix", 2),
    "acceleration": ("(u_x, u_y, u_z, 0): p̈ = u (2-D: u_z unused)", 2),
}

#: Event codes a plant kernel may return (the run statuses of :mod:`slaft.sim.status`);
#: ``EVENT_DIVERGED``: the plant left the states it models (a 6-DOF aircraft on the ground).
EVENT_NONE, EVENT_STALL, EVENT_SINGULAR, EVENT_DIVERGED = 0, 2, 3, 4

#: Names a plant of several dimensions defines itself (its ``variant(d)`` has
#: :data:`REQUIRED`).
REQUIRED_DIMS = ("KIND", "DIMS", "INPUT", "V_MIN", "Config", "variant")

#: Names every plant module of one dimension defines (checked by the contract test).
REQUIRED = (
    "KIND", "DIM", "INPUT", "STATE", "INPUTS", "V_MIN", "Config", "Params", "params",
    "initial_state", "record_velocity", "result_variables", "kinematics", "rates", "project",
    "start_event", "end_event",
)  # fmt: skip

#: Names every Python-stepped plant module (``STEPPING = True``) defines.
REQUIRED_STEPPING = (
    "KIND", "DIM", "INPUT", "STATE", "INPUTS", "V_MIN", "STEPPING", "Config", "initial_state",
    "record_velocity", "result_variables", "stepper",
)  # fmt: skip
