"""Stress matrix Ω, its leader/follower blocks, and the checks of Assumption 1.

Definitions
-----------
Section 2.1 (stress matrix): [Ω]_ij = -ϖ_ij for neighbours i ≠ j, 0 for non-neighbours,
[Ω]_ii = Σ_k ϖ_ik; i.e. Ω = Hᵀ diag(ϖ) H.  ϖ is an *equilibrium stress* of (G, r) iff
(Ω ⊗ I_d) r = 0.  Assumption 1 (assump:nominal): (i) r affinely spans R^d; (ii) Ω ⪰ 0 and
rank Ω = n - d - 1; (iii) the formation is affinely localizable by the leaders, which given
(i)-(ii) means Ω_ff ≻ 0 [Zhao 2018] and then p_f* = -Ω̄_ff⁻¹ Ω̄_fl p_l*.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array
from ..checks import Check, CheckReport
from ..errors import FormationError
from .graph import Formation

#: Above this many agents Assumption 1 is checked with sparse algebra (Schur complement).
DENSE_LIMIT = 1500

__all__ = [
    "check_assumption1",
    "stress_blocks",
    "stress_matrix",
    "stress_matrix_sparse",
    "target_followers",
]


def _stress_inputs(
    stresses: ArrayLike, edges: ArrayLike, n: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Validate (stresses, edges, n) of :func:`stress_matrix` (repeated edges are allowed)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise FormationError(f"n must be a positive integer, got {n!r}", key="n")
    w = as_finite_array(stresses, "stresses", ndim=1, error=FormationError)
    e = np.asarray(edges)
    if e.size == 0 and w.size == 0:
        return w, np.zeros((0, 2), dtype=np.int64)
    if e.ndim != 2 or e.shape[1] != 2:
        raise FormationError(
            f"edges must be a list of [i, j] pairs, got shape {e.shape}", key="edges"
        )
    if not np.issubdtype(e.dtype, np.integer):
        ef = as_finite_array(e, "edges", ndim=2, error=FormationError)
        if not np.all(ef == np.round(ef)):
            raise FormationError("edges: agent indices must be integers", key="edges")
        e = ef.astype(np.int64)
    if e.shape[0] != w.shape[0]:
        raise FormationError(f"{w.shape[0]} stresses given for {e.shape[0]} edges", key="stresses")
    if e.min() < 0 or e.max() >= n:
        raise FormationError(f"edges: agent index out of range 0..{n - 1}", key="edges")
    if np.any(e[:, 0] == e[:, 1]):
        k = int(np.flatnonzero(e[:, 0] == e[:, 1])[0])
        raise FormationError(f"edges[{k}] = {e[k].tolist()} is a self edge", key=("edges", k))
    return w, e.astype(np.int64)


def stress_matrix_sparse(stresses: ArrayLike, edges: ArrayLike, n: int) -> sp.csr_array:
    """Ω = Hᵀ diag(ϖ) H as a sparse matrix (vectorised over edges; repeated edges add up).

    Examples
    --------
    >>> stress_matrix_sparse([1.0], [[0, 1]], 2).toarray().tolist()
    [[1.0, -1.0], [-1.0, 1.0]]
    """
    w, e = _stress_inputs(stresses, edges, n)
    i, j = e[:, 0], e[:, 1]
    rows = np.concatenate([i, j, i, j])
    cols = np.concatenate([j, i, i, j])
    vals = np.concatenate([-w, -w, w, w])
    return sp.csr_array((vals, (rows, cols)), shape=(n, n))


def stress_matrix(
    formation_or_stresses: Formation | ArrayLike,
    edges: ArrayLike | None = None,
    n: int | None = None,
) -> NDArray[np.float64]:
    """Dense stress matrix Ω (n×n), sign convention of Section 2.1.

    Call as ``stress_matrix(formation)`` or ``stress_matrix(stresses, edges, n)``.

    Examples
    --------
    >>> stress_matrix([2.0, -1.0], [[0, 1], [1, 2]], 3).tolist()
    [[2.0, -2.0, 0.0], [-2.0, 1.0, 1.0], [0.0, 1.0, -1.0]]
    """
    if isinstance(formation_or_stresses, Formation):
        f = formation_or_stresses
        return stress_matrix_sparse(f.require_stresses(), f.edges, f.n).toarray()
    if edges is None or n is None:
        raise FormationError("stress_matrix(stresses, edges, n) needs edges and n")
    return stress_matrix_sparse(formation_or_stresses, edges, n).toarray()


def stress_blocks(
    formation: Formation,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Blocks (Ω_ll, Ω_lf, Ω_fl, Ω_ff) of Ω; leaders and followers in ascending index order.

    The paper's Ω̄_xy = Ω_xy ⊗ I_d; use ``np.kron(block, np.eye(d))`` when needed.
    """
    om = stress_matrix(formation)
    lead, fol = formation.leaders, formation.followers
    return (
        om[np.ix_(lead, lead)],
        om[np.ix_(lead, fol)],
        om[np.ix_(fol, lead)],
        om[np.ix_(fol, fol)],
    )


