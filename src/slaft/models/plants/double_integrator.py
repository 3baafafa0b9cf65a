"""Plant ``double-integrator``: p̈_i = u_i in 2-D and 3-D, the point mass of the
affine-formation literature (docs/architecture.md, "Adding a component").

A plant of several dimensions (``DIMS``): :func:`variant` gives the plant of dimension d,
with the whole contract of :mod:`slaft.models.plants.template` (``DIM = d``).  State
``(x, y[, z], vx, vy[, vz])``; the command kind is ``"acceleration"``: ``CMD[k] = (u, 0)``
(2-D: ``u_z`` unused).  With ``max_accel`` the command is clipped to that norm (its direction
kept).  A double integrator can hover: it has no stall, and its heading is its velocity's
direction (zero at rest).  The recorded inputs are the acceleration flown.  The kernels are
written once for any d and specialised per dimension (d a compile-time constant).
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ._common import PlantConfigBase
from .template import EVENT_NONE

KIND = "double-integrator"
DIMS = (2, 3)
INPUT = "acceleration"
V_MIN = 0.0


class Config(PlantConfigBase):
    """``[plant] kind = "double-integrator"`` (the airframe keys are accepted and unused)."""

    kind: Literal["double-integrator"] = Field(
        default="double-integrator", description='"double-integrator": p̈ = u (2-D and 3-D).'
    )
    max_accel: float | None = Field(
        default=None,
        gt=0,
        description="Largest acceleration ‖u‖ flown [m/s²] (the command is scaled down to "
        "it). Default: none.",
    )


class DoubleIntegrator2Params(NamedTuple):
    """The acceleration limit (inf: none), 2-D."""

    max_accel: float


class DoubleIntegrator3Params(NamedTuple):
    """The acceleration limit (inf: none), 3-D."""

    max_accel: float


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


# --- the kernels, for any d: position columns 0 .. d-1, velocity columns d .. 2d-1 ---------


@kernel
def _kinematics(X, followers, P, VEL, H, SPD, d):
    """Positions, velocities, speeds and unit headings v/‖v‖ (zero at rest)."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for b in range(B):
            v0 = X[k, d, b]
            s2 = v0 * v0
            for c in range(1, d):
                v = X[k, d + c, b]
                s2 += v * v
            s = np.sqrt(s2)
            inv = 1.0 / s if s > 0.0 else 0.0
            for c in range(d):
                v = X[k, d + c, b]
                P[a, c, b] = X[k, c, b]
                VEL[a, c, b] = v
                H[a, c, b] = v * inv
            SPD[a, 0, b] = s


@inline
def _rates(X, CMD, followers, par, dX, U, d):
    """ṗ = v, v̇ = u (scaled to ``max_accel``); U = u flown."""
    B = X.shape[2]
    lim = par.max_accel
    for k in range(followers.shape[0]):
        for b in range(B):
            u0 = CMD[k, 0, b]
            n2 = u0 * u0
            for c in range(1, d):
                u = CMD[k, c, b]
                n2 += u * u
            nrm = np.sqrt(n2)
            scale = lim / nrm if nrm > lim else 1.0
            for c in range(d):
                u = CMD[k, c, b] * scale
                dX[k, c, b] = X[k, d + c, b]
                dX[k, d + c, b] = u
                U[k, c, b] = u


@kernel
def kinematics_2(X, followers, P, VEL, H, SPD):
    """:func:`_kinematics` in 2-D."""
    _kinematics(X, followers, P, VEL, H, SPD, 2)


@kernel
def kinematics_3(X, followers, P, VEL, H, SPD):
    """:func:`_kinematics` in 3-D."""
    _kinematics(X, followers, P, VEL, H, SPD, 3)


@kernel
def rates_2(X, CMD, followers, par, VEL, dX, U, want_u):
    """:func:`_rates` in 2-D."""
    _rates(X, CMD, followers, par, dX, U, 2)


@kernel
def rates_3(X, CMD, followers, par, VEL, dX, U, want_u):
    """:func:`_rates` in 3-D."""
    _rates(X, CMD, followers, par, dX, U, 3)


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


# --- the plant of each dimension ------------------------------------------------------------


def _initial_state(
    d: int, positions: NDArray, headings: NDArray, speeds: NDArray | None
) -> NDArray[np.float64]:
    """(B, n_f, 2d): velocity v along the heading (2-D θ (B, n_f): (cos θ, sin θ); 3-D
    (α, β) (B, n_f, 2): (cos α cos β, cos α sin β, sin α)) at ``speeds`` (B, n_f); at rest
    without speeds (2-D ``InitialConditions.from_target`` gives none; a scenario file
    gives the target's)."""
    v = np.zeros(positions.shape[:2]) if speeds is None else speeds
    X = np.zeros((*positions.shape[:2], 2 * d))
    X[..., :d] = positions
    if d == 2:
        X[..., 2] = v * np.cos(headings)
        X[..., 3] = v * np.sin(headings)
    else:
        al, be = headings[..., 0], headings[..., 1]
        X[..., 3] = v * np.cos(al) * np.cos(be)
        X[..., 4] = v * np.cos(al) * np.sin(be)
        X[..., 5] = v * np.sin(al)
    return X


def _variant(d: int, params_class: type, kinematics: Any, rates: Any) -> ModuleType:
    def params(config: Config) -> Any:
        """Parameters of the compiled kernels."""
        return params_class(math.inf if config.max_accel is None else config.max_accel)

    def initial_state(
        positions: NDArray, headings: NDArray, speeds: NDArray | None
    ) -> NDArray[np.float64]:
        return _initial_state(d, positions, headings, speeds)

    def record_velocity(recX: NDArray, recU: NDArray) -> NDArray:
        """The velocity columns of the record, (B, R, n_f, d)."""
        return recX[..., d : 2 * d].copy()

    initial_state.__doc__ = _initial_state.__doc__
    m = ModuleType(__name__, f"Plant {KIND!r} in {d}-D (:func:`variant`).")
    vars(m).update(
        KIND=KIND, DIM=d, INPUT=INPUT, V_MIN=V_MIN, Config=Config, Params=params_class,
        STATE=("x", "y", "z")[:d] + ("vx", "vy", "vz")[:d], INPUTS=("ax", "ay", "az")[:d],
        params=params, initial_state=initial_state, record_velocity=record_velocity,
        result_variables=result_variables, kinematics=kinematics, rates=rates,
        project=project, start_event=start_event, end_event=end_event,
    )  # fmt: skip
    return m


_VARIANTS = {
    2: _variant(2, DoubleIntegrator2Params, kinematics_2, rates_2),
    3: _variant(3, DoubleIntegrator3Params, kinematics_3, rates_3),
}


def variant(d: int) -> ModuleType:
    """The plant of dimension ``d`` (one of :data:`DIMS`): the contract of
    :mod:`slaft.models.plants.template` with ``DIM = d``."""
    return _VARIANTS[d]
