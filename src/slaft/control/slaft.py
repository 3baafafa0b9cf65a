"""Controller ``slaft``: eq. SLAF_ori (3-D) and eq. 2D_LAF (2-D) with the on-board estimator
eq. pos_esti.  The follower's state in the loop is its estimate p̂_i (``STATE``)."""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import Field

from .._jit import inline
from ._gains import FF_CODES, HFF_CODES, STATE, SlaftGains, Workspace, initial_state
from ._gains import slaft_step_modes as step_modes
from .laws import (
    acceleration_command,
    estimate_rates,
    estimator_rate,
    fixedwing_command,
    stress_feedback,
    unicycle_command,
)

__all__ = [
    "INPUTS",
    "KIND",
    "STATE",
    "Config",
    "command_acceleration",
    "command_fixedwing",
    "command_unicycle",
    "estimates",
    "estimator",
    "initial_state",
    "params",
    "step_modes",
    "workspace",
]

KIND = "slaft"
INPUTS = ("unicycle", "fixedwing", "acceleration")


class Config(SlaftGains):
    """``[controller] scheme = "slaft"``."""

    scheme: Literal["slaft"] = Field(
        default="slaft",
        description='"slaft" (eq. SLAF_ori / eq. 2D_LAF), "perturbed" (eq. LAF_per) or '
        '"oracle" (the SLAFT law on the true positions, no estimator). Default: "slaft".',
    )


class SlaftParams(NamedTuple):
    """Gains by name for the compiled kernels."""

    k_delta: float
    k_p: float
    k_v: float
    ff: int
    hff: int
    omega_r: float


Params = SlaftParams


def params(config: Config) -> SlaftParams:
    """Compiled parameters of a config."""
    c = config
    return SlaftParams(
        c.k_delta, c.k_p, c.k_v, FF_CODES[c.feedforward], HFF_CODES[c.heading_feedforward],
        c.omega_r,
    )  # fmt: skip


@inline
def workspace(n, B):
    """Scratch arrays of a block of B runs (ς_i and κ unused by this scheme)."""
    # 1-D allocations reshaped: fewer compiled np.zeros overloads (docs/architecture.md)
    m = n * 3 * B
    return Workspace(np.zeros(m).reshape((n, 3, B)), np.zeros(m).reshape((n, 3, B)),
                     np.zeros(n * B).reshape((n, B)), np.zeros(3))  # fmt: skip


@inline
def command_unicycle(t, T, G, par, bus, meas, nb, ws, CMD):
    """eq. 2D_LAF: CMD = (v, ω)."""
    stress_feedback(bus.PHAT, bus.VEL, nb.phat, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                    G.is_leader, par.k_p, 0.0, ws.F)  # fmt: skip
    unicycle_command(T[1], T[2], bus.H, ws.F, G.followers, par.hff, par.omega_r, False, ws.sig,
                     ws.kap, 0.0, CMD)  # fmt: skip


@inline
def command_fixedwing(t, T, G, par, bus, meas, nb, ws, CMD):
    """eq. SLAF_ori with the feedforward ``par.ff``: CMD = (τ, ω)."""
    stress_feedback(bus.PHAT, bus.VEL, nb.phat, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                    G.is_leader, par.k_p, par.k_v, ws.F)  # fmt: skip
    fixedwing_command(
        T[1],
        T[2],
        bus.VEL,
        bus.H,
        bus.SPD,
        ws.F,
        G.followers,
        par.ff,
        False,
        ws.sig,
        ws.kap,
        0.0,
        CMD,
    )


@inline
def command_acceleration(t, T, G, par, bus, meas, nb, ws, CMD):
    """The acceleration form of eq. SLAF_ori (its feedback before the (τ, ω) conversion):
    CMD = (u, 0), u_i = p̈_i* - f_i."""
    stress_feedback(bus.PHAT, bus.VEL, nb.phat, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                    G.is_leader, par.k_p, par.k_v, ws.F)  # fmt: skip
    acceleration_command(T[2], ws.F, G.followers, par.ff, CMD)


@inline
def estimator(t, G, par, bus, meas, nb, ws, c0, d, dX):
    """eq. pos_esti into the state columns c0 .. c0+d-1."""
    estimator_rate(bus.PHAT, bus.VEL, nb.phat, nb.rows_s, meas.g, meas.present, G.sens_i,
                   G.sens_j, G.is_leader, par.k_delta, meas.reciprocal, ws.EST)  # fmt: skip
    estimate_rates(ws.EST, G.followers, c0, d, dX)


@inline
def estimates(X, c0, followers, d, P, PHAT):
    """The followers' estimates p̂_i (state columns c0 .. c0+d-1) into their rows of PHAT
    (``P``, the true positions, unused)."""
    B = X.shape[2]
    for k in range(followers.shape[0]):
        a = followers[k]
        for c in range(d):
            if B == 1:  # one run: no loop over runs to set up (docs/performance.md)
                PHAT[a, c, 0] = X[k, c0 + c, 0]
                continue
            for b in range(B):
                PHAT[a, c, b] = X[k, c0 + c, b]
