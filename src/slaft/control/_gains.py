"""Keys shared by the SLAFT controllers (``[controller]``), defined once."""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from .._config import ConfigModel
from .laws import FF_FULL, FF_NONE, FF_PAPER, HFF_DESIRED, HFF_PAPER

__all__ = ["FF_CODES", "HFF_CODES", "STATE", "SlaftGains", "TrackingGains"]

#: The on-board estimator's state: p̂_i (the first d names are used).
STATE = ("phat_x", "phat_y", "phat_z")

FF_CODES = {"full": FF_FULL, "paper": FF_PAPER, "none": FF_NONE}
HFF_CODES = {"desired": HFF_DESIRED, "paper": HFF_PAPER}


class Workspace(NamedTuple):
    """Scratch arrays of the SLAFT controllers for a block of B runs."""

    F: NDArray[np.float64]  # f_i of eq. SLAF_ori (n, 3, B)
    EST: NDArray[np.float64]  # estimator rate (n, 3, B)
    sig: NDArray[np.float64]  # ς_i of eq. LAF_per (n, B)
    kap: NDArray[np.float64]  # κ(t) (3,)


class TrackingGains(ConfigModel):
    """Gains and options of the SLAFT tracking laws (eq. SLAF_ori, eq. 2D_LAF), without the
    estimator's."""

    k_p: float = Field(default=1.0, gt=0, description="Position gain k_p [1/s]. Default: 1.")
    k_v: float = Field(
        default=2.0,
        gt=0,
        description="Velocity gain k_v of the second-order plants (3-D fixed-wing, double "
        "integrator) [1/s]. Default: 2.",
    )
    feedforward: Literal["full", "paper", "none"] = Field(
        default="full",
        description='Acceleration feedforward of the second-order plants: "full" (exact for '
        'any C² maneuver), "paper" (only the part of p̈* perpendicular to the heading) or '
        '"none". Default: "full". '
        "See docs/clarifications.md.",
    )
    heading_feedforward: Literal["desired", "paper"] = Field(
        default="desired",
        description='2-D turn-rate feedforward: "desired" (heading rate of p_i*(t)) or '
        '"paper" (the constant omega_r). Default: "desired".',
    )
    omega_r: float = Field(
        default=0.0,
        description="Constant leader turn rate ω_r of the paper [rad/s] (2-D, with "
        'heading_feedforward = "paper"). Default: 0.',
    )

    @property
    def kind(self) -> str:
        """The registry key (``scheme``)."""
        return self.scheme  # type: ignore[attr-defined,no-any-return]


class SlaftGains(TrackingGains):
    """Gains and options of the SLAFT laws with the estimator eq. pos_esti."""

    k_delta: float = Field(default=1.0, gt=0, description="Estimator gain k_δ [1/s]. Default: 1.")


def initial_state(estimates: np.ndarray) -> np.ndarray:
    """The estimator's columns (B, n_f, d) from the initial estimates p̂_i(0)."""
    return np.asarray(estimates, dtype=float)


def tracking_modes(
    config: TrackingGains, formation: Any, first_order: bool
) -> list[tuple[str, float, bool]]:
    """The fastest mode of the tracking error under the SLAFT feedback, linearised at t = 0.

    p̃̇ = -k_p Ω_ff p̃ (a velocity command: the unicycle), p̃̈ = -k_p Ω_ff p̃ - k_v Ω_ff p̃̇
    (an acceleration: fixed-wing, double integrator).

    Returns
    -------
    list of (str, float, bool)
        (what, |λ| [1/s], real): the mode, its modulus and whether it is real.
    """
    from ..formation.stress import stress_blocks

    with np.errstate(all="ignore"):
        mu = float(np.linalg.eigvalsh(stress_blocks(formation)[3])[-1])
    c = config
    if first_order:  # eq. 2D_LAF (a velocity command): first order
        return [("k_p·λ_max(Ω_ff)", c.k_p * mu, True)]
    disc = (c.k_v * mu) ** 2 - 4 * c.k_p * mu
    root = abs((-c.k_v * mu - complex(disc) ** 0.5) / 2)
    return [("the fastest root of s² + k_v μ s + k_p μ (μ = λ_max(Ω_ff))", root, disc >= 0)]


def estimator_modes(
    config: SlaftGains, formation: Any, positions: np.ndarray
) -> list[tuple[str, float, bool]]:
    """The fastest mode of the estimator error δ̇ = -k_δ L_Bff δ (eq. pos_esti) at the
    positions ``positions`` (n, d) of every agent: [(what, |λ|, real)]."""
    from ..formation.bearing import bearing_laplacian_ff

    with np.errstate(all="ignore"):
        lam = float(np.linalg.eigvalsh(bearing_laplacian_ff(formation, positions[None])[0])[-1])
    return [("k_δ·λ_max(L_Bff)", config.k_delta * lam, True)]


def slaft_step_modes(
    config: SlaftGains, formation: Any, positions: np.ndarray, first_order: bool
) -> list[tuple[str, float, bool]]:
    """The closed loop's fastest modes of a SLAFT controller (estimator and tracking) at
    t = 0, for the engine's RK4 step check: [(what, |λ| [1/s], real)]."""
    return estimator_modes(config, formation, positions) + tracking_modes(
        config, formation, first_order
    )
