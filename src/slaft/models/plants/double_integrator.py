"""Plant ``double-integrator``: p̈_i = u_i in 3-D, the point mass of the affine-formation
literature (docs/architecture.md, "Adding a component").

State ``(x, y, z, vx, vy, vz)``; the command kind is ``"acceleration"``:
``CMD[k] = (u_x, u_y, u_z, 0)``.  With ``max_accel`` the command is clipped to that norm
(its direction kept).  A double integrator can hover: it has no stall, and its heading is
its velocity's direction (zero at rest).  The recorded inputs are the acceleration flown.
"""

from __future__ import annotations

import math
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ._common import PlantConfigBase
from .template import EVENT_NONE

KIND = "double-integrator"
DIM = 3
INPUT = "acceleration"
STATE = ("x", "y", "z", "vx", "vy", "vz")
INPUTS = ("ax", "ay", "az")
V_MIN = 0.0

_PX, _PY, _PZ, _VX, _VY, _VZ = (STATE.index(c) for c in STATE)


class Config(PlantConfigBase):
    """``[plant] kind = "double-integrator"`` (the airframe keys are accepted and unused)."""

    kind: Literal["double-integrator"] = Field(
        default="double-integrator", description='"double-integrator": p̈ = u (3-D).'
    )
    max_accel: float | None = Field(
        default=None,
        gt=0,
        description="Largest acceleration ‖u‖ flown [m/s²] (the command is scaled down to "
        "it). Default: none.",
    )


class DoubleIntegratorParams(NamedTuple):
    """The acceleration limit (inf: none)."""

    max_accel: float


Params = DoubleIntegratorParams


def params(config: Config) -> DoubleIntegratorParams:
    """Parameters of the compiled kernels."""
    return DoubleIntegratorParams(math.inf if config.max_accel is None else config.max_accel)


def initial_state(
    positions: NDArray, headings: NDArray, speeds: NDArray | None
) -> NDArray[np.float64]:
    """(B, n_f, 6): velocity v (cos α cos β, cos α sin β, sin α) from headings (α, β)
    (B, n_f, 2) and speeds (B, n_f)."""
    al, be = headings[..., 0], headings[..., 1]
    v = np.zeros(positions.shape[:2]) if speeds is None else speeds
    X = np.zeros((*positions.shape[:2], len(STATE)))
    X[..., _PX : _PZ + 1] = positions
    X[..., _VX] = v * np.cos(al) * np.cos(be)
    X[..., _VY] = v * np.cos(al) * np.sin(be)
    X[..., _VZ] = v * np.sin(al)
    return X


def record_velocity(recX: NDArray, recU: NDArray) -> NDArray:
    """The velocity columns of the record, (B, R, n_f, 3)."""
    return recX[..., _VX : _VZ + 1].copy()


def result_variables(
    recX: NDArray, recU: NDArray, star: tuple[NDArray, NDArray, NDArray],
    followers: NDArray, stopped: NDArray, speed: NDArray, vel: NDArray, config: Config,
) -> dict[str, tuple[NDArray, dict[str, Any]]]:  # fmt: skip
    """‖u_i‖ flown (leaders: ‖p̈_i*‖)."""
    a_star = star[2]
    B, R = recX.shape[:2]
    acc = np.broadcast_to(np.linalg.norm(a_star, axis=-1), (B, R, a_star.shape[1])).copy()
    acc[:, :, followers] = np.linalg.norm(recU, axis=-1)
    acc[stopped] = np.nan
    return {"acceleration": (acc, {"units": "m/s²", "long_name": "input ‖u_i‖"})}


@kernel
def kinematics(X, followers, P, VEL, H, SPD):
    """Positions, velocities, speeds and unit headings v/‖v‖ (zero at rest)."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for b in range(B):
            vx = X[k, _VX, b]
            vy = X[k, _VY, b]
            vz = X[k, _VZ, b]
            s = np.sqrt(vx * vx + vy * vy + vz * vz)
            inv = 1.0 / s if s > 0.0 else 0.0
            P[a, 0, b] = X[k, _PX, b]
            P[a, 1, b] = X[k, _PY, b]
            P[a, 2, b] = X[k, _PZ, b]
            VEL[a, 0, b] = vx
            VEL[a, 1, b] = vy
            VEL[a, 2, b] = vz
            H[a, 0, b] = vx * inv
            H[a, 1, b] = vy * inv
            H[a, 2, b] = vz * inv
            SPD[a, 0, b] = s


@kernel
def rates(X, CMD, followers, par, VEL, dX, U, want_u):
    """ṗ = v, v̇ = u (scaled to ``max_accel``); U = u flown."""
    B = X.shape[2]
    lim = par.max_accel
    for k in range(followers.shape[0]):
        for b in range(B):
            ux = CMD[k, 0, b]
            uy = CMD[k, 1, b]
            uz = CMD[k, 2, b]
            nrm = np.sqrt(ux * ux + uy * uy + uz * uz)
            scale = lim / nrm if nrm > lim else 1.0
            ux *= scale
            uy *= scale
            uz *= scale
            dX[k, _PX, b] = X[k, _VX, b]
            dX[k, _PY, b] = X[k, _VY, b]
            dX[k, _PZ, b] = X[k, _VZ, b]
            dX[k, _VX, b] = ux
            dX[k, _VY, b] = uy
            dX[k, _VZ, b] = uz
            U[k, 0, b] = ux
            U[k, 1, b] = uy
            U[k, 2, b] = uz


@inline
def project(X):
    """Nothing to project (the state is flat)."""


@inline
def start_event(U, k, b, vmin, sin_amax):
    """None: a double integrator cannot stall."""
    return EVENT_NONE


@inline
def end_event(X, U, k, b, vmin, sin_amax):
    """None."""
    return EVENT_NONE
