"""Tests of slaft.maneuver: staged C² affine targets (Def. 1, docs/clarifications.md §1),
feasibility."""

from __future__ import annotations

import importlib
import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from slaft.errors import ManeuverError
from slaft.maneuver import (
    AffineManeuver,
    Rotation,
    Scaling,
    Shear,
    Translation,
    feasibility,
    paper_2d_maneuver,
    paper_3d_maneuver,
    smoothstep,
)

# The package re-exports the function ``feasibility``, which shadows the submodule of the
# same name as an attribute of ``slaft.maneuver``: fetch the module itself.
feas_mod = importlib.import_module("slaft.maneuver.feasibility")

# ---------------------------------------------------------------------------------------
# helpers

HEX = np.c_[
    np.cos(np.deg2rad([60, 0, -60, -120, 180, 120])),
    np.sin(np.deg2rad([60, 0, -60, -120, 180, 120])),
]
HEX_EDGES = [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5), (2, 3), (1, 4), (0, 5), (0, 3), (2, 5)]
CUBE = np.vstack([np.array(list(itertools.product([1, -1], repeat=3)), float), np.zeros(3)])
CUBE_EDGES = (
    [(i, j) for i, j in itertools.combinations(range(8), 2) if np.abs(CUBE[i] - CUBE[j]).sum() == 2]
    + [(i, 8) for i in range(8)]
    + [(i, j) for i, j in itertools.combinations(range(8), 2) if np.all(CUBE[i] == -CUBE[j])]
)


def rot2(th: float) -> np.ndarray:
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def rotx(th: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def plan_2d_overlap() -> AffineManeuver:
    # Rotation, scaling and shear windows overlap; translation overlaps the shear.
    return AffineManeuver(
        2,
        A0=[[3.0, 0.5], [-0.2, 2.0]],
        b0=(1.0, -2.0),
        cruise_velocity=(4.0, 1.0),
        stages=[
            Shear(6.0, 14.0, [[1.0, 0.7], [-0.3, 1.2]]),
            Rotation(1.0, 9.0, 2.0),
            Scaling(4.0, 11.0, (0.5, 1.8)),
            Translation(12.0, 17.0, (3.0, -5.0)),
        ],
    )


def plan_3d_overlap() -> AffineManeuver:
    return AffineManeuver(
        3,
        A0=np.diag([2.0, 3.0, 1.5]) + 0.1,
        b0=(0.0, 0.0, 50.0),
        cruise_velocity=(10.0, 0.0, -1.0),
        stages=[
            Rotation(2.0, 10.0, 1.3, axis=(1.0, 2.0, -0.5)),
            Scaling(5.0, 12.0, (1.0, 0.6, 1.7)),
            Translation(3.0, 8.0, (0.0, 20.0, 20.0)),
            Shear(7.0, 15.0, [[1.0, 0.0, 0.6], [0.2, 1.0, 0.0], [0.0, -0.4, 1.0]]),
            Rotation(9.0, 13.0, -0.8, axis=(0.0, 0.0, 1.0)),
        ],
    )


# Central differences: f'(t) ≈ (f(t+h) - f(t-h)) / 2h has truncation error h² |f'''| / 6 and
# round-off ~ eps |f| / h. The plans above have windows ≥ 4 s, |σ'''| ≤ 60 so |σ'''/τ³| ≤ 1,
# and |A|, |b| ≲ 1e2, which bounds |f'''| by ~1e3; with h = 1e-4 the truncation error is
# ≲ 2e-6 and the round-off ≲ 1e-10. The tolerance 1e-5 (absolute, on quantities of order
# 1-100) is therefore safe yet ~1e4 below any real derivative error.
H = 1e-4
FD_TOL = 1e-5


def fd(f, t: np.ndarray, h: float = H) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2.0 * h)


def check_fd(m: AffineManeuver, t: np.ndarray, tol: float = FD_TOL) -> None:
    s = m.evaluate(t)
    np.testing.assert_allclose(s.dA, fd(lambda u: m.evaluate(u).A, t), atol=tol, rtol=0)
    np.testing.assert_allclose(s.ddA, fd(lambda u: m.evaluate(u).dA, t), atol=tol, rtol=0)
    np.testing.assert_allclose(s.db, fd(lambda u: m.evaluate(u).b, t), atol=tol, rtol=0)
    np.testing.assert_allclose(s.ddb, fd(lambda u: m.evaluate(u).db, t), atol=tol, rtol=0)
    # second difference of A itself: truncation h²|A''''|/12, round-off 4 eps |A| / h²
    # (≈ 1e-7 for h = 1e-3), so 1e-4 is safe here.
    h2 = 1e-3
    dd = (m.evaluate(t + h2).A - 2 * s.A + m.evaluate(t - h2).A) / h2**2
    np.testing.assert_allclose(s.ddA, dd, atol=1e-4, rtol=0)


