"""Controller configuration: scheme, gains and the options of DESIGN §3.2, §3.5, §3.6."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .._validate import check_bool, check_choice, check_number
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
        err = SimulationError
        check_choice(self.scheme, "controller.scheme", ("slaft", "perturbed"), error=err)
        check_choice(self.feedforward, "controller.feedforward", ("full", "paper", "none"),
                     error=err)  # fmt: skip
        check_choice(self.heading_feedforward, "controller.heading_feedforward",
                     ("desired", "paper"), error=err)  # fmt: skip
        for name in ("k_delta", "k_p", "k_v"):
            val = check_number(getattr(self, name), f"controller.{name}", gt=0, error=err)
            object.__setattr__(self, name, val)
        scale = check_number(self.kappa_scale, "controller.kappa_scale", gt=0, lt=1, error=err)
        decay = check_number(self.kappa_decay, "controller.kappa_decay", ge=0, error=err)
        omega = check_number(self.omega_r, "controller.omega_r", error=err)
        extra = check_bool(self.extra_estimator_term, "controller.extra_estimator_term",
                           error=err)  # fmt: skip
        eps = self.sign_epsilon
        if eps is not None:
            eps = check_number(eps, "controller.sign_epsilon", gt=0, error=err)
        for name, val in (("kappa_scale", scale), ("kappa_decay", decay), ("omega_r", omega),
                          ("extra_estimator_term", extra), ("sign_epsilon", eps)):  # fmt: skip
            object.__setattr__(self, name, val)
