"""Plant ``matrix``: the fixed-wing matrix model, eq. 3D_unicycle_matrix (3-D default).

State ``(x, y, z, hx, hy, hz, v)``: ṗ = v h, ḣ = ω × h, v̇ = τ, h renormalised after every
step.  Inputs are the virtual (τ, ω) (``INPUT = "fixedwing"``); the real thrust, lift and
bank (eqs. 3D_Trans1-3) are computed only at record steps, or at every evaluation when
``[plant.envelope]`` clips them (docs/envelope.md).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ..envelope import bank_limit, flown_virtual, flown_virtual_inline
from ..fixedwing import angles_from_heading, matrix_rates, virtual_to_real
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

KIND = "matrix"
DIM = 3
INPUT = "fixedwing"
STATE = ("x", "y", "z", "hx", "hy", "hz", "v")
#: the flown (clipped) inputs, then the demanded ones and the saturation bits (docs/envelope.md)
INPUTS = FIXEDWING_INPUTS
V_MIN = 3.0

_PX, _PY, _PZ, _HX, _HY, _HZ, _V = (STATE.index(c) for c in STATE)


class Config(FixedWingConfig):
    """``[plant] kind = "matrix"``: eq. 3D_unicycle_matrix with the airframe keys."""

    kind: Literal["matrix"] = Field(
        default="matrix", description='"matrix": 3-D fixed-wing, eq. 3D_unicycle_matrix.'
    )


class MatrixParams(FixedWingParams):  # type: ignore[misc,valid-type]
    """The fixed-wing parameters (:data:`~slaft.models.plants._common.FixedWingParams`) of
    this plant: a class of its own, the type the compiled loop dispatches on."""

    __slots__ = ()


Params = MatrixParams


def params(config: Config) -> MatrixParams:
    """Mass, g, the drag constant and the envelope (the fixed-wing plants share them)."""
    return fixedwing_params(config, MatrixParams)


def initial_state(
    positions: NDArray, headings: NDArray, speeds: NDArray | None
) -> NDArray[np.float64]:
    """(B, n_f, 7) from positions, headings (α, β) (B, n_f, 2) and speeds (B, n_f)."""
    al, be = headings[..., 0], headings[..., 1]
    X = np.zeros((*positions.shape[:2], len(STATE)))
    X[..., _PX : _PZ + 1] = positions
    X[..., _HX] = np.cos(al) * np.cos(be)
    X[..., _HY] = np.cos(al) * np.sin(be)
    X[..., _HZ] = np.sin(al)
    X[..., _V] = speeds
    return X


def record_velocity(recX: NDArray, recU: NDArray) -> NDArray:
    """ṗ = v h of the recorded followers, (B, R, n_f, 3)."""
    return recX[..., _V : _V + 1] * recX[..., _HX : _HZ + 1]


#: Angles, thrust, lift, bank, load factor, τ and the envelope's demands and flags.
result_variables = fixedwing_result_variables


@kernel
def kinematics(X, followers, P, VEL, H, SPD):
    """Positions, headings h, speeds v and velocities v h."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
            _kinematics_of(X, k, a, 0, P, VEL, H, SPD)
            continue
        for c in range(3):
            for b in range(B):
                P[a, c, b] = X[k, _PX + c, b]
                H[a, c, b] = X[k, _HX + c, b]
                VEL[a, c, b] = X[k, _V, b] * X[k, _HX + c, b]
        for b in range(B):
            SPD[a, 0, b] = X[k, _V, b]


@inline
def _kinematics_of(X, k, a, b, P, VEL, H, SPD):
    """:func:`kinematics` of follower k (agent a) in run b."""
    for c in range(3):
        P[a, c, b] = X[k, _PX + c, b]
        H[a, c, b] = X[k, _HX + c, b]
        VEL[a, c, b] = X[k, _V, b] * X[k, _HX + c, b]
    SPD[a, 0, b] = X[k, _V, b]


@inline
def _store(dX, k, b, r):
    """Follower k's rates ``r`` (eq. 3D_unicycle_matrix, :data:`STATE` order) of run b."""
    dX[k, _PX, b] = r[0]
    dX[k, _PY, b] = r[1]
    dX[k, _PZ, b] = r[2]
    dX[k, _HX, b] = r[3]
    dX[k, _HY, b] = r[4]
    dX[k, _HZ, b] = r[5]
    dX[k, _V, b] = r[6]


@inline
def _rates_of(X, CMD, k, b, dX):
    """Follower k's rates without an envelope (eq. 3D_unicycle_matrix) in run b."""
    _store(dX, k, b, matrix_rates(
        X[k, _HX, b], X[k, _HY, b], X[k, _HZ, b], X[k, _V, b], CMD[k, 0, b], CMD[k, 1, b],
        CMD[k, 2, b], CMD[k, 3, b],
    ))  # fmt: skip


