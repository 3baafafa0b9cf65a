"""Plants: the fixed-wing 6-state model (eq. 3d_unicycle), its matrix form
(eq. 3D_unicycle_matrix), the conversion (τ, ω) → (T, L, ϱ) (eqs. 3D_Trans1-3, done as in
docs/clarifications.md §3), the 2-D unicycle (Remark rema:2D) and the airframe (mass, drag).

Scalar ``@njit`` kernels (one agent, callable from the engine's compiled loop):
:func:`fixedwing_rates`, :func:`virtual_to_real`, :func:`matrix_rates`,
:func:`unicycle_rates`, :func:`heading_from_angles`, :func:`angles_from_heading`,
:func:`load_factor`. Numpy-vectorised reference classes: :class:`FixedWingPointMass`,
:class:`FixedWingMatrixModel`, :class:`Unicycle2D`, and :func:`virtual_to_real_array`.

Frame: x east/forward, y north/left, z up; α flight-path angle (positive up); β heading from
+x toward +y. SI units.
"""

from .airframe import Airframe
from .fixedwing import (
    ALPHA_SINGULAR,
    FixedWingMatrixModel,
    FixedWingPointMass,
    angles_from_heading,
    fixedwing_rates,
    heading_from_angles,
    load_factor,
    matrix_rates,
    virtual_to_real,
    virtual_to_real_array,
)
from .unicycle import Unicycle2D, unicycle_rates

__all__ = [
    "ALPHA_SINGULAR",
    "Airframe",
    "FixedWingMatrixModel",
    "FixedWingPointMass",
    "Unicycle2D",
    "angles_from_heading",
    "fixedwing_rates",
    "heading_from_angles",
    "load_factor",
    "matrix_rates",
    "unicycle_rates",
    "virtual_to_real",
    "virtual_to_real_array",
]
