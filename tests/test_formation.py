"""Formation mathematics: graph, stress matrix, Assumption 1 diagnostics, bearing Laplacian,
Lemma 1, and the paper's analysis tools (PE, Theorem 1 bound, Proposition 1)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from slaft.analysis import measured_decay_rate, pe_alpha, proposition1, rate_bound
from slaft.errors import FormationError, SlaftError
from slaft.formation import (
    BearingLaplacian,
    Formation,
    bearing_laplacian,
    bearing_laplacian_ff,
    bearing_localizability,
    bearings,
    block_index,
    check_assumption1,
    circuit_formation,
    localize_static,
    paper_2d_formation,
    paper_3d_formation,
    stress_blocks,
    stress_matrix,
    target_followers,
)

SQUARE = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
SQUARE_EDGES = [[0, 1], [0, 2], [1, 3], [2, 3], [0, 3], [1, 2]]


def random_affine(d: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((d, d)) + 2 * np.eye(d)
    return A, rng.standard_normal(d)


# ------------------------------------------------------------------------------ graph
def test_incidence_orientation_gives_edge_vectors() -> None:
    f = paper_3d_formation()
    e = f.incidence @ f.nominal
    np.testing.assert_allclose(e, f.nominal[f.edges[:, 1]] - f.nominal[f.edges[:, 0]])
    assert f.incidence.shape == (24, 9)


def test_neighbour_sets_split_into_leaders_and_followers() -> None:
    f = paper_2d_formation()
    for i in range(f.n):
        nl, nf = f.neighbors(i, kind="leaders"), f.neighbors(i, kind="followers")
        assert sorted(nl + nf) == f.neighbors(i)
        assert all(f.is_leader[j] for j in nl) and not any(f.is_leader[j] for j in nf)
    assert f.neighbors(3) == [0, 2, 4, 5]  # rung 3-4, sensing 1-4, follower triangle


def test_networkx_round_trip() -> None:
    f = paper_2d_formation()
    g = f.to_networkx()
    assert isinstance(g, nx.Graph) and g.number_of_edges() == f.m
    back = Formation.from_networkx(g)
    assert back.leaders.tolist() == f.leaders.tolist()
    np.testing.assert_allclose(stress_matrix(back), stress_matrix(f))


def test_sensing_only_edges_have_zero_stress() -> None:
    f = paper_2d_formation()
    assert f.m == 11 and f.stress_edges.shape == (9, 2) and f.sensing_edges.shape == (11, 2)
    bare = paper_2d_formation(sensing_edges=False)
    np.testing.assert_allclose(stress_matrix(f), stress_matrix(bare))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(nominal=[[0, 0], [1, 0], [0, 1]]), "at least d\\+2"),
        (dict(nominal=[[0, 0, 0, 0]] * 6), "2 or 3 columns"),
        (dict(nominal=[[0, 0], [1, 0], [0, 1], [0, 0]]), "agents 0 and 3 coincide"),
        (dict(nominal=[[0, 0], [1, 0], [0, np.nan], [1, 1]]), "non-finite"),
        (dict(edges=[[0, 1], [1, 1]]), "self edge"),
        (dict(edges=[[0, 1], [1, 0], [0, 2], [2, 3]]), "repeats edges\\[0\\]"),
        (dict(edges=[[0, 1], [0, 7], [2, 3]]), "out of range"),
        (dict(edges=[[0, 1], [2, 3]]), "disconnected"),
        (dict(edges=[[0, 1.5], [0, 2], [1, 3], [2, 3]]), "integers"),
        (dict(leaders=[0, 1]), "at least d\\+1 = 3 leaders"),
        (dict(leaders=[0, 0, 1]), "listed twice"),
        (dict(leaders=[0, 1, 2, 3]), "at least one follower"),
        (dict(leaders=[0, 1, 9]), "out of range"),
        (dict(stresses=[1.0, 2.0]), "one value per edge"),
    ],
)
def test_bad_formations_raise_formation_error(kwargs: dict, match: str) -> None:
    args = dict(nominal=SQUARE, edges=SQUARE_EDGES, leaders=[0, 1, 2])
    args.update(kwargs)
    with pytest.raises(FormationError, match=match):
        Formation(**args)
    assert issubclass(FormationError, ValueError) and issubclass(FormationError, SlaftError)


def test_sensing_edge_repeating_a_stress_edge_is_rejected() -> None:
    with pytest.raises(FormationError, match="sensing_edges"):
        Formation.from_parts(SQUARE, SQUARE_EDGES[:4], [0, 1, 2], sensing_edges=[[1, 0]])


# ------------------------------------------------------------------------------ stress
def test_stress_matrix_sign_convention() -> None:
    """Ω_ij = -ϖ_ij, Ω_ii = Σ_k ϖ_ik (Section 2.1)."""
    f = paper_2d_formation()
    om = stress_matrix(f)
    w = dict(zip(map(tuple, f.edges.tolist()), f.stresses, strict=True))
    for (i, j), wij in w.items():
        assert om[i, j] == om[j, i] == -wij
    for i in range(f.n):
        assert om[i, i] == pytest.approx(sum(v for (a, b), v in w.items() if i in (a, b)))


@pytest.mark.parametrize("make", [paper_2d_formation, paper_3d_formation])
def test_paper_formations_satisfy_assumption1(make) -> None:
    rep = check_assumption1(make())
    assert rep.ok, str(rep)
    assert [c.name for c in rep] == [
        "nominal.affine_span", "leaders.affine_span", "stress.equilibrium", "stress.psd",
        "stress.rank", "stress.follower_block",
    ]  # fmt: skip


def test_paper_2d_spectra() -> None:
    f = paper_2d_formation()
    _, _, _, om_ff = stress_blocks(f)
    np.testing.assert_allclose(
        np.linalg.eigvalsh(stress_matrix(f)), [0, 0, 0, 0.788, 2.3641, 2.3641], atol=5e-5
    )
    np.testing.assert_allclose(np.linalg.eigvalsh(om_ff), [0.0676, 0.3940, 2.2965], atol=5e-5)


def test_assumption1_diagnoses_each_failure() -> None:
    f = paper_2d_formation()
    w = f.stresses.copy()
    bad_eq = check_assumption1(f.with_stresses(w + 0.1 * (np.arange(f.m) % 2)))
    assert not bad_eq["stress.equilibrium"].passed
    assert "not an equilibrium stress" in bad_eq["stress.equilibrium"].detail
    neg = check_assumption1(f.with_stresses(-w))
    assert not neg["stress.psd"].passed and neg["stress.psd"].value < -0.5
    zero = check_assumption1(f.with_stresses(np.zeros(f.m)))
    assert not zero["stress.rank"].passed and "rank Ω = 0" in zero["stress.rank"].detail
    assert not zero["stress.follower_block"].passed
    # collinear leaders: r_0, r_3 and the centre... use leaders 1, 4 and a third on their line
    r = f.nominal.copy()
    r[2] = 0.5 * (r[1] + r[4])  # agent 2 between agents 1 and 4: leaders 1, 2, 4 collinear
    f2 = Formation(r, f.edges, [1, 2, 4], f.stresses, f.sensing)
    rep = check_assumption1(f2)
    assert not rep["leaders.affine_span"].passed
    assert "do not affinely span" in rep["leaders.affine_span"].detail
    assert not check_assumption1(Formation(SQUARE, SQUARE_EDGES, [0, 1, 2])).ok


@pytest.mark.parametrize("seed", range(3))
def test_target_followers_recover_any_affine_image(seed: int) -> None:
    """p_f* = -Ω_ff⁻¹ Ω_fl p_l* for every p* = A r + b (affine localizability)."""
    for f in (paper_2d_formation(), paper_3d_formation()):
        A, b = random_affine(f.d, seed)
        p = f.nominal @ A.T + b
        np.testing.assert_allclose(target_followers(f, p[f.leaders]), p[f.followers], atol=1e-10)
        stack = np.stack([p, 2 * p])
        np.testing.assert_allclose(
            target_followers(f, stack[:, f.leaders]), stack[:, f.followers], atol=1e-9
        )


# ------------------------------------------------------------------------------ bearings
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.sampled_from([2, 3]))
def test_bearing_laplacian_null_space_and_psd(seed: int, d: int) -> None:
    """span(1 ⊗ I_d, p) ⊆ Null(L_B) and L_B ⪰ 0 (Section 2.3)."""
    rng = np.random.default_rng(seed)
    n = 7
    p = rng.standard_normal((n, d)) * 10
    edges = np.array(
        [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.6 or j == i + 1]
    )
    lb = bearing_laplacian(p, edges)
    np.testing.assert_allclose(lb, lb.T, atol=1e-12)
    assert np.linalg.eigvalsh(lb)[0] > -1e-10
    for c in range(d):
        one = np.zeros((n, d))
        one[:, c] = 1
        assert np.abs(lb @ one.ravel()).max() < 1e-10
    assert np.abs(lb @ p.ravel()).max() < 1e-9 * np.abs(p).max()


def test_dense_and_sparse_bearing_laplacians_agree() -> None:
    f = paper_3d_formation()
    p = f.nominal * 3 + 1
    dense = bearing_laplacian(p, f.edges, sparse=False)
    sparse = bearing_laplacian(p, f.edges, sparse=True)
    assert sp.issparse(sparse) and not sp.issparse(dense)
    np.testing.assert_allclose(sparse.toarray(), dense, atol=1e-14)
    stack = bearing_laplacian(np.stack([p, 2 * p + 1]), f.edges)
    np.testing.assert_allclose(stack[0], dense, atol=1e-14)
    np.testing.assert_allclose(stack[1], dense, atol=1e-14)  # bearings are scale-invariant


def test_bearing_laplacian_matches_kronecker_definition() -> None:
    """L_B = H̄ᵀ Π H̄ with H̄ = H ⊗ I_d, Π = blockdiag(π_gk), built literally."""
    f = paper_2d_formation()
    p = f.nominal @ np.array([[2.0, 0.3], [0.0, 1.0]]).T
    g, _ = bearings(p, f.edges)
    H = f.incidence.toarray()
    Hbar = np.kron(H, np.eye(2))
    Pi = np.zeros((2 * f.m, 2 * f.m))
    for k in range(f.m):
        Pi[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = np.eye(2) - np.outer(g[k], g[k])
    np.testing.assert_allclose(bearing_laplacian(p, f.edges), Hbar.T @ Pi @ Hbar, atol=1e-14)


@pytest.mark.parametrize("make", [paper_2d_formation, paper_3d_formation])
def test_static_localization_is_exact(make) -> None:
    """Lemma 1 (iii): p_f = -L_Bff⁻¹ L_Bfl p_l from the bearings alone."""
    f = make()
    A, b = random_affine(f.d, 7)
    p = f.nominal @ A.T + b
    np.testing.assert_allclose(localize_static(f, p), p[f.followers], atol=1e-9)
    lb = BearingLaplacian.at(f, p)
    np.testing.assert_allclose(
        lb.ff @ p[f.followers].ravel(), -(lb.fl @ p[f.leaders].ravel()), atol=1e-9
    )


def test_prism_is_not_bearing_localizable_under_any_affine_map() -> None:
    bare = paper_2d_formation(sensing_edges=False)
    full = paper_2d_formation()
    for seed in range(3):
        A, b = random_affine(2, seed)
        p = bare.nominal @ A.T + b
        c = bearing_localizability(bare, p)
        assert not c.passed and "singular" in c.detail
        assert bearing_localizability(full, p).passed
    assert bearing_localizability(full).value == pytest.approx(0.275, abs=5e-4)
    with pytest.raises(FormationError, match="singular"):
        localize_static(bare, bare.nominal)


def test_bearing_laplacian_ff_blocks_follow_follower_order() -> None:
    f = paper_3d_formation()
    p = f.nominal * 2
    full = bearing_laplacian(p, f.edges)
    idx = block_index(f.followers, 3)
    np.testing.assert_allclose(bearing_laplacian_ff(f, p), full[np.ix_(idx, idx)], atol=1e-12)


@settings(max_examples=12, deadline=None)
@given(n=st.integers(10, 120), d=st.sampled_from([2, 3]), seed=st.integers(0, 1000))
def test_circuit_formation_satisfies_assumption1(n: int, d: int, seed: int) -> None:
    """Sums of (d+2)-point circuit stresses: equilibrium, Ω ⪰ 0, rank n-d-1, Ω_ff ≻ 0; the
    dense and the sparse (Schur complement) checks agree."""
    import slaft.formation.stress as stress_mod

    f = circuit_formation(n, d, seed=seed)
    dense = check_assumption1(f)
    assert dense.ok, str(dense)
    old = stress_mod.DENSE_LIMIT
    try:
        stress_mod.DENSE_LIMIT = 0
        sparse = check_assumption1(f)
    finally:
        stress_mod.DENSE_LIMIT = old
    assert [c.passed for c in sparse] == [c.passed for c in dense]
    assert sparse["stress.follower_block"].value == pytest.approx(
        dense["stress.follower_block"].value, rel=1e-6
    )
    assert bearing_localizability(f).passed


def test_coincident_neighbours_have_no_bearing() -> None:
    with pytest.raises(FormationError, match="coincide"):
        bearings([[0, 0], [0, 0]], [[0, 1]])


# ------------------------------------------------------------------------------ theory
def test_pe_alpha_of_constant_laplacian_is_window_times_lambda_min() -> None:
    t = np.linspace(0, 10, 1001)
    L = np.diag([0.5, 2.0])
    res = pe_alpha(t, np.broadcast_to(L, (t.size, 2, 2)), window=2.0)
    assert res.alpha == pytest.approx(1.0, rel=1e-9)
    assert res.l_bm == pytest.approx(2.0) and res.holds


def test_pe_fails_for_a_persistently_singular_laplacian() -> None:
    t = np.linspace(0, 10, 501)
    L = np.broadcast_to(np.diag([0.0, 1.0]), (t.size, 2, 2))
    res = pe_alpha(t, L, window=3.0)
    assert res.alpha == pytest.approx(0.0, abs=1e-12) and not res.holds
    assert rate_bound(res.alpha, 3.0, res.l_bm, 1.0) == 0.0


def test_pe_bad_input() -> None:
    with pytest.raises(SlaftError, match="fit in the record"):
        pe_alpha(np.linspace(0, 1, 11), np.zeros((11, 2, 2)), window=5.0)


def test_rate_bound_keeps_k_delta() -> None:
    """docs/clarifications.md §7: γ ≥ k_δ α / (T (1 + k_δ L_BM T)²)."""
    assert rate_bound(2.0, 1.0, 1.0, 3.0) == pytest.approx(3 * 2 / (1 + 3) ** 2)


def test_theorem1_bound_holds_on_a_linear_time_varying_system() -> None:
    """The bound is a lower bound on the measured rate of ẋ = -k L(t) x."""
    k = 2.0
    t = np.linspace(0, 20, 20001)
    dt = t[1] - t[0]
    L = np.stack([np.diag([1 + np.sin(s), 1 - np.sin(s)]) for s in t])
    x = np.array([1.0, -1.0])
    norms = [np.linalg.norm(x)]
    for j in range(t.size - 1):
        x = x - dt * k * L[j] @ x
        norms.append(np.linalg.norm(x))
    res = pe_alpha(t, L, window=2 * np.pi)
    bound = rate_bound(res.alpha, res.window, res.l_bm, k)
    measured = measured_decay_rate(t, np.array(norms))
    assert 0 < bound < measured


def test_proposition1_margin() -> None:
    f = paper_2d_formation()
    _, _, _, om_ff = stress_blocks(f)
    lam = float(np.linalg.eigvalsh(om_ff)[0])
    z = np.zeros((3, 2))
    ok = proposition1(1.0, lam, 3, z + 0.01, z, z, om_ff, 10.5, 1.0)
    assert ok.passed and ok.value > 0
    bad = proposition1(1.0, lam, 3, z + 10.0, z, z, om_ff, 10.5, 1.0)
    assert not bad.passed and bad.value < 0
    assert "sufficient condition" in bad.detail
    assert not proposition1(1.0, lam, 3, z, z, z, om_ff, 10.5, 11.0).passed
