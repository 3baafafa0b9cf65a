"""Plant ``sixstate``: the fixed-wing point mass of eq. 3d_unicycle (thrust, lift, bank).

State ``(x, y, z, v, alpha, beta)``.  It accepts the virtual inputs (τ, ω)
(``INPUT = "fixedwing"``) and converts them to (T, L, ϱ) by eqs. 3D_Trans1-3 with the
airframe — the conversion an autopilot makes on board —, clips them to ``[plant.envelope]``
when one is set (docs/envelope.md), and integrates eq. 3d_unicycle.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ..envelope import apply_envelope
from ..fixedwing import fixedwing_rates, heading_from_angles, virtual_to_real
from ._common import (
    FIXEDWING_INPUTS,
    FixedWingConfig,
    FixedWingParams,
    fixedwing_params,
    fixedwing_result_variables,
    fixedwing_start_event,
    record_inputs,
)
from .template import EVENT_NONE, EVENT_SINGULAR, EVENT_STALL

KIND = "sixstate"
DIM = 3
INPUT = "fixedwing"
STATE = ("x", "y", "z", "v", "alpha", "beta")
#: the flown (clipped) inputs, then the demanded ones and the saturation bits (docs/envelope.md)
INPUTS = FIXEDWING_INPUTS
V_MIN = 3.0

_PX, _PY, _PZ, _V, _AL, _BE = (STATE.index(c) for c in STATE)


class Config(FixedWingConfig):
    """``[plant] kind = "sixstate"``: eq. 3d_unicycle with the airframe keys."""

    kind: Literal["sixstate"] = Field(
        default="sixstate",
        description='"sixstate": 3-D fixed-wing eq. 3d_unicycle driven by thrust, lift and bank.',
    )


class SixStateParams(FixedWingParams):  # type: ignore[misc,valid-type]
    """The fixed-wing parameters (:data:`~slaft.models.plants._common.FixedWingParams`) of
    this plant: a class of its own, the type the compiled loop dispatches on."""

    __slots__ = ()


Params = SixStateParams


def params(config: Config) -> SixStateParams:
    """Mass, g, the drag constant and the envelope (the fixed-wing plants share them)."""
    return fixedwing_params(config, SixStateParams)


def initial_state(
    positions: NDArray, headings: NDArray, speeds: NDArray | None
) -> NDArray[np.float64]:
    """(B, n_f, 6) from positions, headings (α, β) (B, n_f, 2) and speeds (B, n_f)."""
    X = np.zeros((*positions.shape[:2], len(STATE)))
    X[..., _PX : _PZ + 1] = positions
    X[..., _V] = speeds
    X[..., _AL] = headings[..., 0]
    X[..., _BE] = headings[..., 1]
    return X


def record_velocity(recX: NDArray, recU: NDArray) -> NDArray:
    """ṗ = v h(α, β) of the recorded followers, (B, R, n_f, 3)."""
    al, be = recX[..., _AL], recX[..., _BE]
    h = np.stack([np.cos(al) * np.cos(be), np.cos(al) * np.sin(be), np.sin(al)], -1)
    return recX[..., _V : _V + 1] * h


#: Angles, thrust, lift, bank, load factor, τ and the envelope's demands and flags.
result_variables = fixedwing_result_variables


@kernel
def kinematics(X, followers, P, VEL, H, SPD):
    """Positions, headings h(α, β), speeds and velocities v h."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(3):
            for b in range(B):
                P[a, c, b] = X[k, _PX + c, b]
        for b in range(B):
            hx, hy, hz = heading_from_angles(X[k, _AL, b], X[k, _BE, b])
            v = X[k, _V, b]
            H[a, 0, b] = hx
            H[a, 1, b] = hy
            H[a, 2, b] = hz
            VEL[a, 0, b] = v * hx
            VEL[a, 1, b] = v * hy
            VEL[a, 2, b] = v * hz
            SPD[a, 0, b] = v


@kernel
def rates(X, CMD, followers, par, VEL, dX, U, want_u):
    """(τ, ω) → (T, L, ϱ) (eqs. 3D_Trans1-3), clipped to the envelope when one is set
    (docs/envelope.md), then eq. 3d_unicycle; U = :data:`INPUTS`."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        for b in range(B):
            v = X[k, _V, b]
            al = X[k, _AL, b]
            be = X[k, _BE, b]
            tau = CMD[k, 0, b]
            if par.enveloped:
                thrust, lift, bank, t_d, l_d, b_d, flags = apply_envelope(
                    v, al, be, tau, CMD[k, 1, b], CMD[k, 2, b], CMD[k, 3, b], par.mass, par.g,
                    par.drag, par,
                )  # fmt: skip
                if flags != 0:  # the τ of the inputs flown (eq. env_inverse)
                    tau = (thrust - par.drag * v * v) / par.mass - par.g * np.sin(al)
            else:
                thrust, lift, bank, _, _ = virtual_to_real(
                    v, al, be, tau, CMD[k, 1, b], CMD[k, 2, b], CMD[k, 3, b], par.mass, par.g,
                    par.drag,
                )  # fmt: skip
                t_d, l_d, b_d, flags = thrust, lift, bank, 0
            r0, r1, r2, r3, r4, r5 = fixedwing_rates(
                v, al, be, thrust, lift, bank, par.mass, par.g, par.drag
            )
            dX[k, _PX, b] = r0
            dX[k, _PY, b] = r1
            dX[k, _PZ, b] = r2
            dX[k, _V, b] = r3
            dX[k, _AL, b] = r4
            dX[k, _BE, b] = r5
            record_inputs(U, k, b, thrust, lift, bank, tau, t_d, l_d, b_d, flags)


@inline
def project(X):
    """Nothing to project (angles)."""


start_event = fixedwing_start_event  # none: the speed is a state, checked after the step


@inline
def end_event(X, U, k, b, vmin, sin_amax):
    """Stall (v ≤ v_min) or singular (|sin α| ≥ sin α_max)."""
    if X[k, _V, b] <= vmin:
        return EVENT_STALL
    if abs(np.sin(X[k, _AL, b])) >= sin_amax:
        return EVENT_SINGULAR
    return EVENT_NONE
