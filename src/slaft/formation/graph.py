"""The formation object: nominal configuration, interaction graph, leaders, edge stresses.

Definitions
-----------
Section 2.1 of the paper: a connected undirected graph G = (V, E) on n agents, an
incidence matrix H ∈ R^{m×n} of an arbitrary orientation, neighbour sets N_i = N_i^l ∪ N_i^f,
and a stress ϖ_ij = ϖ_ji per edge.  The *stress graph* (edges with ϖ_ij ≠ 0) and the
*sensing graph* (edges that carry a bearing measurement) may differ (docs/conventions.md): slaft
keeps one edge list, a stress per edge (zero allowed) and a boolean ``sensing`` flag per edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from .._validate import as_edges, as_finite_array, as_leaders, as_nominal
from ..errors import FormationError

if TYPE_CHECKING:
    import networkx as nx

__all__ = ["Formation"]


@dataclass(frozen=True, eq=False)
class Formation:
    """A nominal formation (G, r) with leaders, edge stresses and sensing edges.

    Parameters
    ----------
    nominal : array_like, shape (n, d)
        Nominal configuration r; row k is agent k (0-based), d = 2 or 3.
    edges : array_like, shape (m, 2)
        Undirected edges (i, j) of the interaction graph; edge k is oriented i → j in H.
    leaders : array_like of int
        Leader indices (any order; stored sorted).  At least d+1.
    stresses : array_like, shape (m,), optional
        One stress ϖ per edge, paper sign convention (Ω_ij = -ϖ_ij).  ``None`` if not yet
        designed (see :func:`slaft.formation.design_stress`).
    sensing : array_like of bool, shape (m,), optional
        Which edges carry a bearing measurement; default all.

    Raises
    ------
    FormationError
        Wrong shapes, d ∉ {2, 3}, self/repeated edges, bad indices, coincident nominal points,
        NaN/inf, fewer than d+1 leaders, a disconnected graph.

    Examples
    --------
    >>> f = Formation([[0, 0], [1, 0], [0, 1], [1, 1]], [[0, 1], [0, 2], [1, 3], [2, 3], [0, 3]],
    ...               leaders=[0, 1, 2])
    >>> f.n, f.d, f.m, f.followers.tolist()
    (4, 2, 5, [3])
    >>> sorted(f.neighbors(3))
    [0, 1, 2]
    """

    nominal: NDArray[np.float64]
    edges: NDArray[np.int64]
    leaders: NDArray[np.int64]
    stresses: NDArray[np.float64] | None = None
    sensing: NDArray[np.bool_] = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        r = as_nominal(self.nominal)
        n, d = r.shape
        e = as_edges(self.edges, n)
        lead = as_leaders(self.leaders, n, d)
        m = e.shape[0]
        if self.stresses is None:
            w = None
        else:
            w = as_finite_array(self.stresses, "stresses", ndim=1, error=FormationError)
            if w.shape != (m,):
                raise FormationError(
                    f"stresses must have one value per edge ({m}), got {w.size}", key="stresses"
                )
        if self.sensing is None:
            s = np.ones(m, dtype=bool)
        else:
            s = np.asarray(self.sensing)
            if s.shape != (m,) or s.dtype != bool:
                raise FormationError(f"sensing must be {m} booleans, one per edge", key="sensing")
        adj = sp.coo_array((np.ones(e.shape[0]), (e[:, 0], e[:, 1])), shape=(n, n))
        n_comp, label = connected_components(adj, directed=False)
        if n_comp > 1:  # components in the order of their first agent, smallest first
            comps = sorted((np.flatnonzero(label == c).tolist() for c in range(n_comp)), key=len)
            raise FormationError(
                f"the graph is disconnected: {len(comps)} components, e.g. agents {comps[0]}",
                key="edges",
            )
        for name, val in (("nominal", r), ("edges", e), ("leaders", lead), ("stresses", w)):
            if val is not None:
                val.setflags(write=False)
            object.__setattr__(self, name, val)
        s.setflags(write=False)
        object.__setattr__(self, "sensing", s)

    @classmethod
    def from_parts(
        cls,
        nominal: ArrayLike,
        stress_edges: ArrayLike,
        leaders: ArrayLike,
        stresses: ArrayLike | None = None,
        sensing_edges: ArrayLike | None = None,
    ) -> Formation:
        """Build from stress edges plus extra bearing-only (zero-stress) sensing edges.

        This is the layout of scenario files: ``edges`` carry stresses (and bearings),
        ``sensing_edges`` only bearings.

        Examples
        --------
        >>> f = Formation.from_parts([[0, 0], [1, 0], [0, 1], [1, 1]],
        ...                          [[0, 1], [0, 2], [1, 3], [2, 3]], [0, 1, 2],
        ...                          sensing_edges=[[0, 3]])
        >>> f.m, f.sensing.tolist()
        (5, [True, True, True, True, True])
        """
        r = as_nominal(nominal)
        e = as_edges(stress_edges, r.shape[0])
        extra = (
            np.zeros((0, 2), dtype=np.int64)
            if sensing_edges is None
            else as_edges(sensing_edges, r.shape[0], name="sensing_edges", allow_empty=True)
        )
        all_edges = np.vstack([e, extra])
        if stresses is not None:
            w = as_finite_array(stresses, "stresses", ndim=1, error=FormationError)
            if w.shape != (e.shape[0],):
                raise FormationError(
                    f"stresses must have one value per edge ({e.shape[0]}), got {w.size}",
                    key="stresses",
                )
            stresses = np.concatenate([w, np.zeros(extra.shape[0])])
        # as_edges on the union reports a sensing edge that repeats a stress edge
        try:
            as_edges(all_edges, r.shape[0])
        except FormationError as exc:
            k = exc.key[1] if exc.key is not None and len(exc.key) > 1 else None
            key = ("sensing_edges",) if not isinstance(k, int) else ("sensing_edges", k - len(e))
            raise FormationError(f"sensing_edges: {exc}", key=key) from None
        return cls(r, all_edges, leaders, stresses, np.ones(all_edges.shape[0], dtype=bool))

    # ------------------------------------------------------------------ sizes and index sets
    @property
    def n(self) -> int:
        """Number of agents."""
        return int(self.nominal.shape[0])

    @property
    def d(self) -> int:
        """Spatial dimension (2 or 3)."""
        return int(self.nominal.shape[1])

    @property
    def m(self) -> int:
        """Number of edges."""
        return int(self.edges.shape[0])

    @cached_property
    def followers(self) -> NDArray[np.int64]:
        """Follower indices, ascending (the order of every ``ff`` block)."""
        mask = np.ones(self.n, dtype=bool)
        mask[self.leaders] = False
        return np.flatnonzero(mask).astype(np.int64)

    @cached_property
    def is_leader(self) -> NDArray[np.bool_]:
        """Boolean mask over agents."""
        mask = np.zeros(self.n, dtype=bool)
        mask[self.leaders] = True
        return mask

    @property
    def n_l(self) -> int:
        """Number of leaders."""
        return int(self.leaders.size)

    @property
    def n_f(self) -> int:
        """Number of followers."""
        return self.n - self.n_l

    # ------------------------------------------------------------------ graph structure
    @cached_property
    def incidence(self) -> sp.csr_array:
        """Incidence matrix H (m×n), sparse: H[k, i] = -1 (tail), H[k, j] = +1 (head).

        With this orientation H p gives e_k = p_j - p_i (the paper's e_ij).
        """
        m = self.m
        rows = np.repeat(np.arange(m), 2)
        cols = self.edges.ravel()
        vals = np.tile([-1.0, 1.0], m)
        return sp.csr_array((vals, (rows, cols)), shape=(m, self.n))

    def neighbors(self, i: int, *, kind: str = "all") -> list[int]:
        """Neighbour set N_i (``kind="all"``), N_i^l (``"leaders"``) or N_i^f (``"followers"``)."""
        if not 0 <= i < self.n:
            raise FormationError(f"agent {i} out of range 0..{self.n - 1}", key="i")
        e = self.edges
        nb = np.concatenate([e[e[:, 0] == i, 1], e[e[:, 1] == i, 0]])
        if kind == "leaders":
            nb = nb[self.is_leader[nb]]
        elif kind == "followers":
            nb = nb[~self.is_leader[nb]]
        elif kind != "all":
            raise FormationError(
                f"kind must be 'all', 'leaders' or 'followers', got {kind!r}", key="kind"
            )
        return sorted(int(j) for j in nb)

    @property
    def stress_edges(self) -> NDArray[np.int64]:
        """Edges with a nonzero stress (empty if stresses are not set)."""
        if self.stresses is None:
            return np.zeros((0, 2), dtype=np.int64)
        return self.edges[self.stresses != 0]

    @property
    def sensing_edges(self) -> NDArray[np.int64]:
        """Edges that carry a bearing measurement."""
        return self.edges[self.sensing]

    def with_stresses(self, stresses: ArrayLike) -> Formation:
        """A copy with the given per-edge stresses."""
        return Formation(self.nominal, self.edges, self.leaders, stresses, self.sensing)

    def require_stresses(self) -> NDArray[np.float64]:
        """The stresses, or a :class:`FormationError` saying they must be designed first."""
        if self.stresses is None:
            raise FormationError(
                "this formation has no stresses yet: give them or run design_stress()"
            )
        return self.stresses

    # ------------------------------------------------------------------ networkx
    def to_networkx(self) -> nx.Graph:
        """Graph with node attributes ``pos``, ``leader`` and edge attributes ``stress``,
        ``sensing``."""
        import networkx as nx

        g = nx.Graph()
        for i in range(self.n):
            g.add_node(i, pos=self.nominal[i].copy(), leader=bool(self.is_leader[i]))
        w = self.stresses if self.stresses is not None else np.full(self.m, np.nan)
        for k, (i, j) in enumerate(self.edges.tolist()):
            g.add_edge(i, j, stress=float(w[k]), sensing=bool(self.sensing[k]))
        return g

    @classmethod
    def from_networkx(cls, graph: nx.Graph, leaders: ArrayLike | None = None) -> Formation:
        """Inverse of :meth:`to_networkx`; nodes must be 0..n-1 with a ``pos`` attribute.

        ``leaders`` defaults to nodes whose ``leader`` attribute is true.  Edge attribute
        ``stress`` (NaN or missing means "not set") and ``sensing`` (default true) are read.
        """
        nodes = sorted(graph.nodes)
        if nodes != list(range(len(nodes))):
            raise FormationError("graph nodes must be the integers 0..n-1", key="graph")
        try:
            r = np.array([graph.nodes[i]["pos"] for i in nodes], dtype=float)
        except KeyError as exc:
            raise FormationError("every node needs a 'pos' attribute", key="graph") from exc
        if leaders is None:
            leaders = [i for i in nodes if graph.nodes[i].get("leader", False)]
        edges = [(int(i), int(j)) for i, j in graph.edges]
        ws = np.array([graph.edges[e].get("stress", np.nan) for e in edges], dtype=float)
        sens = np.array([bool(graph.edges[e].get("sensing", True)) for e in edges])
        stresses = None if np.isnan(ws).any() else ws
        return cls(r, edges, leaders, stresses, sens)

    def __repr__(self) -> str:
        state = "designed" if self.stresses is not None else "no stresses"
        return (
            f"Formation(n={self.n}, d={self.d}, m={self.m}, leaders={self.leaders.tolist()}, "
            f"{state})"
        )
