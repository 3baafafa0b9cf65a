"""The named signals that the compiled loop hands to the components (numba named tuples).

Arrays have the run axis last.  Components read them by name (``bus.PHAT``,
``graph.sens_i``), so no component depends on an argument's position.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["Bus", "Graph", "Measurements", "Memory", "Neighbours", "Parameters"]


class Graph(NamedTuple):
    """The formation's graph: leader flags, followers (ascending), sensing edges
    (sens_i[k], sens_j[k]), stress edges (str_i[k], str_j[k]) with stresses str_w[k]."""

    is_leader: NDArray[np.bool_]
    followers: NDArray[np.int64]
    sens_i: NDArray[np.int64]
    sens_j: NDArray[np.int64]
    str_i: NDArray[np.int64]
    str_j: NDArray[np.int64]
    str_w: NDArray[np.float64]


class Bus(NamedTuple):
    """True positions, velocities, unit headings, speeds (coordinate 0) and estimates
    (leaders: their true positions) of all agents, each (n, 3, B); 2-D keeps z = 0."""

    P: NDArray[np.float64]
    VEL: NDArray[np.float64]
    H: NDArray[np.float64]
    SPD: NDArray[np.float64]
    PHAT: NDArray[np.float64]


class Measurements(NamedTuple):
    """The sensor's output: bearings ``g`` (2 m_s, 3, B) per directed sensing edge
    (2k = i->j, 2k+1 = j->i), ``present`` (2 m_s, B), and ``reciprocal`` (ideal: g_ji = -g_ij,
    all present; then ``g`` is (m_s, 3, B), row k = g_ij of undirected edge k)."""

    g: NDArray[np.float64]
    present: NDArray[np.bool_]
    reciprocal: bool


class Neighbours(NamedTuple):
    """What receivers know of their neighbours: rows ``rows_s[e]`` (directed sensing edge e)
    and ``rows_e[e]`` (directed stress edge e) of ``phat``/``vel``.  ``rows_e`` None: these
    are the true values (ideal communication), the neighbour's row is its agent index;
    ``rows_s`` None: so, and the sensor is reciprocal too (the laws' one-term-per-undirected-
    edge paths, the only ones numba then compiles; docs/architecture.md)."""

    phat: NDArray[np.float64]
    vel: NDArray[np.float64]
    rows_s: NDArray[np.int64] | None
    rows_e: NDArray[np.int64] | None


class Parameters(NamedTuple):
    """The components' parameter records (each a NamedTuple of the component's ``params``)."""

    plant: tuple
    controller: tuple
    sensor: tuple
    comm: tuple


class Memory(NamedTuple):
    """What the sensor and the communication keep across steps (tuples of arrays)."""

    sensor: tuple
    comm: tuple
