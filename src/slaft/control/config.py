"""Controller configuration: scheme, gains and the options of DESIGN §3.2, §3.5, §3.6."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import SimulationError

__all__ = ["ControllerConfig"]

Scheme = Literal["slaft", "perturbed"]
Feedforward = Literal["full", "paper", "none"]
HeadingFeedforward = Literal["desired", "paper"]


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and options of the SLAFT laws.

    Parameters
    ----------
    scheme : {"slaft", "perturbed"}
        eq. SLAF_ori / eq. 2D_LAF, or the perturbation-based eq. LAF_per.
    k_delta, k_p, k_v : float
        Estimator gain k_δ, position gain k_p, velocity gain k_v (3-D only), all > 0.
    feedforward : {"full", "paper", "none"}
        3-D acceleration feedforward (DESIGN §3.2).  ``"full"``: u_i = p̈_i* - f_i,
        τ_i = h_i·u_i, ω_i = h_i × u_i / v_i, exact for any C² maneuver (p̈_i = u_i).
        ``"paper"``: τ_i = -h_i·f_i and ℵ_i = h_i × p̈_i* / v_i, which feeds only the part of
        p̈_i* perpendicular to h_i (the paper's eq. Dot_Evi1_1 assumes p̈_i* ⊥ h_i).
        ``"none"``: ℵ_i = 0.
    heading_feedforward : {"desired", "paper"}
        2-D ω feedforward (DESIGN §3.5).  ``"desired"``: the heading rate of p_i*(t),
        (ẋ*ÿ* - ẏ*ẍ*)/|ṗ*|²; ``"paper"``: the constant ``omega_r``.
    omega_r : float
        The paper's constant leader turn rate ω_r [rad/s] (2-D, ``heading_feedforward="paper"``).
    kappa_scale : float
        Scale c ∈ (0, 1) of κ_i(t) = c e^{-γ t} [√2/2 cos t, √2/2 cos t, sin t]
        (2-D: c e^{-γ t}[cos t, sin t]); the paper's κ has norm 1 at t = 0, violating
        ‖κ‖ < 1 (DESIGN §3.6).
    kappa_decay : float
        γ_i ≥ 0 of κ_i(t) [1/s].
    extra_estimator_term : bool
        Keep the term Σ_j k_p ϖ_ij (ṗ_i - ṗ_j) of eq. LAF_per's estimator (default, as in the
        paper).  It breaks δ̇ = -k_δ L_Bff δ and slows convergence (DESIGN §3.6).
    sign_epsilon : float or None
        ``None``: sgn() as in eq. LAF_per; else the smooth tanh(x/ε).
    """

    scheme: Scheme = "slaft"
    k_delta: float = 1.0
    k_p: float = 1.0
    k_v: float = 2.0
    feedforward: Feedforward = "full"
    heading_feedforward: HeadingFeedforward = "desired"
    omega_r: float = 0.0
    kappa_scale: float = 0.9
    kappa_decay: float = 0.05
    extra_estimator_term: bool = True
    sign_epsilon: float | None = None

    def __post_init__(self) -> None:
        if self.scheme not in ("slaft", "perturbed"):
            raise SimulationError(
                f"controller.scheme must be 'slaft' or 'perturbed', got {self.scheme!r}",
                key="controller.scheme",
            )
        if self.feedforward not in ("full", "paper", "none"):
            raise SimulationError(
                "controller.feedforward must be 'full', 'paper' or 'none', "
                f"got {self.feedforward!r}",
                key="controller.feedforward",
            )
        if self.heading_feedforward not in ("desired", "paper"):
            raise SimulationError(
                "controller.heading_feedforward must be 'desired' or 'paper', "
                f"got {self.heading_feedforward!r}",
                key="controller.heading_feedforward",
            )
        for name in ("k_delta", "k_p", "k_v"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise SimulationError(
                    f"controller.{name} must be a positive number, got {val!r}",
                    key=("controller", name),
                )
        if not (0 < self.kappa_scale < 1):
            raise SimulationError(
                f"controller.kappa_scale must lie in (0, 1), got {self.kappa_scale!r}",
                key="controller.kappa_scale",
            )
        if not (np.isfinite(self.kappa_decay) and self.kappa_decay >= 0):
            raise SimulationError(
                f"controller.kappa_decay must be ≥ 0, got {self.kappa_decay!r}",
                key="controller.kappa_decay",
            )
        if not np.isfinite(self.omega_r):
            raise SimulationError("controller.omega_r must be finite", key="controller.omega_r")
        if self.sign_epsilon is not None and not (
            np.isfinite(self.sign_epsilon) and self.sign_epsilon > 0
        ):
            raise SimulationError(
                f"controller.sign_epsilon must be positive or None, got {self.sign_epsilon!r}",
                key="controller.sign_epsilon",
            )