@kernel
def rates(X, CMD, followers, par, VEL, dX, U, want_u):
    """eq. 3D_unicycle_matrix under CMD = (τ, ω); U = :data:`INPUTS` only if ``want_u``.

    With an envelope (docs/envelope.md) the command is shaped and clipped at every
    evaluation and the plant flies the (τ, ω) of the clipped inputs (eq. env_inverse), in
    the direction-cosine form of :func:`~slaft.models.envelope.flown_virtual` (a loop over
    runs without trigonometry); a command inside the envelope is flown as given, bit for
    bit.  The recorded (T, L, ϱ), demands and saturation bits (``want_u``) are those of
    the same evaluation, as :func:`~slaft.models.envelope.apply_envelope` gives them up
    to round-off.
    """
    B = X.shape[2]
    nf = followers.shape[0]
    cbm, sbm = bank_limit(par)
    if par.enveloped:
        for k in range(nf):
            for b in range(B):
                hx = X[k, _HX, b]
                hy = X[k, _HY, b]
                hz = X[k, _HZ, b]
                v = X[k, _V, b]
                tau, wx, wy, wz = flown_virtual_inline(
                    hx, hy, hz, v, CMD[k, 0, b], CMD[k, 1, b], CMD[k, 2, b], CMD[k, 3, b],
                    par.mass, par.g, par.drag, par, cbm, sbm,
                )[:4]  # fmt: skip
                _store(dX, k, b, matrix_rates(hx, hy, hz, v, tau, wx, wy, wz))
    elif B == 1:  # one run: no loop over runs to set up (docs/performance.md)
        for k in range(nf):
            _rates_of(X, CMD, k, 0, dX)
    else:
        for k in range(nf):
            for b in range(B):
                _rates_of(X, CMD, k, b, dX)
    if not want_u:
        return
    # the recorded inputs: the flown ones (signed lift and |ϱ| ≤ 90° when a bank or
    # load-factor limit is set), the demands and the saturation bits
    signed = par.bank_max < math.inf or par.stall_prevention > 0.0 or par.n_min > -math.inf
    signed = signed or par.n_max < math.inf
    for k in range(nf):
        for b in range(B):
            hx = X[k, _HX, b]
            hy = X[k, _HY, b]
            hz = X[k, _HZ, b]
            v = X[k, _V, b]
            tau = CMD[k, 0, b]
            wx = CMD[k, 1, b]
            wy = CMD[k, 2, b]
            wz = CMD[k, 3, b]
            al, be = angles_from_heading(hx, hy, hz)
            thrust, lift, bank, _, _ = virtual_to_real(
                v, al, be, tau, wx, wy, wz, par.mass, par.g, par.drag
            )
            if not par.enveloped:
                record_inputs(U, k, b, thrust, lift, bank, tau, thrust, lift, bank, 0)
                continue
            out = flown_virtual(hx, hy, hz, v, tau, wx, wy, wz, par.mass, par.g, par.drag, par,
                                cbm, sbm)  # fmt: skip
            flags = out[11]
            if flags == 0:  # inside the envelope: the unclipped conversion, bit for bit
                l_d = lift
                b_d = bank
                if signed and bank > 0.5 * math.pi:  # the same force, |ϱ| ≤ 90°
                    bank -= math.pi
                    lift = -lift
                elif signed and bank < -0.5 * math.pi:
                    bank += math.pi
                    lift = -lift
                record_inputs(U, k, b, thrust, lift, bank, tau, thrust, l_d, b_d, 0)
                continue
            thrust, ell, cr, sr, t_d, num, den, _ = out[4:]
            b_d = math.atan2(num, den)
            l_d = par.mass * math.hypot(num, den)
            lift = ell if signed else l_d
            bank = math.atan2(sr, cr) if signed else b_d
            record_inputs(U, k, b, thrust, lift, bank, out[0], t_d, l_d, b_d, flags)


@kernel
def project(X):
    """Keep h on the unit sphere."""
    nf, _, B = X.shape
    for k in range(nf):
        for b in range(B):
            hx = X[k, _HX, b]
            hy = X[k, _HY, b]
            hz = X[k, _HZ, b]
            nrm = np.sqrt(hx * hx + hy * hy + hz * hz)  # not ** 2: a power routine to compile
            if nrm > 0.0:
                X[k, _HX, b] /= nrm
                X[k, _HY, b] /= nrm
                X[k, _HZ, b] /= nrm


start_event = fixedwing_start_event  # none: the speed is a state, checked after the step


@inline
def end_event(X, U, k, b, vmin, sin_amax):
    """Stall (v ≤ v_min) or singular (|h_z| = |sin α| ≥ sin α_max)."""
    if X[k, _V, b] <= vmin:
        return EVENT_STALL
    if abs(X[k, _HZ, b]) >= sin_amax:
        return EVENT_SINGULAR
    return EVENT_NONE
