"""Plant ``unicycle``: the 2-D unicycle of Remark rema:2D in heading-vector form.

State ``(x, y, hx, hy)`` with h = [cos θ, sin θ]: ṗ = v h, ḣ = ω h^⊥ (θ̇ = ω), renormalised to
|h| = 1 after every step, so the compiled loop needs no trigonometry.  Inputs: speed v and
turn rate ω (``INPUT = "unicycle"``); the speed is an input, so the stall check (v ≤ v_min)
is made on the command at the step start.  See ``docs/architecture.md``.
"""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ._common import PlantConfigBase
from .template import EVENT_NONE, EVENT_STALL

KIND = "unicycle"
DIM = 2
INPUT = "unicycle"
STATE = ("x", "y", "hx", "hy")
INPUTS = ("v", "omega", "", "")
V_MIN = 0.0

_PX, _PY, _HX, _HY = (STATE.index(c) for c in ("x", "y", "hx", "hy"))


class Config(PlantConfigBase):
    """``[plant] kind = "unicycle"`` (the airframe keys are accepted and unused)."""

    kind: Literal["unicycle"] = Field(
        default="unicycle", description='"unicycle": the 2-D unicycle.'
    )


class UnicycleParams(NamedTuple):
    """No parameters: the unicycle has none."""


Params = UnicycleParams


def params(config: Config) -> UnicycleParams:
    """Parameters of the compiled kernels (none)."""
    return UnicycleParams()


def initial_state(
    positions: NDArray, headings: NDArray, speeds: NDArray | None
) -> NDArray[np.float64]:
    """(B, n_f, 4) from positions (B, n_f, 2) and headings θ (B, n_f) [rad]."""
    X = np.zeros((*positions.shape[:2], len(STATE)))
    X[..., [_PX, _PY]] = positions
    X[..., _HX] = np.cos(headings)
    X[..., _HY] = np.sin(headings)
    return X


def result_variables(
    recX: NDArray, recU: NDArray, star: tuple[NDArray, NDArray, NDArray],
    followers: NDArray, stopped: NDArray, speed: NDArray, vel: NDArray, config: Config,
) -> dict[str, tuple[NDArray, dict[str, Any]]]:  # fmt: skip
    """Heading θ, turn rate ω and the signed speed command v of every agent."""
    fol = followers
    v_star, a_star = star[1], star[2]
    B, R = recX.shape[:2]
    n = v_star.shape[1]
    theta = np.broadcast_to(np.arctan2(v_star[..., 1], v_star[..., 0]), (B, R, n)).copy()
    theta[:, :, fol] = np.arctan2(recX[..., _HY], recX[..., _HX])
    omega = np.zeros((B, R, n))
    sp2 = np.maximum((v_star**2).sum(-1), 1e-300)
    omega[:] = (v_star[..., 0] * a_star[..., 1] - v_star[..., 1] * a_star[..., 0]) / sp2
    omega[:, :, fol] = recU[..., 1]
    theta[stopped] = np.nan
    omega[stopped] = np.nan
    vcmd = speed.copy()
    vcmd[:, :, fol] = recU[..., 0]
    vcmd[stopped] = np.nan
    return {
        "heading": (theta, {"units": "rad", "long_name": "heading θ_i"}),
        "turn_rate": (omega, {"units": "rad/s", "long_name": "input ω_i"}),
        "speed_command": (vcmd, {"units": "m/s", "long_name": "input v_i = h_i·q_i (signed)"}),
    }


def record_velocity(recX: NDArray, recU: NDArray) -> NDArray:
    """ṗ = v h of the recorded followers, (B, R, n_f, 2)."""
    return recU[..., 0:1] * recX[..., _HX : _HY + 1]


@kernel
def kinematics(X, followers, P, VEL, H, SPD):
    """Positions and headings; the velocity depends on the command (written by ``rates``)."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
            _kinematics_of(X, k, a, 0, P, H)
            continue
        for b in range(B):
            _kinematics_of(X, k, a, b, P, H)


@inline
def _kinematics_of(X, k, a, b, P, H):
    """:func:`kinematics` of follower k (agent a) in run b."""
    P[a, 0, b] = X[k, _PX, b]
    P[a, 1, b] = X[k, _PY, b]
    H[a, 0, b] = X[k, _HX, b]
    H[a, 1, b] = X[k, _HY, b]


@inline
def _rates_of(X, CMD, a, k, b, VEL, dX, U):
    """:func:`rates` of follower ``k`` (agent ``a``) in run ``b``."""
    hx = X[k, _HX, b]
    hy = X[k, _HY, b]
    v = CMD[k, 0, b]
    om = CMD[k, 1, b]
    VEL[a, 0, b] = v * hx
    VEL[a, 1, b] = v * hy
    dX[k, _PX, b] = v * hx
    dX[k, _PY, b] = v * hy
    dX[k, _HX, b] = -om * hy  # ḣ = ω h^⊥  (θ̇ = ω with h = [cos θ, sin θ])
    dX[k, _HY, b] = om * hx
    U[k, 0, b] = v
    U[k, 1, b] = om
    U[k, 2, b] = 0.0
    U[k, 3, b] = 0.0


@kernel
def rates(X, CMD, followers, par, VEL, dX, U, want_u):
    """ṗ = v h, ḣ = ω h^⊥ under CMD = (v, ω); U = (v, ω, 0, 0)."""
    B = X.shape[2]
    if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for k in range(followers.shape[0]):
            _rates_of(X, CMD, followers[k], k, 0, VEL, dX, U)
        return
    for k in range(followers.shape[0]):
        a = followers[k]
        for b in range(B):
            _rates_of(X, CMD, a, k, b, VEL, dX, U)


@kernel
def project(X):
    """Keep h on the unit circle."""
    nf, _, B = X.shape
    for k in range(nf):
        for b in range(B):
            hx = X[k, _HX, b]
            hy = X[k, _HY, b]
            nrm = np.sqrt(hx * hx + hy * hy)  # not ** 2: a power routine to compile
            if nrm > 0.0:
                X[k, _HX, b] /= nrm
                X[k, _HY, b] /= nrm


@inline
def start_event(U, k, b, vmin, sin_amax):
    """Stall: the commanded speed at the step start is at or below v_min."""
    return EVENT_STALL if U[k, 0, b] <= vmin else EVENT_NONE


@inline
def end_event(X, U, k, b, vmin, sin_amax):
    """None (the stall is checked on the command at the step start)."""
    return EVENT_NONE
