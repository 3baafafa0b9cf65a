"""The paper's analysis tools: PE integral, Theorem 1 rate bound, Proposition 1.

Definitions
-----------
- eq. PECondition (Theorem 1 (ii)): ∫_t^{t+T} L_Bff(τ) dτ ⪰ α I for all t.
- Lemma 2 (lemma:UGES) applied to eq. Esti_error1 with W Wᵀ = k_δ L_Bff(t): the estimator
  error obeys ‖δ_f(t)‖ ≤ ‖δ_f(t0)‖ e^{-γ (t - t0)} with
  γ ≥ k_δ α / (T (1 + k_δ L_BM T)²), L_BM = sup_t ‖L_Bff(t)‖.  The paper prints
  α k_δ / (T (1 + T L_BM)²), which drops k_δ from W_M² (docs/clarifications.md §7); slaft uses the
  form that follows from the lemma.
- Proposition 1 (prop:AvoidCollision), eq. IntialCondition: if
  k_p λ_min(Ω̄_ff) / (2 n_f) (‖e_ij*(t)‖ - ι)² ≥ ‖δ_f(0)‖² + k_p p̃_f(0)ᵀ Ω̄_ff p̃_f(0)
  + ‖e_vf(0)‖² then ‖e_ij(t)‖ ≥ ι.  Its proof cites a Lyapunov function (eq. Lyapunov) that
  the paper never defines, so slaft checks the stated inequality, with inf_t ‖e_ij*(t)‖ on the
  left (the condition must hold for all t), and reports it as the paper's *sufficient
  condition*, not a proven bound (docs/clarifications.md §8).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..checks import Check
from ..errors import SlaftError

__all__ = [
    "SAMPLING_LIMIT",
    "PEResult",
    "measured_decay_rate",
    "pe_alpha",
    "proposition1",
    "rate_bound",
    "sampling_number",
]


@dataclass(frozen=True)
class PEResult:
    """Outcome of :func:`pe_alpha`.

    Attributes
    ----------
    alpha : float
        min over window starts t of λ_min(∫_t^{t+T} L_Bff dτ); ≤ 0 means PE fails.
    window : float
        The window length T [s].
    t_worst : float
        Start of the worst window.
    l_bm : float
        sup_t ‖L_Bff(t)‖ over the samples (spectral norm = λ_max).
    starts, alphas : ndarray
        Every window start and its λ_min (for plots).
    """

    alpha: float
    window: float
    t_worst: float
    l_bm: float
    starts: NDArray[np.float64]
    alphas: NDArray[np.float64]

    @property
    def holds(self) -> bool:
        """True if α > 1e-6 · L_BM · T.

        Sampled along a trajectory that converges to a singular configuration, α decays to
        zero only asymptotically; a relative floor separates "PE fails" from "weak PE".
        """
        return self.alpha > 1e-6 * max(self.l_bm * self.window, 1e-300)


def pe_alpha(t: ArrayLike, l_ff: ArrayLike, window: float) -> PEResult:
    """Evaluate the PE condition (eq. PECondition) on sampled L_Bff(t).

    Parameters
    ----------
    t : array_like, shape (K,)
        Increasing sample times.
    l_ff : array_like, shape (K, q, q)
        L_Bff at those times.
    window : float
        T of eq. PECondition; must be covered by the samples.

    Returns
    -------
    PEResult
        Integrals by the trapezoidal rule over every window that starts on a sample and
        fits in the record.

    Examples
    --------
    A bearing Laplacian that alternates between two rank-one projections is PE over a
    window covering both:

    >>> t = np.linspace(0, 2, 201)
    >>> on = (t % 1.0) < 0.5
    >>> l_ff = np.where(on[:, None, None], np.diag([1.0, 0.0]), np.diag([0.0, 1.0]))
    >>> res = pe_alpha(t, l_ff, window=1.0)
    >>> bool(res.holds), round(res.alpha, 1)
    (True, 0.5)
    """
    tt = np.asarray(t, dtype=float)
    lf = np.asarray(l_ff, dtype=float)
    if tt.ndim != 1 or lf.shape[0] != tt.size or lf.ndim != 3:
        raise SlaftError(
            "pe_alpha needs t of shape (K,) and l_ff of shape (K, q, q)",
            key="t" if tt.ndim != 1 else "l_ff",
        )
    if not np.all(np.diff(tt) > 0):
        raise SlaftError("pe_alpha: sample times must increase", key="t")
    if not (window > 0 and tt[-1] - tt[0] >= window * (1 - 1e-12)):
        raise SlaftError(
            f"pe_alpha: window {window} s must be positive and fit in the record "
            f"({tt[-1] - tt[0]:.6g} s)",
            key="window",
        )
    dt = np.diff(tt)
    cum = np.concatenate(
        [np.zeros((1, *lf.shape[1:])), np.cumsum(0.5 * (lf[1:] + lf[:-1]) * dt[:, None, None], 0)]
    )
    ends = np.searchsorted(tt, tt + window * (1 - 1e-12))
    valid = ends < tt.size
    starts = np.flatnonzero(valid)
    integ = cum[ends[valid]] - cum[starts]
    alphas = np.linalg.eigvalsh(integ)[:, 0]
    k = int(np.argmin(alphas))
    l_bm = float(np.linalg.eigvalsh(lf)[:, -1].max())
    return PEResult(float(alphas[k]), float(window), float(tt[starts[k]]), l_bm, tt[starts], alphas)


def rate_bound(alpha: float, window: float, l_bm: float, k_delta: float) -> float:
    """Theorem 1's lower bound on the estimator's exponential rate (docs/clarifications.md §7).

    γ ≥ k_δ α / (T (1 + k_δ L_BM T)²); returns 0 if α ≤ 0 (no bound).

    Examples
    --------
    >>> rate_bound(alpha=1.0, window=1.0, l_bm=1.0, k_delta=1.0)
    0.25
    """
    if alpha <= 0:
        return 0.0
    return float(k_delta * alpha / (window * (1.0 + k_delta * l_bm * window) ** 2))


def measured_decay_rate(t: ArrayLike, err: ArrayLike, *, floor: float = 1e-9) -> float:
    """Average exponential rate of a decaying error norm, -d log‖x‖/dt (least squares).

    Fitted on samples where ``err > max(floor, 1e-12 · err[0])``; NaN if fewer than two.
    """
    tt = np.asarray(t, dtype=float)
    ee = np.asarray(err, dtype=float)
    if ee.size < 2 or ee[0] <= 0:
        return float("nan")
    keep = ee > max(floor, 1e-12 * ee[0])
    # use the first contiguous stretch above the floor (numerical noise afterwards)
    stop = int(np.argmin(keep)) if not keep.all() else keep.size
    if stop < 2:
        return float("nan")
    slope = np.polyfit(tt[:stop], np.log(ee[:stop]), 1)[0]
    return float(-slope)


def proposition1(
    k_p: float,
    lambda_min_omega_ff: float,
    n_f: int,
    delta0: ArrayLike,
    ptilde0: ArrayLike,
    ev0: ArrayLike,
    omega_ff: ArrayLike,
    min_target_distance: float,
    safety_distance: float,
) -> Check:
    """Proposition 1's sufficient collision-avoidance condition, eq. IntialCondition.

    Parameters
    ----------
    k_p : float
        Position gain.
    lambda_min_omega_ff : float
        λ_min(Ω_ff) (= λ_min(Ω̄_ff)).
    n_f : int
        Number of followers.
    delta0, ptilde0, ev0 : array_like, shape (n_f, d)
        Initial localization error, tracking error and velocity error of the followers.
    omega_ff : array_like, shape (n_f, n_f)
        Ω_ff (the Kronecker product with I_d is applied here).
    min_target_distance : float
        inf over t and neighbours of ‖e_ij*(t)‖.
    safety_distance : float
        ι, with 0 < ι ≤ inf ‖e_ij*‖.

    Returns
    -------
    Check
        ``value`` = left side − right side (the margin); passed iff ≥ 0.

    Examples
    --------
    >>> c = proposition1(1.0, 0.5, 1, [[0.1, 0]], [[0.0, 0.1]], [[0, 0]], [[0.5]], 10.0, 2.0)
    >>> c.passed, round(c.value, 3)
    (True, 15.985)
    """
    if not 0 < safety_distance <= min_target_distance:
        return Check(
            "proposition1",
            False,
            None,
            f"safety distance ι = {safety_distance:g} m must satisfy "
            f"0 < ι ≤ inf ‖e_ij*‖ = {min_target_distance:.4g} m",
        )
    dl = np.asarray(delta0, dtype=float).ravel()
    pt = np.asarray(ptilde0, dtype=float)
    ev = np.asarray(ev0, dtype=float).ravel()
    off = np.asarray(omega_ff, dtype=float)
    quad = float(np.einsum("ia,ij,ja->", pt, off, pt))
    lhs = k_p * lambda_min_omega_ff / (2 * n_f) * (min_target_distance - safety_distance) ** 2
    rhs = float(dl @ dl) + k_p * quad + float(ev @ ev)
    ok = lhs >= rhs
    detail = (
        f"k_p λ_min(Ω_ff)/(2 n_f) (inf‖e*‖ - ι)² = {lhs:.4g} "
        f"{'≥' if ok else '<'} ‖δ(0)‖² + k_p p̃(0)ᵀΩ̄_ff p̃(0) + ‖e_v(0)‖² = {rhs:.4g} "
        "(the paper's sufficient condition for ‖e_ij(t)‖ ≥ ι, not a proven bound)"
    )
    return Check("proposition1", ok, lhs - rhs, detail)


#: ``slaft check`` warns when :func:`sampling_number` reaches this (docs/robustness.md).
SAMPLING_LIMIT = 0.5


def sampling_number(period: float, k_delta: float, lam_max: float) -> float:
    """T·k_δ·λ_max(L_Bff): the sampling period against the estimator's fastest mode.

    The estimator of eq. pos_esti contracts its error with rates up to k_δ λ_max(L_Bff);
    held bearings and messages (docs/sensing.md) freeze its inputs for T seconds.  Where this
    number reaches :data:`SAMPLING_LIMIT` the sampled estimator degrades (measured in
    docs/robustness.md).

    >>> sampling_number(0.1, 1.0, 2.5)
    0.25
    """
    return float(period) * float(k_delta) * float(lam_max)