def target_followers(formation: Formation, p_leaders: ArrayLike) -> NDArray[np.float64]:
    """Follower positions p_f* = -Ω_ff⁻¹ Ω_fl p_l* (Section 2.2, after Assumption 1).

    Parameters
    ----------
    formation : Formation
        With stresses satisfying Assumption 1.
    p_leaders : array_like, shape (..., n_l, d)
        Leader positions (leading axes, e.g. time, are broadcast).

    Returns
    -------
    ndarray, shape (..., n_f, d)

    Examples
    --------
    >>> f = Formation([[0, 0], [1, 0], [0, 1], [1, 1]],
    ...               [[0, 1], [0, 2], [1, 3], [2, 3], [0, 3], [1, 2]], [0, 1, 2],
    ...               stresses=[1, 1, 1, 1, -1, -1])
    >>> target_followers(f, 2 * f.nominal[f.leaders] + 1).round(12).tolist()
    [[3.0, 3.0]]
    """
    pl = np.asarray(p_leaders, dtype=float)
    if pl.shape[-2:] != (formation.n_l, formation.d):
        raise FormationError(
            f"p_leaders must have shape (..., {formation.n_l}, {formation.d}), got {pl.shape}",
            key="p_leaders",
        )
    _, _, om_fl, om_ff = stress_blocks(formation)
    lam = np.linalg.eigvalsh(om_ff)
    if lam[0] <= 1e-12 * max(1.0, abs(lam[-1])):
        raise FormationError(
            f"Ω_ff is not positive definite (λ_min = {lam[0]:.3e}): "
            "the formation is not affinely localizable by these leaders"
        )
    rhs = np.einsum("fl,...ld->...fd", om_fl, pl)
    sol = np.linalg.solve(om_ff, np.moveaxis(rhs, -2, 0).reshape(formation.n_f, -1))
    return -np.moveaxis(sol.reshape((formation.n_f, *rhs.shape[:-2], formation.d)), 0, -2)


def check_assumption1(formation: Formation, *, rtol: float = 1e-8) -> CheckReport:
    """Check Assumption 1 and affine localizability, each condition with its number.

    Checks, in order: ``nominal.affine_span`` (rank [r 1] = d+1; value: its smallest
    singular value over the largest), ``leaders.affine_span`` (the same for the leaders),
    ``stress.equilibrium`` (‖Ω [r 1]‖_max relative to ‖Ω‖), ``stress.psd`` (λ_min(Ω)),
    ``stress.rank`` (rank Ω vs n-d-1; value: the (d+2)-th smallest eigenvalue),
    ``stress.follower_block`` (λ_min(Ω_ff) > 0, affine localizability).

    Parameters
    ----------
    formation : Formation
        With stresses (else only the two span checks are made and a ``stress.given`` check
        fails).
    rtol : float
        Eigenvalues below ``rtol * λ_max(Ω)`` count as zero.

    Examples
    --------
    >>> f = Formation([[0, 0], [1, 0], [0, 1], [1, 1]],
    ...               [[0, 1], [0, 2], [1, 3], [2, 3], [0, 3], [1, 2]], [0, 1, 2],
    ...               stresses=[1, 1, 1, 1, -1, -1])
    >>> check_assumption1(f).ok
    True
    """
    r, n, d = formation.nominal, formation.n, formation.d
    checks: list[Check] = []

    def span_check(name: str, pts: NDArray[np.float64], who: str) -> None:
        sv = np.linalg.svd(np.c_[pts - pts.mean(axis=0)], compute_uv=False)
        ratio = float(sv[d - 1] / max(sv[0], 1e-300)) if sv.size >= d else 0.0
        ok = ratio > 1e-9
        detail = (
            f"{who} affinely span R^{d} (σ_min/σ_max of centred points = {ratio:.3g})"
            if ok
            else f"{who} do not affinely span R^{d}: they lie on a lower-dimensional affine "
            f"subspace (σ_min/σ_max = {ratio:.3g})"
        )
        checks.append(Check(name, ok, ratio, detail))

    span_check("nominal.affine_span", r, "the nominal positions")
    span_check("leaders.affine_span", r[formation.leaders], f"the {formation.n_l} leaders")
    if formation.stresses is None:
        checks.append(Check("stress.given", False, None, "no stresses given or designed"))
        return CheckReport(checks)

    if n > DENSE_LIMIT:
        return CheckReport(checks + _stress_checks_sparse(formation, rtol))
    om = stress_matrix(formation)
    lam = np.linalg.eigvalsh(om)
    scale = max(float(np.abs(lam).max()), 1e-300)
    resid = float(np.abs(om @ np.c_[r, np.ones(n)]).max() / scale)
    checks.append(_equilibrium_check(resid))
    lam_min = float(lam[0])
    psd = lam_min >= -rtol * scale
    checks.append(
        Check(
            "stress.psd",
            psd,
            lam_min,
            f"Ω is positive semi-definite (λ_min = {lam_min:.3e})"
            if psd
            else f"Ω is not positive semi-definite: λ_min = {lam_min:.4g}",
        )
    )
    rank = int((np.abs(lam) > rtol * scale).sum())
    want = n - d - 1
    lam_gap = float(lam[d + 1]) if n > d + 1 else 0.0
    checks.append(
        Check(
            "stress.rank",
            rank == want,
            lam_gap,
            f"rank Ω = {rank} = n-d-1 (smallest nonzero eigenvalue {lam_gap:.4g})"
            if rank == want
            else f"rank Ω = {rank}, but n-d-1 = {want} is required "
            f"(eigenvalue {d + 2} in ascending order = {lam_gap:.3e})",
        )
    )
    om_ff = om[np.ix_(formation.followers, formation.followers)]
    lff = float(np.linalg.eigvalsh(om_ff)[0])
    ok_ff = lff > rtol * scale
    checks.append(
        Check(
            "stress.follower_block",
            ok_ff,
            lff,
            f"Ω_ff is positive definite (λ_min = {lff:.4g}): affinely localizable by the leaders"
            if ok_ff
            else f"Ω_ff is not positive definite (λ_min = {lff:.3e}): the followers are not "
            "affinely localizable by these leaders",
        )
    )
    return CheckReport(checks)


