"""Controller ``perturbed``: the perturbation-based scheme eq. LAF_per (2-D: its analogue on
eq. 2D_LAF) with the estimator eq. pos_esti plus, optionally, its extra term."""

from __future__ import annotations

from typing import Literal, NamedTuple

from pydantic import Field

from .._jit import inline
from ._gains import FF_CODES, HFF_CODES, STATE, SlaftGains, initial_state
from ._gains import slaft_step_modes as step_modes
from .laws import (
    add_relative_velocity_term,
    bearing_mismatch,
    estimate_rates,
    estimator_rate,
    fixedwing_command,
    kappa,
    stress_feedback,
    unicycle_command,
)
from .slaft import estimates, workspace

__all__ = [
    "INPUTS",
    "KIND",
    "STATE",
    "Config",
    "command_fixedwing",
    "command_unicycle",
    "estimates",
    "estimator",
    "initial_state",
    "params",
    "step_modes",
    "workspace",
]

KIND = "perturbed"
INPUTS = ("unicycle", "fixedwing")


class Config(SlaftGains):
    """``[controller] scheme = "perturbed"``: the gains of ``slaft`` plus ð_i's options."""

    scheme: Literal["perturbed"] = Field(
        description='"slaft" (eq. SLAF_ori / eq. 2D_LAF), "perturbed" (eq. LAF_per) or '
        '"oracle" (the SLAFT law on the true positions, no estimator).'
    )
    kappa_scale: float = Field(
        default=0.9,
        gt=0,
        lt=1,
        description="Scale c in (0, 1) of the perturbation κ_i(t) [1]. Default: 0.9 (the "
        "paper's κ has norm 1 at t = 0, violating ‖κ‖ < 1; docs/clarifications.md).",
    )
    kappa_decay: float = Field(
        default=0.05, ge=0, description="Decay rate γ_i of κ_i(t) [1/s]. Default: 0.05."
    )
    extra_estimator_term: bool = Field(
        default=True,
        description="Keep the term Σ k_p ϖ_ij (ṗ_i - ṗ_j) of eq. LAF_per's estimator. "
        "Default: true.",
    )
    sign_epsilon: float | None = Field(
        default=None,
        gt=0,
        description="If given, sgn(x) of eq. LAF_per is replaced by tanh(x/ε) [1]. Default: sgn.",
    )


class PerturbedParams(NamedTuple):
    """Gains and options by name for the compiled kernels."""

    k_delta: float
    k_p: float
    k_v: float
    ff: int
    hff: int
    omega_r: float
    kappa_scale: float
    kappa_decay: float
    eps: float
    extra: bool


Params = PerturbedParams


def params(config: Config) -> PerturbedParams:
    """Compiled parameters of a config (``eps`` = 0: sgn)."""
    c = config
    return PerturbedParams(
        c.k_delta, c.k_p, c.k_v, FF_CODES[c.feedforward], HFF_CODES[c.heading_feedforward],
        c.omega_r, c.kappa_scale, c.kappa_decay,
        0.0 if c.sign_epsilon is None else c.sign_epsilon, c.extra_estimator_term,
    )  # fmt: skip


@inline
def _mismatch(t, d, G, par, bus, meas, nb, ws):
    bearing_mismatch(bus.PHAT, nb.phat, nb.rows_s, meas.g, meas.present, G.sens_i, G.sens_j,
                     meas.reciprocal, ws.sig)  # fmt: skip
    kappa(t, d, par.kappa_scale, par.kappa_decay, ws.kap)


@inline
def command_unicycle(t, T, G, par, bus, meas, nb, ws, CMD):
    """The 2-D analogue of eq. LAF_per: CMD = (v, ω)."""
    _mismatch(t, 2, G, par, bus, meas, nb, ws)
    stress_feedback(bus.PHAT, bus.VEL, nb.phat, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                    G.is_leader, par.k_p, 0.0, ws.F)  # fmt: skip
    unicycle_command(T[1], T[2], bus.H, ws.F, G.followers, par.hff, par.omega_r, True, ws.sig,
                     ws.kap, par.eps, CMD)  # fmt: skip


@inline
def command_fixedwing(t, T, G, par, bus, meas, nb, ws, CMD):
    """eq. LAF_per: CMD = (τ, ω)."""
    _mismatch(t, 3, G, par, bus, meas, nb, ws)
    stress_feedback(bus.PHAT, bus.VEL, nb.phat, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                    G.is_leader, par.k_p, par.k_v, ws.F)  # fmt: skip
    fixedwing_command(T[1], T[2], bus.VEL, bus.H, bus.SPD, ws.F, G.followers, par.ff, True,
                      ws.sig, ws.kap, par.eps, CMD)  # fmt: skip


@inline
def estimator(t, G, par, bus, meas, nb, ws, c0, d, dX):
    """eq. pos_esti plus (``par.extra``) Σ k_p ϖ_ij (ṗ_i - ṗ_j), into columns c0 .. c0+d-1."""
    estimator_rate(bus.PHAT, bus.VEL, nb.phat, nb.rows_s, meas.g, meas.present, G.sens_i,
                   G.sens_j, G.is_leader, par.k_delta, meas.reciprocal, ws.EST)  # fmt: skip
    if par.extra:
        add_relative_velocity_term(bus.VEL, nb.vel, nb.rows_e, G.str_i, G.str_j, G.str_w,
                                   G.is_leader, par.k_p, ws.EST)  # fmt: skip
    estimate_rates(ws.EST, G.followers, c0, d, dX)
