"""Tests of the stress-matrix design SDP (slaft.formation.design)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from slaft.errors import FormationError
from slaft.formation import design as design_module
from slaft.formation.design import StressDesign, design_stress, equilibrium_stress_basis
from slaft.formation.stress import stress_matrix

# --------------------------------------------------------------------------- cases

# The paper's 2-D study (docs/clarifications.md §9), 0-based.
HEX_ANGLES = np.deg2rad([60, 0, -60, -120, 180, 120])
HEX_R = np.column_stack([np.cos(HEX_ANGLES), np.sin(HEX_ANGLES)])
HEX_EDGES = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [2, 3], [0, 5], [0, 2], [3, 5], [1, 4]])
HEX_LEADERS = [0, 1, 2]
HEX_REF = 2.3641 / 6 * np.array([2, 2, 2, 2, 1, 1, -1, -1, -1], dtype=float)
# Printed in the paper:
HEX_EIG = [0.0, 0.0, 0.0, 0.788, 2.3641, 2.3641]
HEX_EIG_FF = [0.0676, 0.3940, 2.2965]


def cube_case() -> tuple[np.ndarray, np.ndarray, list[int], np.ndarray]:
    """Cube corners + centre; 12 cube edges, 8 spokes (0.25), 4 body diagonals (-0.375)."""
    corners = np.array([[x, y, z] for x in (1, -1) for y in (1, -1) for z in (1, -1)], float)
    r = np.vstack([corners, np.zeros(3)])
    centre = 8
    cube, diag = [], []
    for i in range(8):
        for j in range(i + 1, 8):
            dist = int(np.sum(corners[i] != corners[j]))
            if dist == 1:
                cube.append([i, j])
            elif dist == 3:
                diag.append([i, j])
    spokes = [[i, centre] for i in range(8)]
    edges = np.array(cube + spokes + diag)
    stresses = np.array([0.25] * 12 + [0.25] * 8 + [-0.375] * 4)
    lead_pts = [(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)]
    leaders = [int(np.flatnonzero((corners == p).all(axis=1))[0]) for p in lead_pts]
    return r, edges, leaders, stresses


def complete_edges(n: int) -> np.ndarray:
    iu = np.triu_indices(n, 1)
    return np.column_stack(iu).astype(np.int64)


def delaunay_plus(n: int, extra: int, seed: int, d: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Random generic points, Delaunay edges plus ``extra`` random non-edges."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(-1.0, 1.0, (n, d))
    simp = Delaunay(r).simplices
    pairs = np.concatenate([simp[:, [a, b]] for a in range(d + 1) for b in range(a + 1, d + 1)])
    edges = {tuple(sorted(map(int, pq))) for pq in pairs}
    rest = [pq for pq in map(tuple, complete_edges(n).tolist()) if pq not in edges]
    pick = rng.choice(len(rest), size=min(extra, len(rest)), replace=False)
    edges |= {rest[i] for i in pick}
    return r, np.array(sorted(edges), dtype=np.int64)


def complement_basis(r: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the complement of span[r 1] (independent of the module)."""
    n = r.shape[0]
    u, _, _ = np.linalg.svd(np.column_stack([r, np.ones(n)]), full_matrices=True)
    return u[:, r.shape[1] + 1 :]


def lam_min_range(omega: np.ndarray, r: np.ndarray) -> float:
    q = complement_basis(r)
    return float(np.linalg.eigvalsh(q.T @ omega @ q)[0])


def equilibrium_residual(omega: np.ndarray, r: np.ndarray) -> float:
    r1 = np.column_stack([r, np.ones(r.shape[0])])
    return float(np.abs(omega @ r1).max() / max(np.abs(omega).max(), 1e-300))