# ---------------------------------------------------------------------------------------
# smoothstep


def test_smoothstep_values_clipping_and_ends() -> None:
    s = np.array([-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0])
    sig, d1, d2 = smoothstep(s)
    np.testing.assert_allclose(sig, [0, 0, 0.103515625, 0.5, 0.896484375, 1, 1])
    assert np.all(d1[[0, 1, 5, 6]] == 0.0) and np.all(d2[[0, 1, 5, 6]] == 0.0)
    assert d1[3] == pytest.approx(1.875) and d2[3] == pytest.approx(0.0, abs=1e-15)
    assert sig.shape == s.shape and np.ndim(smoothstep(0.3)[0]) == 0


def test_smoothstep_derivatives_fd() -> None:
    s = np.linspace(0.01, 0.99, 57)
    h = 1e-5  # |σ'''| ≤ 60 → truncation ≤ 1e-9; round-off ≤ 1e-11
    np.testing.assert_allclose(smoothstep(s)[1], fd(lambda u: smoothstep(u)[0], s, h), atol=1e-8)
    np.testing.assert_allclose(smoothstep(s)[2], fd(lambda u: smoothstep(u)[1], s, h), atol=1e-8)


# ---------------------------------------------------------------------------------------
# derivatives against finite differences


@pytest.mark.parametrize("make", [plan_2d_overlap, plan_3d_overlap, paper_2d_maneuver])
def test_derivatives_match_finite_differences(make) -> None:
    m = make()
    t = np.linspace(0.0, m.t_end + 2.0, 397) + 0.0123  # generic points, incl. overlaps
    check_fd(m, t)


def test_paper_3d_derivatives_match_finite_differences() -> None:
    m = paper_3d_maneuver()
    check_fd(m, np.linspace(0.0, 170.0, 401) + 0.0071)


@pytest.mark.parametrize("make", [plan_2d_overlap, plan_3d_overlap])
def test_target_derivatives_and_kronecker_form(make) -> None:
    m = make()
    rng = np.random.default_rng(3)
    r = rng.normal(size=(7, m.d)) * 2.0
    t = np.linspace(0.0, 18.0, 151) + 0.017
    p, dp, ddp = m.targets(r, t)
    assert p.shape == dp.shape == ddp.shape == (t.size, 7, m.d)
    np.testing.assert_allclose(dp, fd(lambda u: m.targets(r, u)[0], t), atol=FD_TOL, rtol=0)
    np.testing.assert_allclose(ddp, fd(lambda u: m.targets(r, u)[1], t), atol=FD_TOL, rtol=0)
    # Def. 1 as corrected in docs/clarifications.md §1: p* = (I_n ⊗ A) r + 1_n ⊗ b
    # (agent-major stacking).
    s = m.evaluate(t)
    for k in (0, 40, 150):
        stacked = np.kron(np.eye(7), s.A[k]) @ r.reshape(-1) + np.kron(np.ones(7), s.b[k])
        np.testing.assert_allclose(p[k].reshape(-1), stacked, rtol=1e-13, atol=1e-12)


@st.composite
def random_plan(draw):
    d = draw(st.sampled_from([2, 3]))
    fl = st.floats
    stages = []
    for _ in range(draw(st.integers(1, 4))):
        t0 = draw(fl(0.0, 20.0))
        t1 = t0 + draw(fl(4.0, 15.0))
        kind = draw(st.sampled_from(["rot", "scale", "shear", "trans"]))
        if kind == "rot":
            ax = None
            if d == 3:
                ax = draw(
                    st.lists(fl(-1, 1), min_size=3, max_size=3).filter(
                        lambda v: np.linalg.norm(v) > 0.1
                    )
                )
            stages.append(Rotation(t0, t1, draw(fl(-3.0, 3.0)), axis=ax))
        elif kind == "scale":
            stages.append(Scaling(t0, t1, draw(st.lists(fl(0.3, 3.0), min_size=d, max_size=d))))
        elif kind == "shear":
            S = np.eye(d)
            S[0, d - 1] = draw(fl(-1.0, 1.0))
            S[1, 0] = draw(fl(-0.4, 0.4)) * (d == 3)
            stages.append(Shear(t0, t1, S))
        else:
            stages.append(Translation(t0, t1, draw(st.lists(fl(-30, 30), min_size=d, max_size=d))))
    A0 = np.eye(d) * draw(fl(1.0, 10.0))
    v = draw(st.lists(fl(-15, 15), min_size=d, max_size=d))
    return AffineManeuver(d, A0=A0, cruise_velocity=v, stages=stages)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(m=random_plan(), t=st.lists(st.floats(0.0, 40.0), min_size=1, max_size=8))
