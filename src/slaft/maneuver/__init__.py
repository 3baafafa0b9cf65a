"""Affine target formations ``p_i*(t) = A(t) r_i + b(t)``: staged (:class:`AffineManeuver`) or
led by the leaders' motion (:class:`LeaderManeuver`), with feasibility checks.

Def. 1 (definition:target_formation) of the paper, corrected as in docs/clarifications.md §1
(``p* = (I_n ⊗ A) r + 1_n ⊗ b``). Pure math of time; imports only :mod:`slaft.errors`,
:mod:`slaft._validate`, :mod:`slaft._jit` (and numpy, scipy, numba: the staged evaluation is
compiled, :mod:`slaft.maneuver.compiled`).

Examples
--------
>>> import numpy as np
>>> from slaft.maneuver import AffineManeuver, Rotation, Translation
>>> m = AffineManeuver(2, cruise_velocity=(15.0, 0.0),
...                    stages=[Rotation(0.0, 20.0, np.pi / 4), Translation(10.0, 30.0, (0, 40))])
>>> m.stage_windows()
[('rotation', 0.0, 20.0), ('translation', 10.0, 30.0)]
>>> st = m.evaluate([0.0, 30.0])
>>> st.A.shape, st.b[1].tolist()
((2, 2, 2), [450.0, 40.0])
"""

from __future__ import annotations

from .feasibility import FeasibilityReport, feasibility
from .leaders import LeaderManeuver, LeaderStage
from .plan import (
    AffineManeuver,
    AffineState,
    Maneuver,
    paper_2d_maneuver,
    paper_3d_maneuver,
    smoothstep,
)
from .stages import Rotation, Scaling, Shear, Stage, Translation

__all__ = [
    "AffineManeuver",
    "AffineState",
    "FeasibilityReport",
    "LeaderManeuver",
    "LeaderStage",
    "Maneuver",
    "Rotation",
    "Scaling",
    "Shear",
    "Stage",
    "Translation",
    "feasibility",
    "paper_2d_maneuver",
    "paper_3d_maneuver",
    "smoothstep",
]