def proportionality(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine of the angle between two stress vectors (1 = positively proportional)."""
    return float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))


# --------------------------------------------------------------------------- stress_matrix


def test_stress_matrix_matches_incidence_definition() -> None:
    rng = np.random.default_rng(0)
    n = 7
    edges = complete_edges(n)[rng.choice(21, 12, replace=False)]
    w = rng.normal(size=12)
    h = np.zeros((12, n))
    for k, (i, j) in enumerate(edges):  # explicit loop: independent of the vectorised code
        h[k, i], h[k, j] = 1.0, -1.0
    omega = stress_matrix(w, edges, n)
    np.testing.assert_allclose(omega, h.T @ np.diag(w) @ h, atol=1e-14)
    for k, (i, j) in enumerate(edges):
        assert omega[i, j] == pytest.approx(-w[k])
    np.testing.assert_allclose(omega.sum(axis=1), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("stresses", "edges", "n", "match"),
    [
        ([1.0], [[0, 3]], 3, "out of range"),
        ([1.0], [[1, 1]], 3, "self edge"),
        ([1.0, 2.0], [[0, 1]], 3, "2 stresses given for 1 edges"),
        ([np.nan], [[0, 1]], 3, "non-finite"),
        ([1.0], [[0, 1, 2]], 3, "pairs"),
        ([1.0], [[0.5, 1]], 3, "integers"),
        ([1.0], [[0, 1]], 0, "positive integer"),
    ],
)
def test_stress_matrix_bad_input(stresses, edges, n, match) -> None:
    with pytest.raises(FormationError, match=match):
        stress_matrix(stresses, edges, n)


# --------------------------------------------------------------------------- basis


@pytest.mark.parametrize(("n", "d"), [(6, 2), (7, 2), (6, 3), (8, 3)])
def test_equilibrium_basis_complete_graph(n: int, d: int) -> None:
    rng = np.random.default_rng(n + 10 * d)
    r = rng.normal(size=(n, d))
    edges = complete_edges(n)
    b = equilibrium_stress_basis(r, edges)
    # Generic K_n is infinitesimally rigid: dimension m - (d n - d(d+1)/2).
    assert b.shape == (len(edges), len(edges) - (d * n - d * (d + 1) // 2))
    np.testing.assert_allclose(b.T @ b, np.eye(b.shape[1]), atol=1e-12)
    for col in b.T:
        assert equilibrium_residual(stress_matrix(col, edges, n), r) < 1e-12


def test_equilibrium_basis_contains_known_stresses() -> None:
    b = equilibrium_stress_basis(HEX_R, HEX_EDGES)
    assert b.shape == (9, 1)
    assert abs(proportionality(b[:, 0], HEX_REF)) == pytest.approx(1.0, abs=1e-12)
    r, edges, _, known = cube_case()
    b3 = equilibrium_stress_basis(r, edges)
    # The known stress lies in the space: its projection is itself.
    np.testing.assert_allclose(b3 @ (b3.T @ known), known, atol=1e-12)


def test_equilibrium_basis_empty_for_tree() -> None:
    r = np.random.default_rng(3).normal(size=(5, 2))
    assert equilibrium_stress_basis(r, [[0, 1], [1, 2], [2, 3], [3, 4]]).shape == (4, 0)


# --------------------------------------------------------------------------- paper cases


def test_paper_2d_spectra_reproduced() -> None:
    des = design_stress(HEX_R, HEX_EDGES, HEX_LEADERS, normalization="max_eig", value=2.3641)
    assert isinstance(des, StressDesign)
    assert des.stress_space_dim == 1
    np.testing.assert_array_equal(des.edges, HEX_EDGES)
    np.testing.assert_allclose(np.linalg.eigvalsh(des.omega), HEX_EIG, atol=5e-5)
    ff = np.ix_([3, 4, 5], [3, 4, 5])
    np.testing.assert_allclose(np.linalg.eigvalsh(des.omega[ff]), HEX_EIG_FF, atol=5e-5)
    # The designed stress is the paper's one (its space is 1-D; PSD fixes the sign).
    assert proportionality(des.stresses, HEX_REF) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(des.stresses, HEX_REF, atol=5e-5)
    np.testing.assert_allclose(des.omega, stress_matrix(des.stresses, HEX_EDGES, 6), atol=1e-14)
    assert des.lambda_min == pytest.approx(0.788, abs=5e-4)


@pytest.mark.parametrize("formulation", ["stress", "nullspace"])
@pytest.mark.parametrize("objective", ["rank", "follower"])
def test_paper_2d_any_objective_gives_reference_stress(objective: str, formulation: str) -> None:
    des = design_stress(HEX_R, HEX_EDGES, HEX_LEADERS, objective=objective, formulation=formulation)
    assert proportionality(des.stresses, HEX_REF) == pytest.approx(1.0, abs=1e-7)
    assert np.trace(des.omega) == pytest.approx(3.0)  # default trace Ω = n - d - 1


def test_paper_3d_cube_design() -> None:
    r, edges, leaders, known = cube_case()
    # The design notes' stress is valid (checks the case data and stress_matrix).
    om_known = stress_matrix(known, edges, 9)
    assert equilibrium_residual(om_known, r) < 1e-14
    eig_known = np.linalg.eigvalsh(om_known)
    assert np.all(eig_known[:4] > -1e-12) and np.count_nonzero(eig_known > 1e-9) == 5

    des = design_stress(r, edges, leaders)
    eig = np.linalg.eigvalsh(des.omega)
    assert np.count_nonzero(np.abs(eig) < 1e-9) == 4 and eig[4] > 1e-3  # PSD, rank 5
    assert equilibrium_residual(des.omega, r) < 1e-12
    fol = np.setdiff1d(np.arange(9), leaders)
    assert np.linalg.eigvalsh(des.omega[np.ix_(fol, fol)])[0] > 1e-3
    # Optimality: not worse than the known stress under the same normalisation (trace 5).
    known_scaled = om_known * 5.0 / np.trace(om_known)
    assert des.lambda_min >= lam_min_range(known_scaled, r) - 1e-9
    assert des.lambda_min == pytest.approx(lam_min_range(des.omega, r), abs=1e-12)


# --------------------------------------------------------------------------- optimality


@pytest.mark.parametrize(("n", "d"), [(5, 2), (7, 2), (6, 3)])
def test_complete_graph_reaches_analytic_optimum(n: int, d: int) -> None:
    # On K_n every Ω = Q M Qᵀ is a stress matrix; with trace n-d-1 the best is M = I:
    # λ_min = 1 and Ω the orthogonal projector onto the complement of span[r 1].
    r = np.random.default_rng(n).normal(size=(n, d))
    des = design_stress(r, complete_edges(n))
    assert des.lambda_min == pytest.approx(1.0, abs=1e-7)
    q = complement_basis(r)
    np.testing.assert_allclose(des.omega, q @ q.T, atol=1e-7)


def naive_designs(r: np.ndarray, edges: np.ndarray) -> list[np.ndarray]:
    """First basis stress, and the mean of the basis, each with trace Ω = n - d - 1."""
    n, d = r.shape
    b = equilibrium_stress_basis(r, edges)
    out = []
    for w in (b[:, 0], b.mean(axis=1)):
        om = stress_matrix(w, edges, n)
        tr = np.trace(om)
        assert abs(tr) > 1e-6
        out.append(om * (n - d - 1) / tr)
    return out


def test_sdp_beats_naive_stresses() -> None:
    r, edges = delaunay_plus(10, 8, seed=5)
    des = design_stress(r, edges)
    assert des.stress_space_dim >= 2
    assert des.lambda_min > 0.05
    for om in naive_designs(r, edges):
        naive = lam_min_range(om, r)
        assert naive < des.lambda_min - 1e-3  # strictly worse
    # No random combination of equilibrium stresses (same normalisation) does better.
    b = equilibrium_stress_basis(r, edges)
    rng = np.random.default_rng(1)
    c_opt = b.T @ des.stresses
    for _ in range(200):
        c = c_opt + 0.3 * np.linalg.norm(c_opt) * rng.normal(size=c_opt.size) / c_opt.size
        om = stress_matrix(b @ c, edges, 10)
        tr = np.trace(om)
        if tr > 0:
            assert lam_min_range(om * 7.0 / tr, r) <= des.lambda_min + 1e-8


@pytest.mark.parametrize("normalization", ["trace", "max_eig", "none"])
@pytest.mark.parametrize("objective", ["rank", "follower"])
def test_solvers_and_formulations_agree(objective: str, normalization: str) -> None:
    r, edges = delaunay_plus(9, 6, seed=2)
    leaders = [0, 1, 2]
    vals = {}
    for solver, formulation in [
        ("ipm", "stress"),
        ("clarabel", "stress"),
        ("clarabel", "nullspace"),
        ("scs", "stress"),
    ]:
        des = design_stress(
            r,
            edges,
            leaders,
            objective=objective,
            normalization=normalization,
            solver=solver,
            formulation=formulation,
        )
        vals[(solver, formulation)] = des.lambda_min
    ref = vals[("ipm", "stress")]
    for key, v in vals.items():
        rel = 1e-4 if key[0] == "scs" else 1e-6
        assert v == pytest.approx(ref, rel=rel), key


def test_max_eig_normalisation_optimises_condition_number() -> None:
    r, edges = delaunay_plus(10, 10, seed=7)
    by_trace = design_stress(r, edges)
    by_eig = design_stress(r, edges, normalization="max_eig", value=3.0)
    lam_t = np.linalg.eigvalsh(by_trace.omega)[3:]
    lam_e = np.linalg.eigvalsh(by_eig.omega)[3:]
    assert lam_e[-1] == pytest.approx(3.0, rel=1e-12)
    assert by_eig.lambda_min == pytest.approx(lam_e[0], rel=1e-12)
    # Each design is best for its own scale-free measure.
    assert lam_e[0] / lam_e[-1] >= lam_t[0] / lam_t[-1] - 1e-8
    assert lam_t[0] / lam_t.mean() >= lam_e[0] / lam_e.mean() - 1e-8
    none = design_stress(r, edges, normalization="none")
    assert np.trace(none.omega) == pytest.approx(1.0, rel=1e-6)
    assert proportionality(none.stresses, by_trace.stresses) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("leaders", [[0, 1, 2], [0, 1, 2, 3, 4]])
def test_follower_objective(leaders: list[int]) -> None:
    r, edges = delaunay_plus(10, 8, seed=5)
    fol = np.setdiff1d(np.arange(10), leaders)
    by_rank = design_stress(r, edges, leaders)
    by_ff = design_stress(r, edges, leaders, objective="follower")
    lam_ff = np.linalg.eigvalsh(by_ff.omega[np.ix_(fol, fol)])[0]
    assert by_ff.lambda_min == pytest.approx(lam_ff, rel=1e-12)
    assert lam_ff >= np.linalg.eigvalsh(by_rank.omega[np.ix_(fol, fol)])[0] - 1e-9
    assert np.trace(by_ff.omega) == pytest.approx(7.0)
    eig = np.linalg.eigvalsh(by_ff.omega)
    assert np.all(np.abs(eig[:3]) < 1e-9) and eig[3] > 1e-4  # still PSD of rank n-d-1
    assert equilibrium_residual(by_ff.omega, r) < 1e-10


def test_affine_invariance() -> None:
    r, edges = delaunay_plus(10, 8, seed=5)
    rng = np.random.default_rng(11)
    a = rng.normal(size=(2, 2)) + 2 * np.eye(2)
    assert abs(np.linalg.det(a)) > 0.5
    r2 = r @ a.T + np.array([3.0, -7.0])
    d1, d2 = design_stress(r, edges), design_stress(r2, edges)
    assert d1.stress_space_dim == d2.stress_space_dim
    assert proportionality(d1.stresses, d2.stresses) == pytest.approx(1.0, abs=1e-7)
    assert d1.lambda_min == pytest.approx(d2.lambda_min, rel=1e-7)
    h1 = design_stress(HEX_R, HEX_EDGES)
    h2 = design_stress(HEX_R @ a.T + 5.0, HEX_EDGES)
    assert proportionality(h1.stresses, h2.stresses) == pytest.approx(1.0, abs=1e-10)


@pytest.mark.parametrize("normalization", ["trace", "max_eig"])
def test_value_only_scales_the_design(normalization: str) -> None:
    r, edges = delaunay_plus(12, 10, seed=4)
    leaders = [0, 1, 2, 3]
    base = design_stress(r, edges, leaders, objective="follower", normalization=normalization)
    unit = 9.0 if normalization == "trace" else 1.0
    for value in (1e-6, 1e6):
        des = design_stress(
            20.0 * r, edges, leaders, objective="follower", normalization=normalization, value=value
        )
        np.testing.assert_allclose(des.stresses, base.stresses * value / unit, rtol=1e-6)
        assert des.lambda_min == pytest.approx(base.lambda_min * value / unit, rel=1e-7)


def test_larger_3d_delaunay_design() -> None:
    r, edges = delaunay_plus(40, 20, seed=3, d=3)
    des = design_stress(r, edges, [0, 1, 2, 3])
    assert des.solver == "ipm"
    eig = np.linalg.eigvalsh(des.omega)
    assert np.all(np.abs(eig[:4]) < 1e-8) and eig[4] > 1e-5
    assert equilibrium_residual(des.omega, r) < 1e-10
    assert des.lambda_min == pytest.approx(lam_min_range(des.omega, r), rel=1e-9)


def test_fallback_when_ipm_does_not_converge(monkeypatch: pytest.MonkeyPatch) -> None:
    r, edges = delaunay_plus(9, 6, seed=2)
    good = design_stress(r, edges)

    def no_convergence(bz, w0, gs, blocks, **kwargs):  # type: ignore[no-untyped-def]
        return np.zeros(bz.shape[1]), 0.0, False

    monkeypatch.setattr(design_module, "_ipm", no_convergence)
    des = design_stress(r, edges)
    assert des.solver == "clarabel (ipm did not converge)"
    assert des.lambda_min == pytest.approx(good.lambda_min, rel=1e-6)


def test_scs_used_when_clarabel_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    import cvxpy as cp

    monkeypatch.setattr(cp, "installed_solvers", lambda: ["SCS"])
    des = design_stress(HEX_R, HEX_EDGES, solver="clarabel")
    assert des.solver == "scs"
    assert proportionality(des.stresses, HEX_REF) == pytest.approx(1.0, abs=1e-6)


# --------------------------------------------------------------------------- failures


def test_cycle_has_no_stress() -> None:
    a = np.deg2rad([0, 70, 150, 200, 290])
    r = np.column_stack([np.cos(a), 0.7 * np.sin(a)])
    with pytest.raises(FormationError, match="stress-space dimension 0"):
        design_stress(r, [[0, 1], [1, 2], [2, 3], [3, 4], [4, 0]])


def test_tree_has_no_stress() -> None:
    r = np.random.default_rng(2).normal(size=(6, 3))
    with pytest.raises(FormationError, match="no nonzero equilibrium stress"):
        design_stress(r, [[0, 1], [0, 2], [0, 3], [3, 4], [3, 5]])


def test_not_universally_rigid_raises_with_numbers() -> None:
    # K4 carries a stress, but the fifth agent hangs on two edges: rank Ω ≤ 1 < n-d-1 = 2.
    r = np.array([[1.0, 0.1], [-0.2, 1.0], [-1.0, -0.3], [0.4, -1.0], [2.0, 1.5]])
    edges = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3], [4, 0], [4, 1]]
    with pytest.raises(FormationError, match=r"dimension 1.*λ_min\(QᵀΩQ\) = ") as info:
        design_stress(r, edges)
    assert "not universally rigid" in str(info.value)


def test_leaders_not_spanning() -> None:
    r, edges = delaunay_plus(8, 6, seed=1)
    r[[0, 1, 2]] = [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]]
    with pytest.raises(FormationError, match="affinely span"):
        design_stress(r, edges, [0, 1, 2])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"nominal": np.zeros((6, 4))}, "2 or 3 columns"),
        ({"nominal": [[0, 0], [1, 0], [np.inf, 0], [0, 1], [1, 1], [2, 2]]}, "non-finite"),
        ({"nominal": np.r_[HEX_R[:5], HEX_R[:1]]}, "coincide"),
        ({"nominal": np.column_stack([np.arange(6.0), 2 * np.arange(6.0)])}, "affinely span"),
        ({"edges": [[0, 1], [1, 6]]}, "out of range"),
        ({"edges": [[0, 1], [1, 0]]}, "repeats"),
        ({"edges": []}, "empty"),
        ({"leaders": [0, 1]}, "at least d\\+1"),
        ({"leaders": [0, 0, 1]}, "twice"),
        ({"objective": "follower"}, "needs the leaders"),
        ({"objective": "max"}, "objective"),
        ({"normalization": "frobenius"}, "normalization"),
        ({"normalization": "none", "value": 2.0}, "takes no value"),
        ({"value": -1.0}, "positive"),
        ({"value": float("nan")}, "positive"),
        ({"solver": "mosek"}, "solver"),
        ({"formulation": "direct"}, "formulation"),
        ({"formulation": "nullspace", "solver": "ipm"}, "formulation='stress' only"),
        ({"tol": 0.0}, "tol"),
    ],
)
def test_bad_inputs(kwargs: dict, match: str) -> None:
    args = {"nominal": HEX_R, "edges": HEX_EDGES, "leaders": None}
    args.update(kwargs)
    with pytest.raises(FormationError, match=match):
        design_stress(args.pop("nominal"), args.pop("edges"), args.pop("leaders"), **args)


# --------------------------------------------------------------------------- properties


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(5, 9),
    d=st.sampled_from([2, 3]),
    drop=st.integers(0, 6),
)
def test_property_designed_stress_is_valid(seed: int, n: int, d: int, drop: int) -> None:
    """Complete graphs minus a few edges: success gives a valid, optimal-looking Ω."""
    rng = np.random.default_rng(seed)
    r = rng.normal(size=(n, d))
    edges = complete_edges(n)
    edges = edges[np.sort(rng.choice(len(edges), len(edges) - drop, replace=False))]
    try:
        des = design_stress(r, edges)
    except FormationError as exc:
        # Allowed only for a genuine reason, stated in the message.
        assert "stress" in str(exc)
        return
    eig = np.linalg.eigvalsh(des.omega)
    scale = eig[-1]
    assert equilibrium_residual(des.omega, r) < 1e-9
    assert np.all(np.abs(eig[: d + 1]) < 1e-9 * scale)
    assert eig[d + 1] > 0  # PSD with rank n-d-1
    assert np.trace(des.omega) == pytest.approx(n - d - 1)
    assert 0 < des.lambda_min <= 1.0 + 1e-9
    assert des.lambda_min == pytest.approx(lam_min_range(des.omega, r), rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(des.omega, stress_matrix(des.stresses, edges, n), atol=1e-14)
    # Nothing in a random direction of the stress space beats it.
    b = equilibrium_stress_basis(r, edges)
    c_opt = b.T @ des.stresses
    for _ in range(20):
        c = c_opt + 0.1 * np.linalg.norm(c_opt) * rng.normal(size=c_opt.size)
        om = stress_matrix(b @ c, edges, n)
        tr = np.trace(om)
        if tr > 0:
            assert lam_min_range(om * (n - d - 1) / tr, r) <= des.lambda_min + 1e-8