def test_derivatives_fd_random_plans(m: AffineManeuver, t: list[float]) -> None:
    # |A| ≤ 10 · 3³ · 2³ ~ 2e3 at worst, windows ≥ 4 s: scale the tolerance with |A|.
    # The third derivative jumps at window ends (σ'''(0+) = 60), where a central difference
    # of the C² function is only O(h) accurate: keep the times 1e-3 s away from them.
    tt = np.asarray(t)
    ends = np.array([e for s in m.stages for e in (s.t0, s.t1)])
    tt = tt[np.abs(tt[:, None] - ends[None, :]).min(axis=1) > 1e-3]
    assume(tt.size > 0)
    scale = max(1.0, float(np.abs(m.evaluate(tt).A).max()))
    s = m.evaluate(tt)
    tol = FD_TOL * scale
    np.testing.assert_allclose(s.dA, fd(lambda u: m.evaluate(u).A, tt), atol=tol, rtol=0)
    np.testing.assert_allclose(s.ddA, fd(lambda u: m.evaluate(u).dA, tt), atol=tol, rtol=0)
    np.testing.assert_allclose(s.db, fd(lambda u: m.evaluate(u).b, tt), atol=FD_TOL * 10)
    np.testing.assert_allclose(s.ddb, fd(lambda u: m.evaluate(u).db, tt), atol=FD_TOL * 10)
    assert np.all(np.abs(np.linalg.det(s.A)) > 0)


# ---------------------------------------------------------------------------------------
# structure of A(t), b(t)


@pytest.mark.parametrize(
    "make", [plan_2d_overlap, plan_3d_overlap, paper_2d_maneuver, paper_3d_maneuver]
)
def test_c2_continuity_at_stage_boundaries(make) -> None:
    m = make()
    eps = 1e-9
    edges = np.array(sorted({t for s in m.stages for t in (s.t0, s.t1)}))
    lo, hi = m.evaluate(edges - eps), m.evaluate(edges + eps)
    for f in ("A", "dA", "ddA", "b", "db", "ddb"):
        # values move by O(eps) across a boundary; a jump in ddA would be O(1)
        np.testing.assert_allclose(getattr(lo, f), getattr(hi, f), atol=1e-6, rtol=0)
    # the blend speed and acceleration vanish at both ends of every window
    for s in m.stages:
        sig, d1, d2 = smoothstep((np.array([s.t0, s.t1]) - s.t0) / s.duration)
        np.testing.assert_array_equal(sig, [0.0, 1.0])
        assert np.all(d1 == 0) and np.all(d2 == 0)
    # and the second derivative is exactly continuous: Ä = 0 just outside every window
    # that does not overlap another
    iso = paper_2d_maneuver()
    for s in iso.stages:
        out = iso.evaluate([s.t0 - 1e-12, s.t1 + 1e-12, s.t0 - 1.0, s.t1 + 1.0])
        assert np.all(out.ddA == 0) and np.all(out.ddb == 0)


def test_A_before_and_after_all_stages_2d() -> None:
    m = paper_2d_maneuver()
    before = m.evaluate([0.0, 10.0, 29.999])
    np.testing.assert_allclose(before.A, np.broadcast_to(20 * np.eye(2), (3, 2, 2)), atol=1e-12)
    assert np.all(before.dA == 0) and np.all(before.ddA == 0)
    np.testing.assert_allclose(before.b[:, 0], [0.0, 150.0, 15 * 29.999])
    S = np.array([[1.0, 0.5], [0.0, 1.0]])
    A_end = S @ (0.6 * np.eye(2)) @ rot2(math.pi / 4) @ (20 * np.eye(2))
    after = m.evaluate([140.0, 170.0])
    np.testing.assert_allclose(after.A, np.broadcast_to(A_end, (2, 2, 2)), atol=1e-12)
    np.testing.assert_allclose(after.b, [[2100.0, 40.0], [2550.0, 40.0]], atol=1e-9)
    np.testing.assert_allclose(after.db, [[15.0, 0.0]] * 2, atol=1e-12)
    assert np.all(after.dA == 0) and np.all(after.ddA == 0) and np.all(after.ddb == 0)


