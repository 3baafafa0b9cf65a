"""The paper's two formations, reconstructed (docs/clarifications.md §9).

The 2-D one reproduces both printed spectra exactly; the 3-D one is a substitute (the printed
3-D spectra do not pin the graph down).
"""

from __future__ import annotations

import itertools

import numpy as np

from .graph import Formation

__all__ = ["PAPER_2D_STRESS_SCALE", "circuit_formation", "paper_2d_formation", "paper_3d_formation"]

#: s of docs/clarifications.md §9: stresses s·(+2, +1, -1) give
#: λ(Ω) = {0, 0, 0, 0.788, 2.3641, 2.3641}.
PAPER_2D_STRESS_SCALE = 2.3641 / 6


def paper_2d_formation(*, sensing_edges: bool = True) -> Formation:
    """2-D study: regular hexagon, triangular-prism stress graph (Section 4, Fig. 2D_Topology).

    Leaders (paper's 1, 2, 3 → 0, 1, 2) at 60°, 0°, -60°; followers (4, 5, 6 → 3, 4, 5) at
    -120°, 180°, 120° on the unit circle.  Nine stress edges: leader triangle, follower
    triangle and three rungs.  ``sensing_edges=True`` adds the zero-stress bearing edges 1-4
    and 3-6 (0-based [0, 3], [2, 5]) without which L_Bff(p*(t)) is singular for every target
    (the rungs stay parallel under any affine map, docs/clarifications.md §9).

    Examples
    --------
    >>> from slaft.formation import stress_matrix
    >>> np.linalg.eigvalsh(stress_matrix(paper_2d_formation()))[3:].round(4).tolist()
    [0.788, 2.3641, 2.3641]
    """
    ang = np.deg2rad([60, 0, -60, -120, 180, 120])
    r = np.c_[np.cos(ang), np.sin(ang)]
    edges = [[0, 1], [1, 2], [3, 4], [4, 5], [2, 3], [0, 5], [0, 2], [3, 5], [1, 4]]
    w = PAPER_2D_STRESS_SCALE * np.array([2, 2, 2, 2, 1, 1, -1, -1, -1], dtype=float)
    extra = [[0, 3], [2, 5]] if sensing_edges else None
    return Formation.from_parts(r, edges, [0, 1, 2], w, sensing_edges=extra)


def paper_3d_formation() -> Formation:
    """3-D study substitute: unit cube corners plus centre, 4 tetrahedral leaders.

    docs/clarifications.md §9.

    Leaders (1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1) are agents 0-3; the other corners 4-7,
    the centre 8.  24 edges: 12 cube edges and 8 centre spokes with stress 0.25, 4 body
    diagonals with -0.375.  Ω ⪰ 0, rank 5, Ω_ff ≻ 0.

    Examples
    --------
    >>> from slaft.formation import check_assumption1
    >>> check_assumption1(paper_3d_formation()).ok
    True
    """
    corners = [tuple(c) for c in itertools.product([1.0, -1.0], repeat=3)]
    leaders = [(1.0, 1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0)]
    others = [c for c in corners if c not in leaders]
    r = np.array([*leaders, *others, (0.0, 0.0, 0.0)])
    edges, w = [], []
    for i, j in itertools.combinations(range(8), 2):
        l1 = np.abs(r[i] - r[j]).sum()
        if l1 == 2:
            edges.append([i, j])
            w.append(0.25)
        elif l1 == 6:
            edges.append([i, j])
            w.append(-0.375)
    for i in range(8):
        edges.append([i, 8])
        w.append(0.25)
    return Formation(r, edges, [0, 1, 2, 3], w)


