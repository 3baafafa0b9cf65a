"""The communication contract: what a follower uses of its neighbours.

A follower's laws use, per directed edge (receiver i, neighbour j), the neighbour's
estimate p̂_j (leaders send their true positions) and velocity ṗ_j.  A communication
component says where those values are: the kernels read row ``nrow_s[e]`` (directed sensing
edge e: 2k = i->j, 2k+1 = j->i) or ``nrow_e[e]`` (directed stress edge e) of the arrays
``neighbours`` returns.  The ideal component returns the true arrays (rows = agent j); a sampled
one keeps a held message per directed edge (rows = message slots), updated in
``step_start`` once per step, so messages are constant inside a step.

One module in :mod:`slaft.sim.communication`, one line in ``COMMUNICATION``; checked by
``tests/test_components.py``.

Module constants: ``KIND``, ``RECIPROCAL`` (the values are the true ones: ideal),
``STEP_START``, ``PURPOSES``, ``Config``, ``Params`` (its parameter class, its own: the loop
dispatches on it) — as for a sensor (:mod:`slaft.sim.sensors.template`).

Python: ``params(config, formation, sim)``, ``memory(config, formation, sim)`` (shapes
without the run axis), ``draws(config, formation, sim, streams, step0, nsteps)``,
``rows(formation, sens, strs)`` -> (nrow_s, nrow_e) int arrays.

Compiled: ``step_start(t, step, s, blk, bus, G, par, mem, draws)`` and
``neighbours(t, blk, bus, par, mem) -> (nphat, nvel)`` (t: the evaluation's time).
"""

from __future__ import annotations

__all__ = ["REQUIRED"]

#: Names every communication module defines (checked by the contract test).
REQUIRED = (
    "KIND", "Params", "RECIPROCAL", "STEP_START", "PURPOSES", "Config", "params", "memory",
    "draws", "rows", "step_start", "neighbours",
)  # fmt: skip
