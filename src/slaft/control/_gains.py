"""Keys shared by the SLAFT controllers (``[controller]``), defined once."""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from .._config import ConfigModel
from .laws import FF_FULL, FF_NONE, FF_PAPER, HFF_DESIRED, HFF_PAPER

__all__ = ["FF_CODES", "HFF_CODES", "STATE", "SlaftGains"]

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


class SlaftGains(ConfigModel):
    """Gains and options of the SLAFT laws (eq. SLAF_ori, eq. 2D_LAF)."""

    k_delta: float = Field(default=1.0, gt=0, description="Estimator gain k_δ [1/s]. Default: 1.")
    k_p: float = Field(default=1.0, gt=0, description="Position gain k_p [1/s]. Default: 1.")
    k_v: float = Field(
        default=2.0, gt=0, description="Velocity gain k_v (3-D only) [1/s]. Default: 2."
    )
    feedforward: Literal["full", "paper", "none"] = Field(
        default="full",
        description='3-D acceleration feedforward: "full" (exact for any C² maneuver), "paper" '
        '(only the part of p̈* perpendicular to the heading) or "none". Default: "full". '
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


def initial_state(estimates: np.ndarray) -> np.ndarray:
    """The estimator's columns (B, n_f, d) from the initial estimates p̂_i(0)."""
    return np.asarray(estimates, dtype=float)
