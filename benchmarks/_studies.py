"""The paper's two studies (docs/clarifications.md §9), built in code for the benchmarks.

Shared by ``naive.py`` and ``bench_sim.py`` so that both integrate exactly the same
formation, maneuver and initial conditions (the bundled scenario files are not used here).

- 2-D: unit hexagon, leaders 0, 1, 2; triangular-prism stress graph (9 edges, s = 2.3641/6)
  plus the bearing-only sensing edges 0-3 and 2-5; followers start collinear at x = -30 m
  heading +x with estimates off by ~10 m; k_δ = k_p = 1, dt = 0.01.
- 3-D: cube (±1)^3 plus its centre, leaders a tetrahedron of corners; 12 cube edges and
  8 spokes with stress 0.25, 4 body diagonals with -0.375; followers start on the target
  plus fixed offsets; matrix plant, full feedforward, k_v = 2, dt = 0.005.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slaft.control import ControllerConfig
from slaft.formation import Formation, paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import AffineManeuver, paper_2d_maneuver, paper_3d_maneuver
from slaft.sim import InitialConditions, SimConfig

__all__ = ["Study", "study_2d", "study_3d"]


@dataclass(frozen=True)
class Study:
    """Everything :func:`slaft.sim.simulate` needs for one study."""

    name: str
    formation: Formation
    maneuver: AffineManeuver
    initial: InitialConditions
    plant: str
    controller: ControllerConfig
    sim: SimConfig


# 2-D initial conditions of the followers 3, 4, 5 (collinear, heading +x)
P0_2D = np.array([[-30.0, -20.0], [-30.0, 0.0], [-30.0, 20.0]])
EST_OFFSET_2D = np.array([[8.0, -6.0], [-5.0, 7.0], [6.0, 6.0]])

# 3-D offsets of the followers 4..8 from their targets at t = 0
POS_OFFSET_3D = np.array([[5, -3, 2], [-4, 4, -2], [3, 3, 3], [-3, -5, 1], [2, -2, -4]], float)
EST_OFFSET_3D = np.array([[6, -3, 2], [-4, 5, -2], [3, 3, -5], [-3, -5, 4], [5, -2, -4]], float)


def formation_2d() -> Formation:
    """Hexagon, prism stress graph plus the two extra sensing edges (docs/clarifications.md §9)."""
    return paper_2d_formation()


def formation_3d() -> Formation:
    """Cube plus centre, tetrahedron leaders (docs/clarifications.md §9)."""
    return paper_3d_formation()


def study_2d(t_end: float = 170.0, dt: float = 0.01, record_interval: float = 0.1) -> Study:
    """The 2-D study (unicycle, eq. 2D_LAF with the 'desired' heading feedforward)."""
    ic = InitialConditions(
        positions=P0_2D, estimates=P0_2D + EST_OFFSET_2D, headings=[0.0, 0.0, 0.0]
    )
    return Study(
        "paper-2d", formation_2d(), paper_2d_maneuver(), ic, "unicycle", ControllerConfig(),
        SimConfig(t_end=t_end, dt=dt, record_interval=record_interval),
    )  # fmt: skip


def study_3d(t_end: float = 170.0, dt: float = 0.005, record_interval: float = 0.1) -> Study:
    """The 3-D study (matrix plant, eq. SLAF_ori with full feedforward, k_v = 2)."""
    f = formation_3d()
    man = paper_3d_maneuver()
    ic = InitialConditions.from_target(
        f, man, position_offset=POS_OFFSET_3D, estimate_offset=EST_OFFSET_3D
    )
    ctrl = ControllerConfig(scheme="slaft", k_v=2, feedforward="full")
    return Study(
        "paper-3d", f, man, ic, "matrix", ctrl,
        SimConfig(t_end=t_end, dt=dt, record_interval=record_interval),
    )  # fmt: skip


def perturbed_initial_2d(batch: int, std: float = 2.0, seed: int = 0) -> InitialConditions:
    """``batch`` 2-D initial conditions: positions + N(0, std²) per coordinate (seeded).

    The estimates keep the study's offsets from the (perturbed) positions; headings +x.
    """
    rng = np.random.default_rng(seed)
    pos = P0_2D + std * rng.standard_normal((batch, *P0_2D.shape))
    return InitialConditions(
        positions=pos, estimates=pos + EST_OFFSET_2D, headings=np.zeros((batch, P0_2D.shape[0]))
    )