def test_A_before_and_after_all_stages_3d() -> None:
    m = paper_3d_maneuver()
    np.testing.assert_allclose(m.evaluate(29.0).A[0], 10 * np.eye(3), atol=1e-12)
    S = np.array([[1.0, 0.0, 0.6], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    A_end = rotx(math.pi / 3) @ np.diag([1.0, 0.6, 0.6]) @ S @ (10 * np.eye(3))
    s = m.evaluate(170.0)
    np.testing.assert_allclose(s.A[0], A_end, atol=1e-12)
    np.testing.assert_allclose(s.b[0], [2550.0, 20.0, 120.0], atol=1e-9)


def test_later_stage_is_left_multiplied_and_order_of_input_irrelevant() -> None:
    S = np.array([[1.0, 0.8], [0.0, 1.0]])
    st1, st2 = Rotation(0.0, 10.0, 1.0), Shear(5.0, 12.0, S)  # non-commuting, overlapping
    m1 = AffineManeuver(2, stages=[st2, st1])
    m2 = AffineManeuver(2, stages=[st1, st2])
    assert m1.stages == (st1, st2) and m1.stage_names == ("cruise", "rotation", "shear")
    t = np.linspace(0, 14, 29)
    np.testing.assert_array_equal(m1.evaluate(t).A, m2.evaluate(t).A)
    np.testing.assert_allclose(m1.evaluate(13.0).A[0], S @ rot2(1.0), atol=1e-14)
    assert not np.allclose(S @ rot2(1.0), rot2(1.0) @ S)
    # inside the overlap: M_shear(σ2) M_rot(σ1)
    tm = 7.0
    s1 = smoothstep(tm / 10.0)[0]
    s2 = smoothstep((tm - 5.0) / 7.0)[0]
    expect = (np.eye(2) + s2 * (S - np.eye(2))) @ rot2(s1 * 1.0)
    np.testing.assert_allclose(m1.evaluate(tm).A[0], expect, atol=1e-14)


def test_rotation_preserves_distances() -> None:
    rng = np.random.default_rng(0)
    for m, r in (
        (
            AffineManeuver(
                2,
                A0=5 * np.eye(2),
                cruise_velocity=(15, 0),
                stages=[Rotation(1, 9, 2.5), Rotation(5, 12, -1.0)],
            ),
            rng.normal(size=(6, 2)),
        ),
        (
            AffineManeuver(
                3,
                A0=5 * np.eye(3),
                cruise_velocity=(15, 0, 0),
                stages=[
                    Rotation(1, 9, 2.5, axis=(1, 1, 0)),
                    Rotation(4, 12, -1.2, axis=(0, 0.3, 1)),
                ],
            ),
            rng.normal(size=(6, 3)),
        ),
    ):
        p, _, _ = m.targets(r, np.linspace(0, 14, 113))
        D = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1)
        np.testing.assert_allclose(D, np.broadcast_to(D[0], D.shape), atol=1e-10)
        np.testing.assert_allclose(D[0], 5 * np.linalg.norm(r[:, None] - r[None], axis=-1))
        A = m.evaluate(np.linspace(0, 14, 57)).A
        np.testing.assert_allclose(np.linalg.det(A), 5.0**m.d, rtol=1e-12)


def test_rotation_axis_is_normalised_and_3d_rodrigues() -> None:
    rot = Rotation(0.0, 1.0, math.pi / 3, axis=(3.0, 0.0, 0.0))
    np.testing.assert_array_equal(rot.axis, [1.0, 0.0, 0.0])
    M, _, _ = rot.stage_factor(1.0)
    np.testing.assert_allclose(M[0], rotx(math.pi / 3), atol=1e-15)


def _oracle(m: AffineManeuver, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """The product rule of AffineManeuver.evaluate in numpy (stacked matrix products, the
    stage factors from the formulas of slaft.maneuver.stages), every time computed."""
    T, d = t.size, m.d
    P = np.broadcast_to(m.A0, (T, d, d)).copy()
    dP, ddP = np.zeros((T, d, d)), np.zeros((T, d, d))
    b = m.b0 + t[:, None] * m.cruise_velocity
    db, ddb = np.broadcast_to(m.cruise_velocity, (T, d)).copy(), np.zeros((T, d))
    eye = np.eye(d)
    for stg in m.stages:
        dur = stg.t1 - stg.t0
        x = np.clip((t - stg.t0) / dur, 0.0, 1.0)
        inside = (t > stg.t0) & (t < stg.t1)
        sig = 10 * x**3 - 15 * x**4 + 6 * x**5
        sd = np.where(inside, 30 * x**2 * (1 - x) ** 2, 0.0) / dur
        sdd = np.where(inside, 60 * x * (1 - x) * (1 - 2 * x), 0.0) / dur**2
        if isinstance(stg, Translation):
            o = np.asarray(stg.offset)
            b, db, ddb = b + sig[:, None] * o, db + sd[:, None] * o, ddb + sdd[:, None] * o
            continue
        if isinstance(stg, Rotation):
            a = stg.angle
            c, sn = np.cos(sig * a)[:, None, None], np.sin(sig * a)[:, None, None]
            K = np.array([[0.0, -1.0], [1.0, 0.0]]) if d == 2 else np.cross(eye, stg.axis)
            K2 = -eye if d == 2 else K @ K
            M = eye + sn * K + (1 - c) * K2
            M1, M2 = a * (c * K + sn * K2), a * a * (-sn * K + c * K2)
        else:
            D = (np.diag(stg.diag(d)) if isinstance(stg, Scaling) else stg.matrix) - eye
            M, M1, M2 = eye + sig[:, None, None] * D, np.broadcast_to(D, (T, d, d)), 0.0 * D
        Md = M1 * sd[:, None, None]
        Mdd = M2 * (sd * sd)[:, None, None] + M1 * sdd[:, None, None]
        P, dP, ddP = M @ P, Md @ P + M @ dP, Mdd @ P + 2.0 * (Md @ dP) + M @ ddP
    return P, dP, ddP, b, db, ddb


@pytest.mark.parametrize(
    "make", [plan_2d_overlap, plan_3d_overlap, paper_2d_maneuver, paper_3d_maneuver]
)
def test_compiled_evaluation_is_the_numpy_product_rule_to_round_off(make) -> None:
    # the compiled products sum in index order without fused multiply-adds; numpy's stacked
    # products go to the BLAS, and σ is a power form here (Horner's there): a few ulps per
    # factor, through products of up to five factors of norm ≲ 3, measured ≤ 25 ulps of the
    # largest element; a wrong term would be off by O(1) (docs/performance.md, "The maneuver grid")
    m = make()
    t = np.linspace(-1.0, m.t_end + 2.0, 3001)
    st = m.evaluate(t)
    for got, want in zip((st.A, st.dA, st.ddA, st.b, st.db, st.ddb), _oracle(m, t), strict=True):
        scale = np.abs(want).max(axis=tuple(range(1, want.ndim)), keepdims=True)
        assert np.all(np.abs(got - want) <= 64 * np.finfo(float).eps * np.maximum(scale, 1e-300))
    # inside a window the derivatives are not zero (the check above is not of zeros alone)
    assert np.abs(st.dA).max() > 0.1 * np.abs(st.A).max() / (m.t_end or 1.0)


@pytest.mark.parametrize("make", [plan_2d_overlap, plan_3d_overlap, paper_3d_maneuver])
def test_products_kept_between_times_equal_each_time_computed_afresh(make) -> None:
    # evaluate takes a stage's running product over from the previous time when nothing up
    # to it changed: the numbers must be those of a time evaluated on its own, in any order
    m = make()
    t = np.linspace(-1.0, m.t_end + 2.0, 801)
    t = np.concatenate([t, [m.stages[0].t1] * 3, t[::-7]])
    st = m.evaluate(t)
    one = [m.evaluate(tk) for tk in t]
    for name in ("A", "dA", "ddA", "b", "db", "ddb"):
        alone = np.concatenate([getattr(o, name) for o in one])
        np.testing.assert_array_equal(getattr(st, name), alone, err_msg=name)
    perm = np.random.default_rng(3).permutation(t.size)
    np.testing.assert_array_equal(m.evaluate(t[perm]).ddA, st.ddA[perm])
    # the plans have windows and times after them (something to keep and to recompute)
    assert np.ptp(st.A, axis=0).max() > 0 and (t > m.t_end).sum() > 10


def test_stage_label_and_windows() -> None:
    m = AffineManeuver(
        2,
        stages=[Translation(8.0, 12.0, (1, 1)), Rotation(2.0, 6.0, 1.0), Scaling(4.0, 9.0, 2.0)],
    )
    assert m.stage_names == ("cruise", "rotation", "scaling", "translation")
    assert m.stage_windows() == [
        ("rotation", 2.0, 6.0),
        ("scaling", 4.0, 9.0),
        ("translation", 8.0, 12.0),
    ]
    t = [0.0, 1.99, 2.0, 3.0, 4.0, 5.9, 6.0, 8.0, 8.5, 9.0, 11.9, 12.0, 20.0]
    assert m.stage_label(t).tolist() == [0, 0, 1, 1, 2, 2, 2, 3, 3, 3, 3, 0, 0]
    np.testing.assert_array_equal(m.evaluate(t).stage, m.stage_label(t))
    assert m.stage_label(5.0).tolist() == [2]
    assert m.t_end == 12.0
    assert AffineManeuver(3).stage_names == ("cruise",) and AffineManeuver(3).t_end == 0.0


def test_scalar_time_and_shapes() -> None:
    m = plan_3d_overlap()
    s = m.evaluate(3.0)
    assert s.A.shape == (1, 3, 3) and s.b.shape == (1, 3) and len(s) == 1 and s.d == 3
    p, dp, ddp = m.targets(CUBE, 3.0)
    assert p.shape == dp.shape == ddp.shape == (1, 9, 3)


def test_stage_equality_hash_and_immutability() -> None:
    a = Shear(1.0, 2.0, [[1, 0.5], [0, 1]])
    b = Shear(1, 2, np.array([[1, 0.5], [0, 1]]))
    assert a == b and hash(a) == hash(b) and a != Shear(1.0, 2.0, [[1, 0.4], [0, 1]])
    assert Scaling(0, 1, 2) == Scaling(0.0, 1.0, 2.0) and Scaling(0, 1, 2) != Rotation(0, 1, 2)
    with pytest.raises(ValueError):
        a.matrix[0, 0] = 3.0  # read-only array
    with pytest.raises(AttributeError):
        a.t0 = 5.0  # type: ignore[misc]
    assert Scaling(0, 1, (2, 3)).diag().tolist() == [2.0, 3.0]
    assert Scaling(0, 1, 2).diag(3).tolist() == [2.0, 2.0, 2.0]


# ---------------------------------------------------------------------------------------
# feasibility


def test_feasibility_detects_stall() -> None:
    m = AffineManeuver(2, A0=10 * np.eye(2), cruise_velocity=(8.0, 0.0))
    rep = feasibility(m, HEX, HEX_EDGES, 20.0, stall_speed=10.0)
    assert rep.stalled and rep.stall_agents == [0, 1, 2, 3, 4, 5] and not rep.ok()
    np.testing.assert_allclose(rep.speed_min, 8.0) and np.testing.assert_allclose(rep.speed_max, 8)
    assert any("STALL" in line for line in rep.lines())
    # a scaling-up at the back slows only the rear agents below stall
    m2 = AffineManeuver(
        2, A0=10 * np.eye(2), cruise_velocity=(12.0, 0.0), stages=[Scaling(5.0, 10.0, 1.5)]
    )
    rep2 = feasibility(m2, HEX, HEX_EDGES, 15.0, stall_speed=11.5)
    # Ȧ = 10 · 0.5 · σ'(1/2) / 5 = 1.875 /s at mid-window: agent 4 (r = (-1, 0)) slows to
    # 12 - 1.875; agents 3, 5 (r_x = -0.5) to |(12 - 0.9375, ∓1.624)| = 11.18 < 11.5.
    rear = [i for i in range(6) if HEX[i, 0] < -0.1]
    assert rear == [3, 4, 5]
    assert rep2.stall_agents == rear and rep2.stalled
    assert rep2.min_speed_time == pytest.approx(7.5) and rep2.min_speed_agent == 4
    assert rep2.min_speed == pytest.approx(12 - 1.875)
    assert feasibility(m2, HEX, HEX_EDGES, 15.0, stall_speed=10.5).stall_agents == [4]
    assert not feasibility(m2, HEX, HEX_EDGES, 15.0, stall_speed=10.0).stalled
    assert feasibility(m2, HEX, HEX_EDGES, 15.0).stall_speed is None


def brute_min_distance(f: float, A0: np.ndarray, t0: float, t1: float, v, r, edges, times):
    best = (math.inf, None, None)
    for t in times:
        s = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
        sig = 10 * s**3 - 15 * s**4 + 6 * s**5
        A = (1 + sig * (f - 1)) * A0
        b = np.asarray(v) * t
        for i, j in edges:
            dist = float(np.linalg.norm((A @ r[j] + b) - (A @ r[i] + b)))
            if dist < best[0] - 1e-12 * dist:
                best = (dist, (i, j), t)
    return best


def test_feasibility_min_distance_scaling_down_vs_brute_force() -> None:
    rng = np.random.default_rng(11)
    r = rng.normal(size=(7, 2))
    edges = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 0), (0, 3), (2, 5)]
    A0 = np.array([[12.0, 3.0], [-2.0, 9.0]])
    m = AffineManeuver(2, A0=A0, cruise_velocity=(15, 0), stages=[Scaling(2.0, 6.0, 0.4)])
    rep = feasibility(m, r, edges, 8.0, dt=0.1)
    times = np.linspace(0.0, 8.0, 81)
    dist, pair, tmin = brute_min_distance(0.4, A0, 2.0, 6.0, (15, 0), r, edges, times)
    assert rep.min_distance == pytest.approx(dist, rel=1e-12)
    assert rep.min_distance_pair == pair
    assert rep.min_distance_time == pytest.approx(tmin) == pytest.approx(6.0)
    assert not rep.degenerate_edge and rep.ok()