#: Largest accepted ‖Ω [r 1]‖ relative to ‖Ω‖ for an equilibrium stress.
EQUILIBRIUM_RTOL = 1e-7


def _equilibrium_check(resid: float) -> Check:
    ok = resid <= EQUILIBRIUM_RTOL
    return Check(
        "stress.equilibrium",
        ok,
        resid,
        f"Σ_j ϖ_ij (r_j - r_i) = 0 and Σ_j ϖ_ij = 0 hold to {resid:.2e} (relative to ‖Ω‖)"
        if ok
        else f"the stresses are not an equilibrium stress of r: ‖Ω [r 1]‖ = {resid:.3e} "
        "relative to ‖Ω‖",
    )


def _stress_checks_sparse(formation: Formation, rtol: float) -> list[Check]:
    """Assumption 1 (ii)-(iii) for large n without a dense eigendecomposition.

    With Ω_ff ≻ 0, Ω ⪰ 0 ⇔ the Schur complement S = Ω_ll - Ω_lf Ω_ff⁻¹ Ω_fl ⪰ 0, and
    rank Ω = n_f + rank S; S is only n_l × n_l.  λ_min(Ω_ff) comes from shift-invert Lanczos.
    """
    f = formation
    r, n, d = f.nominal, f.n, f.d
    om = stress_matrix_sparse(f.require_stresses(), f.edges, n).tocsr()
    scale = max(float(abs(om).sum(axis=1).max()), 1e-300)  # ≥ ‖Ω‖₂ (Gershgorin)
    resid = float(np.abs(om @ np.c_[r, np.ones(n)]).max() / scale)
    out = [_equilibrium_check(resid)]
    lead, fol = f.leaders, f.followers
    om_ff = om[fol][:, fol].tocsc()
    try:
        lff = float(
            spla.eigsh(om_ff, k=1, sigma=-1e-9 * scale, which="LM", return_eigenvectors=False)[0]
        )
    except (RuntimeError, spla.ArpackError):  # pragma: no cover - ARPACK failure
        lff = float("nan")
    ok_ff = bool(lff > rtol * scale)
    out_ff = Check(
        "stress.follower_block",
        ok_ff,
        lff,
        f"Ω_ff is positive definite (λ_min = {lff:.4g}): affinely localizable by the leaders"
        if ok_ff
        else f"Ω_ff is not positive definite (λ_min = {lff:.3e}): the followers are not "
        "affinely localizable by these leaders",
    )
    if not ok_ff:
        detail = "not decided: Ω_ff is not positive definite (sparse check needs it)"
        return [
            *out,
            Check("stress.psd", False, None, detail),
            Check("stress.rank", False, None, detail),
            out_ff,
        ]
    om_fl = om[fol][:, lead].toarray()
    schur = om[lead][:, lead].toarray() - om[lead][:, fol] @ spla.splu(om_ff).solve(om_fl)
    ls = np.linalg.eigvalsh(0.5 * (schur + schur.T))
    psd = bool(ls[0] >= -rtol * scale)
    rank = f.n_f + int((np.abs(ls) > rtol * scale).sum())
    want = n - d - 1
    out.append(
        Check(
            "stress.psd",
            psd,
            float(ls[0]),
            f"Ω is positive semi-definite (Ω_ff ≻ 0 and λ_min of the Schur complement = "
            f"{ls[0]:.3e})"
            if psd
            else f"Ω is not positive semi-definite: the Schur complement has λ_min = {ls[0]:.4g}",
        )
    )
    out.append(
        Check(
            "stress.rank",
            rank == want,
            float(rank),
            f"rank Ω = {rank} = n-d-1"
            if rank == want
            else f"rank Ω = {rank}, but n-d-1 = {want} is required",
        )
    )
    out.append(out_ff)
    return out
