"""Formation mathematics: graph, stress matrix, stress design, bearing Laplacian.

Pure math, no time loop.  See ``docs/paper-map.md`` for the equation each function implements.
"""

from .bearing import (
    BearingLaplacian,
    bearing_laplacian,
    bearing_laplacian_ff,
    bearing_localizability,
    bearings,
    block_index,
    localize_static,
    projections,
)
from .design import StressDesign, design_stress, equilibrium_stress_basis
from .examples import circuit_formation, paper_2d_formation, paper_3d_formation
from .graph import Formation
from .stress import (
    check_assumption1,
    stress_blocks,
    stress_matrix,
    stress_matrix_sparse,
    target_followers,
)

__all__ = [
    "BearingLaplacian",
    "Formation",
    "StressDesign",
    "bearing_laplacian",
    "bearing_laplacian_ff",
    "bearing_localizability",
    "bearings",
    "block_index",
    "check_assumption1",
    "circuit_formation",
    "design_stress",
    "equilibrium_stress_basis",
    "localize_static",
    "paper_2d_formation",
    "paper_3d_formation",
    "projections",
    "stress_blocks",
    "stress_matrix",
    "stress_matrix_sparse",
    "target_followers",
]
