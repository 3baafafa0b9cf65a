"""Sensor ``ideal``: continuous, exact, omnidirectional bearings (the paper's sensing).

g_ij = (p_j - p_i)/‖p_j - p_i‖ from the true positions of every right-hand-side evaluation,
every measurement present; g_ji = -g_ij exactly (``RECIPROCAL``: one row of g per
undirected edge, docs/architecture.md).
"""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import numpy as np
from pydantic import Field

from ..._config import ConfigModel
from ..._jit import inline, kernel

KIND = "ideal"
RECIPROCAL = True
STEP_START = False
PURPOSES: tuple[str, ...] = ()
#: What it gives: bearings, and the exact positions of the bus (a position controller's).
GIVES: tuple[str, ...] = ("bearings", "positions")


class Config(ConfigModel):
    """Ideal bearing sensing (no keys besides ``kind``)."""

    kind: Literal["ideal"] = Field(default="ideal", description='"ideal": exact bearings.')


class IdealSensorParams(NamedTuple):
    """No parameters."""


Params = IdealSensorParams


def params(config: Config, formation: Any, sim: Any) -> IdealSensorParams:
    """No parameters."""
    return IdealSensorParams()


def memory(config: Config, formation: Any, sim: Any) -> tuple[tuple[int, ...], ...]:
    """Nothing is held."""
    return ()


def draws(
    config: Config, formation: Any, sim: Any, streams: Any, step0: int, nsteps: int
) -> tuple[np.ndarray, ...]:
    """Nothing is drawn."""
    return ()


@inline
def step_start(t, step, s, blk, bus, G, par, mem, draws, g, present):
    """Nothing to sample."""


@kernel
def measure(t, blk, bus, G, par, mem, g, present):
    """Unit bearings g_ij of the true positions ``bus.P`` into row k of g (m_s, 3, B);
    ``present`` stays all True."""
    P = bus.P
    sens_i = G.sens_i
    sens_j = G.sens_j
    B = P.shape[2]
    if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for k in range(sens_i.shape[0]):
            _bearing(P, sens_i[k], sens_j[k], k, 0, g)
        return
    for k in range(sens_i.shape[0]):
        i = sens_i[k]
        j = sens_j[k]
        for b in range(B):
            _bearing(P, i, j, k, b, g)


@inline
def _bearing(P, i, j, k, b, g):
    """g_ij of sensing edge k = (i, j) in run b, into row k of g."""
    ex = P[j, 0, b] - P[i, 0, b]
    ey = P[j, 1, b] - P[i, 1, b]
    ez = P[j, 2, b] - P[i, 2, b]
    inv = 1.0 / np.sqrt(ex * ex + ey * ey + ez * ez)
    g[k, 0, b] = ex * inv
    g[k, 1, b] = ey * inv
    g[k, 2, b] = ez * inv


@inline
def own_velocity(blk, bus, par, mem):
    """The own velocity the estimator uses: the true one."""
    return bus.VEL