def circuit_formation(
    n: int,
    d: int = 3,
    *,
    spacing: float = 20.0,
    circuits_per_agent: int = 3,
    neighbourhood: int | None = None,
    jitter: float = 0.15,
    seed: int = 0,
) -> Formation:
    """A valid formation of any size without an SDP: a sum of local (d+2)-point circuits.

    Points: a jittered cubic (square) lattice.  For every agent k, ``circuits_per_agent``
    times, d+1 agents are drawn among its ``neighbourhood`` nearest ones; the d+2 points are
    affinely dependent with coefficients ω (Σ ω_i = 0, Σ ω_i r_i = 0), unique up to scale,
    and ω ωᵀ is a PSD equilibrium stress matrix of rank 1 on the complete graph of the
    circuit.  Their sum Ω is an equilibrium stress and Ω ⪰ 0; the overlapping circuits tie
    every agent to its neighbourhood so that generically rank Ω = n-d-1.  Leaders: d+1
    agents at extreme corners of the lattice.  About ``circuits_per_agent · (d+2)(d+1)/2 · n``
    short edges, all carrying bearings.  λ_min(Ω_ff) falls with n (like a bi-Laplacian), so
    large instances track slowly: meant for scaling studies and as a swarm example.

    Parameters
    ----------
    n : int
        Number of agents (≥ 2(d+2)).
    d : int
        Dimension, 2 or 3.
    spacing : float
        Lattice spacing [m].
    circuits_per_agent : int
        Circuits started at each agent.
    neighbourhood : int, optional
        Candidates for a circuit (default 3(d+1) nearest agents).
    jitter : float
        Uniform jitter as a fraction of the spacing (makes the points generic).
    seed : int
        Seed of the jitter and the draws.

    Examples
    --------
    >>> from slaft.formation import check_assumption1
    >>> f = circuit_formation(40, 3)
    >>> check_assumption1(f).ok, f.n
    (True, 40)
    """
    from scipy.spatial import cKDTree

    from ..errors import FormationError

    if d not in (2, 3) or n < 2 * (d + 2) or circuits_per_agent < 1:
        raise FormationError(
            f"circuit_formation needs d in (2, 3), n ≥ {2 * (d + 2)} and circuits_per_agent ≥ 1"
        )
    side = int(np.ceil(n ** (1.0 / d)))
    grid = np.array(list(itertools.product(range(side), repeat=d)), dtype=float)[:n]
    rng = np.random.default_rng(seed)
    r = grid + jitter * rng.uniform(-1.0, 1.0, (n, d))
    near = min(n - 1, neighbourhood or 3 * (d + 1))
    _, nb = cKDTree(r).query(r, k=near + 1)
    w = d + 2
    pick = np.argsort(rng.random((n, circuits_per_agent, near)), axis=-1)[..., : d + 1]
    others = np.take_along_axis(
        np.broadcast_to(nb[:, None, 1:], (n, circuits_per_agent, near)), pick, axis=-1
    )
    own = np.broadcast_to(np.arange(n)[:, None, None], (n, circuits_per_agent, 1))
    win = np.concatenate([own, others], axis=-1).reshape(-1, w)
    aug = np.concatenate([r[win], np.ones((win.shape[0], w, 1))], axis=2)  # (K, d+2, d+1)
    _, _, vt = np.linalg.svd(np.swapaxes(aug, 1, 2))  # ω: left null vector of [r 1]
    omega = vt[:, -1, :]
    ii, jj = np.triu_indices(w, 1)
    ei, ej = win[:, ii].ravel(), win[:, jj].ravel()
    val = -(omega[:, ii] * omega[:, jj]).ravel()  # ϖ_ij = -Ω_ij
    key = np.minimum(ei, ej) * n + np.maximum(ei, ej)
    uniq, inv = np.unique(key, return_inverse=True)
    stresses = np.bincount(inv.ravel(), weights=val, minlength=uniq.size)
    edges = np.stack([uniq // n, uniq % n], axis=1)
    c = r - r.mean(axis=0)
    dirs = np.array(list(itertools.product([1.0, -1.0], repeat=d)))
    # d+1 corners of a simplex inscribed in the lattice's bounding box
    simplex = dirs[[0, 3, 5, 6]] if d == 3 else dirs[[0, 1, 2]]
    leaders = sorted({int(np.argmax(c @ s)) for s in simplex})
    return Formation(c * spacing, edges, leaders, stresses)
