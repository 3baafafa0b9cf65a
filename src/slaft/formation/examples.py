"""The paper's two formations, reconstructed (DESIGN §4).

The 2-D one reproduces both printed spectra exactly; the 3-D one is a substitute (the printed
3-D spectra do not pin the graph down).
"""

from __future__ import annotations

import itertools

import numpy as np

from .graph import Formation

__all__ = ["PAPER_2D_STRESS_SCALE", "paper_2d_formation", "paper_3d_formation"]

#: s of DESIGN §4: stresses s·(+2, +1, -1) give λ(Ω) = {0, 0, 0, 0.788, 2.3641, 2.3641}.
PAPER_2D_STRESS_SCALE = 2.3641 / 6


def paper_2d_formation(*, sensing_edges: bool = True) -> Formation:
    """2-D study: regular hexagon, triangular-prism stress graph (Section 4, Fig. 2D_Topology).

    Leaders (paper's 1, 2, 3 → 0, 1, 2) at 60°, 0°, -60°; followers (4, 5, 6 → 3, 4, 5) at
    -120°, 180°, 120° on the unit circle.  Nine stress edges: leader triangle, follower
    triangle and three rungs.  ``sensing_edges=True`` adds the zero-stress bearing edges 1-4
    and 3-6 (0-based [0, 3], [2, 5]) without which L_Bff(p*(t)) is singular for every target
    (the rungs stay parallel under any affine map, DESIGN §4).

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
    """3-D study substitute: unit cube corners plus centre, 4 tetrahedral leaders (DESIGN §4).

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