def test_feasibility_vectorised_blocks_agree(monkeypatch) -> None:
    m = paper_3d_maneuver()
    full = feasibility(m, CUBE, CUBE_EDGES, 170.0, dt=0.1, stall_speed=10.0)
    monkeypatch.setattr(feas_mod, "_BLOCK_ELEMS", 50)  # many tiny time blocks
    part = feasibility(m, CUBE, CUBE_EDGES, 170.0, dt=0.1, stall_speed=10.0)
    for f in ("min_speed", "max_speed", "min_distance", "max_accel", "max_turn_rate"):
        assert getattr(full, f) == getattr(part, f)
    for f in ("min_speed_time", "min_distance_time", "min_distance_pair", "max_accel_agent"):
        assert getattr(full, f) == getattr(part, f)
    np.testing.assert_array_equal(full.speed_min, part.speed_min)


def test_feasibility_turn_rate_of_circle() -> None:
    # A rotation-only plan without cruise moves every agent on a circle about the origin;
    # the heading rate |v × a| / |v|² is then the angular rate θ̇(t) (the tangential part of
    # a drops out of the cross product), largest at mid-window: angle · σ'(1/2) / 10 s.
    m = AffineManeuver(2, stages=[Rotation(0.0, 10.0, 1.0)])
    rep = feasibility(m, [[5.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [(0, 1), (1, 2)], 10.0, dt=0.01)
    assert rep.max_turn_rate == pytest.approx(1.875 / 10.0, rel=1e-3)
    assert rep.zero_speed and not rep.ok()  # agent 1 sits at the origin: zero speed
    assert any("ZERO SPEED" in line for line in rep.lines())


def test_feasibility_degenerate_edge() -> None:
    # A(t) is always invertible, so an edge can only degenerate if its nominal points
    # coincide: then e_ij*(t) = A(t)(r_j - r_i) = 0 for all t and g_ij* is undefined.
    m = AffineManeuver(2, cruise_velocity=(15, 0))
    rep = feasibility(m, [[0, 0], [0, 0], [1, 0]], [(0, 1), (1, 2)], 5.0)
    assert rep.degenerate_edge and not rep.ok() and rep.min_distance_pair == (0, 1)


def test_paper_plans_speeds_and_feasibility() -> None:
    rep2 = feasibility(paper_2d_maneuver(), 1.0 * HEX, HEX_EDGES, 170.0, dt=0.01, stall_speed=10)
    rep3 = feasibility(paper_3d_maneuver(), CUBE, CUBE_EDGES, 170.0, dt=0.01, stall_speed=10)
    for rep in (rep2, rep3):
        assert rep.ok() and not rep.stalled and rep.min_speed > 10.0
        assert len(rep.lines()) >= 5 and rep.lines()[-1] == "Feasible."
    # 2-D: the 45° rotation of a 20 m hexagon is the strongest speed change
    assert 13.0 < rep2.min_speed < 14.0 and 16.0 < rep2.max_speed < 17.0
    assert 30.0 < rep2.min_speed_time < 50.0
    # 3-D: the shear at mid-window: 15 ± 0.6 · 10 · σ'(1/2) / 20 = 15 ± 0.5625
    assert rep3.min_speed == pytest.approx(15 - 0.5625, abs=1e-9)
    assert rep3.max_speed == pytest.approx(15 + 0.5625, abs=1e-9)
    assert rep3.min_speed_time == pytest.approx(70.0)
    # min neighbour distances: the sheared, 0.6-scaled hexagon / cube are still > 9 m
    assert rep2.min_distance > 10.0 and rep3.min_distance > 9.0


# ---------------------------------------------------------------------------------------
# validation

NAN = float("nan")
BAD = [
    (lambda: Rotation(-1.0, 5.0, 1.0), r"rotation stage.*t0.*>= 0"),
    (lambda: Rotation(5.0, 5.0, 1.0), r"rotation stage.*t1.*greater than t0"),
    (lambda: Rotation(0.0, NAN, 1.0), r"rotation stage.*t1.*finite"),
    (lambda: Rotation(0.0, 5.0, NAN), r"rotation stage.*angle.*finite"),
    (lambda: Rotation(0.0, 5.0, "90"), r"rotation stage.*angle.*real number"),
    (lambda: Rotation(True, 5.0, 1.0), r"rotation stage.*t0.*real number"),
    (lambda: Rotation(0.0, 5.0, 1.0, axis=(0, 0, 0)), r"rotation stage.*axis.*nonzero"),
    (lambda: Rotation(0.0, 5.0, 1.0, axis=(1, 0)), r"rotation stage.*axis.*3 components"),
    (lambda: Rotation(0.0, 5.0, 1.0, axis=(1, NAN, 0)), r"rotation stage.*axis.*non-finite"),
    (lambda: Scaling(0.0, 5.0, 0.0), r"scaling stage.*factor.*> 0"),
    (lambda: Scaling(0.0, 5.0, (1.0, -2.0)), r"scaling stage.*factor.*> 0"),
    (lambda: Scaling(0.0, 5.0, [[1.0]]), r"scaling stage.*factor.*components"),
    (lambda: Scaling(0.0, 5.0, "x"), r"scaling stage.*factor.*numeric"),
    (lambda: Shear(0.0, 5.0, [[1, 0], [0, -1]]), r"shear stage.*matrix.*det > 0"),
    (lambda: Shear(0.0, 5.0, -np.eye(2)), r"shear stage.*matrix.*eigenvalue -1.*σ = 0.5"),
    (lambda: Shear(0.0, 5.0, np.diag([1, -2, -3])), r"shear stage.*matrix.*eigenvalue"),
    (lambda: Shear(0.0, 5.0, [[1, 2, 3]]), r"shear stage.*matrix.*2x2 or 3x3"),
    (lambda: Shear(0.0, 5.0, [[1, NAN], [0, 1]]), r"shear stage.*matrix.*non-finite"),
    (lambda: Translation(0.0, 5.0, (1, 2, 3, 4)), r"translation stage.*offset.*components"),
    (lambda: Translation(0.0, 5.0, (NAN, 0)), r"translation stage.*offset.*non-finite"),
    (lambda: AffineManeuver(4), r"d \(space dimension\)"),
    (lambda: AffineManeuver(2.0), r"d \(space dimension\)"),
    (lambda: AffineManeuver(2, A0=[[1, 2], [2, 4]]), r"A0 is singular \(det = 0"),
    (lambda: AffineManeuver(2, A0=np.eye(3)), r"A0 must be a 2x2"),
    (lambda: AffineManeuver(3, b0=(0, 0)), r"b0 must have 3"),
    (lambda: AffineManeuver(2, cruise_velocity=(NAN, 0)), r"cruise_velocity.*non-finite"),
    (lambda: AffineManeuver(2, stages=[object()]), r"stages\[0\] must be"),
    (lambda: AffineManeuver(2, stages=Rotation(0, 1, 1)), r"stages must be a sequence"),
    (
        lambda: AffineManeuver(3, stages=[Rotation(0, 1, 1)]),
        r"stages\[0\] \(rotation, 0-1 s\) is 2-D.*3-D rotation needs",
    ),
    (
        lambda: AffineManeuver(2, stages=[Scaling(0, 1, 2), Translation(0, 1, (1, 1, 1))]),
        r"stages\[1\] \(translation.*3-D but the maneuver is 2-D",
    ),
    (lambda: AffineManeuver(2, stages=[Shear(0, 1, np.eye(3))]), r"stages\[0\] \(shear"),
    (lambda: AffineManeuver(2).evaluate(NAN), r"\bt\b.*non-finite"),
    (lambda: AffineManeuver(2).evaluate([[0.0, 1.0]]), r"\bt\b must be a scalar or a 1-D"),
    (lambda: AffineManeuver(2).targets(np.ones((3, 3)), 0.0), r"nominal configuration r"),
    (lambda: feasibility(AffineManeuver(2), HEX, HEX_EDGES, -1.0), r"t_end"),
    (lambda: feasibility(AffineManeuver(2), HEX, HEX_EDGES, 1.0, dt=0.0), r"\bdt\b"),
    (lambda: feasibility(AffineManeuver(2), HEX, HEX_EDGES, 1.0, stall_speed=-2), r"stall_spe"),
    (lambda: feasibility(AffineManeuver(2), HEX, [(0, 9)], 1.0), r"edges\[0\].*out of range"),
    (lambda: feasibility(AffineManeuver(2), HEX, [], 1.0), r"edges is empty"),
    (lambda: feasibility(AffineManeuver(3), HEX, HEX_EDGES, 1.0), r"nominal configuration r"),
    (lambda: feasibility("plan", HEX, HEX_EDGES, 1.0), r"maneuver must be an AffineManeuver"),
]


@pytest.mark.parametrize(("make", "pattern"), BAD, ids=[p for _, p in BAD])
def test_bad_input_raises_maneuver_error(make, pattern: str) -> None:
    with pytest.raises(ManeuverError, match=pattern):
        make()


def test_errors_are_value_errors() -> None:
    with pytest.raises(ValueError):
        Scaling(0.0, 1.0, -1.0)


# ---------------------------------------------------------------------------------------
# docs
