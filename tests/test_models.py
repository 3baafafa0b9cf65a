"""Tests of slaft.models: airframe, fixed-wing 6-state / matrix models, conversion, unicycle.

All tests are deterministic (fixed seeds, fixed-step RK4). The integrator lives here, not in
the package: the engine has its own compiled one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from numba import njit

from slaft.errors import ModelError
from slaft.models import (
    ALPHA_SINGULAR,
    Airframe,
    FixedWingMatrixModel,
    FixedWingPointMass,
    Unicycle2D,
    angles_from_heading,
    fixedwing_rates,
    heading_from_angles,
    load_factor,
    matrix_rates,
    unicycle_rates,
    virtual_to_real,
    virtual_to_real_array,
)

AF = Airframe()
M, G, KD = AF.mass, AF.g, AF.drag_coeff


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def rk4(
    f: Callable[[float, np.ndarray], np.ndarray],
    x0: np.ndarray,
    dt: float,
    n_steps: int,
    t0: float = 0.0,
) -> np.ndarray:
    """Classic fixed-step RK4; returns the trajectory, shape (n_steps + 1, *x0.shape)."""
    x = np.array(x0, dtype=float)
    out = np.empty((n_steps + 1, *x.shape))
    out[0] = x
    t = t0
    for k in range(n_steps):
        k1 = f(t, x)
        k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
        k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = t0 + (k + 1) * dt
        out[k + 1] = x
    return out


def drive(t: float, phase: float = 0.0) -> tuple[float, np.ndarray]:
    """A smooth, generic (τ(t), ω(t)); ω is *not* perpendicular to h in general."""
    tau = 0.4 * math.sin(0.5 * t + phase)
    w = np.array(
        [
            0.06 * math.sin(0.3 * t + phase),
            -0.05 * math.cos(0.4 * t + 2.0 * phase) + 0.02,
            0.12 * math.sin(0.25 * t + phase) + 0.03,
        ]
    )
    return tau, w


def perp(w: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Component of ω perpendicular to h (the only part that moves h)."""
    hn = h / np.linalg.norm(h)
    return w - np.dot(w, hn) * hn


def cross_check(
    perpendicular: bool, *, dt: float = 0.005, t_end: float = 20.0, literal: bool = False
):
    """Integrate the matrix model and the 6-state model driven by the converted inputs.

    Returns (trajectory of the matrix model (n, 7), trajectory of the 6-state model (n, 6)).
    ``literal=True`` uses the paper's literal reading β̇ = ω_z (and tan⁻¹) instead of
    :func:`virtual_to_real`.
    """
    x6_0 = np.array([0.0, 0.0, 100.0, 15.0, 0.05, 0.3])
    xm_0 = FixedWingPointMass.to_matrix_state(x6_0)

    def f_matrix(t: float, s: np.ndarray) -> np.ndarray:
        tau, w = drive(t)
        if perpendicular:
            w = perp(w, s[3:6])
        return np.array(matrix_rates(s[3], s[4], s[5], s[6], tau, w[0], w[1], w[2]))

    def f_six(t: float, s: np.ndarray) -> np.ndarray:
        tau, w = drive(t)
        v, a, b = s[3], s[4], s[5]
        if perpendicular:
            w = perp(w, np.array(heading_from_angles(a, b)))
        if literal:
            T, L, bank = literal_virtual_to_real(v, a, b, tau, w)
        else:
            T, L, bank, _, _ = virtual_to_real(v, a, b, tau, w[0], w[1], w[2], M, G, KD)
        return np.array(fixedwing_rates(v, a, b, T, L, bank, M, G, KD))

    n = round(t_end / dt)
    return rk4(f_matrix, xm_0, dt, n), rk4(f_six, x6_0, dt, n)


def literal_virtual_to_real(v, alpha, beta, tau, w):
    """Eqs. 3D_Trans1-3 read literally: β̇ = ω_z, χ̇ from ω_x = -χ̇ sin β, ω_y = χ̇ cos β."""
    chi = -alpha
    chid = -math.sin(beta) * w[0] + math.cos(beta) * w[1]
    betad = w[2]
    T = M * tau + KD * v * v - M * G * math.sin(chi)
    num = v * math.cos(chi) * betad
    den = G * math.cos(chi) - v * chid
    assert den > 0.0  # so tan⁻¹ == atan2 here: only the ω_z reading differs
    L = M * math.sqrt(num**2 + den**2)
    return T, L, math.atan(num / den)


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    s = np.empty((n, 6))
    s[:, :3] = rng.normal(scale=50.0, size=(n, 3))
    s[:, 3] = rng.uniform(8.0, 30.0, n)
    s[:, 4] = rng.uniform(-np.deg2rad(70), np.deg2rad(70), n)
    s[:, 5] = rng.uniform(-np.pi, np.pi, n)
    return s


# --------------------------------------------------------------------------------------------
# Airframe
# --------------------------------------------------------------------------------------------


def test_airframe_defaults_and_drag():
    af = Airframe()
    assert (af.mass, af.wing_area, af.cd0, af.rho, af.g) == (1.5, 0.3, 0.03, 1.225, 9.81)
    assert af.drag_coeff == pytest.approx(0.5 * 1.225 * 0.3 * 0.03)
    assert af.drag(15.0) == pytest.approx(af.drag_coeff * 225.0)
    assert isinstance(af.drag(15.0), float)
    v = np.array([[0.0, 10.0], [15.0, 20.0]])
    np.testing.assert_allclose(af.drag(v), af.drag_coeff * v**2)
    assert af.weight == pytest.approx(1.5 * 9.81)
    assert af.load_factor(af.weight) == pytest.approx(1.0)
    assert Airframe(cd0=0).drag(20.0) == 0.0  # drag-free plant is allowed
    assert isinstance(Airframe(mass=2).mass, float)
    with pytest.raises(AttributeError):
        af.mass = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass", -1.0),
        ("mass", 0.0),
        ("mass", float("nan")),
        ("wing_area", 0.0),
        ("wing_area", float("inf")),
        ("cd0", -0.01),
        ("cd0", float("nan")),
        ("rho", 0.0),
        ("g", -9.81),
        ("mass", "1.5"),
        ("g", True),
        ("rho", None),
    ],
)
def test_airframe_validation_names_field(field, value):
    with pytest.raises(ModelError, match=rf"Airframe\.{field}"):
        Airframe(**{field: value})


# --------------------------------------------------------------------------------------------
# kernels vs numpy reference; kernels inside numba
# --------------------------------------------------------------------------------------------


def test_kernels_match_numpy_reference():
    rng = np.random.default_rng(0)
    s = random_states(rng, 200)
    u = np.column_stack(
        [rng.uniform(-10, 20, 200), rng.uniform(0, 40, 200), rng.uniform(-1.5, 1.5, 200)]
    )
    ref = FixedWingPointMass(AF).rates(s, u)
    ker = np.array([fixedwing_rates(*si[3:], *ui, M, G, KD) for si, ui in zip(s, u, strict=True)])
    np.testing.assert_allclose(ker, ref, rtol=1e-13, atol=1e-13)

    tau = rng.normal(size=200)
    w = rng.normal(scale=0.2, size=(200, 3))
    ref5 = np.column_stack(virtual_to_real_array(s[:, 3], s[:, 4], s[:, 5], tau, *w.T, M, G, KD))
    ker5 = np.array(
        [virtual_to_real(*si[3:], ti, *wi, M, G, KD) for si, ti, wi in zip(s, tau, w, strict=True)]
    )
    np.testing.assert_allclose(ker5, ref5, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        FixedWingPointMass(AF).inputs_from_virtual(s, tau, w), ref5[:, :3], rtol=0, atol=0
    )

    sm = FixedWingPointMass.to_matrix_state(s)
    um = np.column_stack([tau, w])
    refm = FixedWingMatrixModel().rates(sm, um)
    kerm = np.array([matrix_rates(*si[3:], *ui) for si, ui in zip(sm, um, strict=True)])
    np.testing.assert_allclose(kerm, refm, rtol=1e-14, atol=1e-14)

    s2 = rng.normal(size=(50, 3))
    u2 = rng.normal(size=(50, 2))
    ref2 = Unicycle2D().rates(s2, u2)
    ker2 = np.array([unicycle_rates(ui[0], si[2], ui[1]) for si, ui in zip(s2, u2, strict=True)])
    np.testing.assert_allclose(ker2, ref2, rtol=1e-14, atol=1e-14)


@njit(cache=False)
def _compiled_caller(v, alpha, beta, tau, wx, wy, wz, mass, g, kd):
    T, L, bank, ad, _ = virtual_to_real(v, alpha, beta, tau, wx, wy, wz, mass, g, kd)
    r6 = fixedwing_rates(v, alpha, beta, T, L, bank, mass, g, kd)
    hx, hy, hz = heading_from_angles(alpha, beta)
    rm = matrix_rates(hx, hy, hz, v, tau, wx, wy, wz)
    a2, _ = angles_from_heading(hx, hy, hz)
    xu, yu, tu = unicycle_rates(v, beta, wz)
    return r6[3], rm[6], r6[4] - ad, a2 - alpha, load_factor(L, mass, g), xu + yu + tu


def test_kernels_callable_from_njit_code():
    vd_six, vd_mat, dad, dalpha, n, _ = _compiled_caller(
        15.0, 0.2, 1.0, 0.7, 0.01, -0.03, 0.1, M, G, KD
    )
    assert vd_six == pytest.approx(0.7, abs=1e-13)
    assert vd_mat == 0.7
    assert abs(dad) < 1e-14 and abs(dalpha) < 1e-15
    assert n > 0.9


def test_heading_angle_round_trip():
    rng = np.random.default_rng(1)
    for a, b in zip(rng.uniform(-1.5, 1.5, 100), rng.uniform(-np.pi, np.pi, 100), strict=True):
        h = heading_from_angles(a, b)
        assert math.isclose(math.fsum(x * x for x in h), 1.0, abs_tol=1e-15)
        a2, b2 = angles_from_heading(*h)
        assert a2 == pytest.approx(a, abs=1e-14)
        assert math.remainder(b2 - b, 2 * math.pi) == pytest.approx(0.0, abs=1e-14)
        # scale invariance (matrix model's h drifts from unit length) and asin agreement
        a3, b3 = angles_from_heading(*(1.001 * np.array(h)))
        assert (a3, b3) == pytest.approx((a2, b2), abs=1e-14)
        assert a2 == pytest.approx(math.asin(max(-1.0, min(1.0, h[2]))), abs=1e-12)
    s = FixedWingPointMass.to_matrix_state(random_states(rng, 20))
    back = FixedWingMatrixModel.to_point_mass_state(s)
    np.testing.assert_allclose(FixedWingPointMass.to_matrix_state(back), s, atol=1e-14)


# --------------------------------------------------------------------------------------------
# analytic trajectories of eq. 3d_unicycle
# --------------------------------------------------------------------------------------------


def circle_error_prediction(t, dt, v, om, th0):
    """Leading RK4 error of (x, y) on a circle x' = v cos(th0 + om t), y' = v sin(th0 + om t).

    The heading rate is constant, so RK4 integrates the heading exactly and x, y by a pure
    quadrature, where RK4 is composite Simpson's rule. Its global error is (Euler-Maclaurin)
    (dt^4 / 2880) (f3(t) - f3(0)) + O(dt^6) per component, f3 the third derivative of the
    integrand; it does not grow with t and its magnitude is at most 2 v om^3 dt^4 / 2880.
    """
    c = dt**4 / 2880.0 * v * om**3
    th = th0 + om * t
    return np.column_stack([c * (np.sin(th) - math.sin(th0)), -c * (np.cos(th) - math.cos(th0))])


def _helix_run(dt: float, t_end: float, v: float, bank: float, beta0: float):
    L = M * G / math.cos(bank)  # L cos(bank) = m g: level
    T = AF.drag(v)  # T = F(v): constant speed
    u = (T, L, bank)

    def f(t, s):
        return np.array(fixedwing_rates(s[3], s[4], s[5], *u, M, G, KD))

    n = round(t_end / dt)
    traj = rk4(f, np.array([0.0, 0.0, 100.0, v, 0.0, beta0]), dt, n)
    t = np.arange(n + 1) * dt
    om = G * math.tan(bank) / v
    x = (v / om) * (np.sin(beta0 + om * t) - math.sin(beta0))
    y = -(v / om) * (np.cos(beta0 + om * t) - math.cos(beta0))
    err = traj[:, :2] - np.column_stack([x, y])
    return err, traj, om, t


def test_level_turn_helix_matches_analytic_circle():
    v, bank, beta0, t_end = 15.0, np.deg2rad(30.0), 0.3, 60.0
    dt = 0.05
    err, traj, om, t = _helix_run(dt, t_end, v, bank, beta0)
    # turn rate g tan(bank)/v, radius v^2/(g tan(bank))
    assert om == pytest.approx(0.37758, rel=1e-4)
    radius = v**2 / (G * math.tan(bank))
    centre = np.array([-radius * math.sin(beta0), radius * math.cos(beta0)])
    np.testing.assert_allclose(np.hypot(*(traj[:, :2] - centre).T), radius, atol=1e-7)
    np.testing.assert_allclose(traj[:, 2], 100.0, atol=1e-12)  # level
    np.testing.assert_allclose(traj[:, 3], v, atol=1e-12)  # constant speed
    np.testing.assert_allclose(traj[:, 4], 0.0, atol=1e-14)  # alpha stays 0
    # tolerance from the dt^4 error term: |err| <= 2 v om^3 dt^4 / 2880 (= 3.5e-9 m here),
    # and the measured error *is* that term (to 2 %), so the check is sharp.
    bound = 2.0 * v * om**3 * dt**4 / 2880.0
    assert np.linalg.norm(err, axis=1).max() <= 1.02 * bound
    pred = circle_error_prediction(t, dt, v, om, beta0)
    np.testing.assert_allclose(err, pred, rtol=0, atol=0.02 * bound)
    # fourth order: doubling dt multiplies the error by 16
    err_2dt, *_ = _helix_run(2 * dt, t_end, v, bank, beta0)
    ratio = np.abs(err_2dt).max() / np.abs(err).max()
    assert ratio == pytest.approx(16.0, rel=0.02)


def test_straight_climb_constant_alpha():
    v, alpha, beta = 15.0, np.deg2rad(10.0), 0.7
    T = AF.drag(v) + M * G * math.sin(alpha)  # holds v
    L = M * G * math.cos(alpha)  # holds alpha
    # the conversion gives exactly these for tau = 0, omega = 0
    T2, L2, bank2, ad, bd = virtual_to_real(v, alpha, beta, 0.0, 0.0, 0.0, 0.0, M, G, KD)
    assert (T2, L2, bank2, ad, bd) == pytest.approx((T, L, 0.0, 0.0, 0.0), abs=1e-13)

    def f(t, s):
        return np.array(fixedwing_rates(s[3], s[4], s[5], T, L, 0.0, M, G, KD))

    dt, n = 0.01, 3000
    traj = rk4(f, np.array([1.0, 2.0, 100.0, v, alpha, beta]), dt, n)
    t = np.arange(n + 1) * dt
    np.testing.assert_allclose(traj[:, 2], 100.0 + v * math.sin(alpha) * t, atol=1e-9)
    np.testing.assert_allclose(
        traj[:, 0], 1.0 + v * math.cos(alpha) * math.cos(beta) * t, atol=1e-9
    )
    np.testing.assert_allclose(
        traj[:, 1], 2.0 + v * math.cos(alpha) * math.sin(beta) * t, atol=1e-9
    )
    np.testing.assert_allclose(traj[:, 3:], np.tile([v, alpha, beta], (n + 1, 1)), atol=1e-12)


# --------------------------------------------------------------------------------------------
# the conversion (tau, omega) -> (T, L, bank), eqs. 3D_Trans1-3 (docs/clarifications.md §3)
# --------------------------------------------------------------------------------------------


def test_virtual_to_real_round_trip():
    rng = np.random.default_rng(2)
    s = random_states(rng, 500)
    tau = rng.normal(scale=2.0, size=500)
    w = rng.normal(scale=0.3, size=(500, 3))
    for si, ti, wi in zip(s, tau, w, strict=True):
        v, a, b = si[3:]
        T, L, bank, ad, bd = virtual_to_real(v, a, b, ti, *wi, M, G, KD)
        assert L >= 0.0
        _, _, _, vd, ad6, bd6 = fixedwing_rates(v, a, b, T, L, bank, M, G, KD)
        assert vd == pytest.approx(ti, abs=1e-12)
        assert ad6 == pytest.approx(ad, abs=1e-12)
        assert bd6 == pytest.approx(bd, abs=1e-11)
        # the angle rates are those of hdot = omega x h ...
        ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
        hdot6 = np.array([-sa * cb * ad6 - ca * sb * bd6, -sa * sb * ad6 + ca * cb * bd6, ca * ad6])
        h = np.array(heading_from_angles(a, b))
        np.testing.assert_allclose(hdot6, np.cross(wi, h), atol=1e-11)
        # ... and only omega's component perpendicular to h enters
        np.testing.assert_allclose(np.cross(perp(wi, h), h), np.cross(wi, h), atol=1e-15)
        # position rates are v h, as in the matrix model
        pd = fixedwing_rates(v, a, b, T, L, bank, M, G, KD)[:3]
        np.testing.assert_allclose(pd, v * h, atol=1e-12)


def test_parallel_component_of_omega_is_ignored():
    rng = np.random.default_rng(3)
    for si in random_states(rng, 50):
        v, a, b = si[3:]
        h = np.array(heading_from_angles(a, b))
        w = rng.normal(scale=0.2, size=3)
        r1 = virtual_to_real(v, a, b, 0.3, *w, M, G, KD)
        r2 = virtual_to_real(v, a, b, 0.3, *(w + 0.7 * h), M, G, KD)
        r3 = virtual_to_real(v, a, b, 0.3, *perp(w, h), M, G, KD)
        np.testing.assert_allclose(r2, r1, atol=1e-12)
        np.testing.assert_allclose(r3, r1, atol=1e-12)


def test_bank_uses_atan2_for_pushover():
    """g cos χ - v χ̇ < 0 (push-over beyond 1 g): tan⁻¹ would flip L cos ϱ; atan2 does not."""
    v, a, b = 20.0, 0.0, 0.0
    wy = 1.0  # alphad = -wy cos b = -1 rad/s: strong nose-down
    T, L, bank, ad, bd = virtual_to_real(v, a, b, 0.0, 0.05, wy, 0.1, M, G, KD)
    assert ad == pytest.approx(-1.0)
    assert abs(bank) > math.pi / 2  # inverted: lift points down
    _, _, _, _, ad6, bd6 = fixedwing_rates(v, a, b, T, L, bank, M, G, KD)
    assert (ad6, bd6) == pytest.approx((ad, bd), abs=1e-12)
    bank_atan = math.atan(math.tan(bank))
    assert fixedwing_rates(v, a, b, T, L, bank_atan, M, G, KD)[4] > 0.0  # wrong sign


def test_negative_thrust_for_strong_deceleration():
    """T = m τ + F(v) - m g sin χ < 0 when the commanded deceleration exceeds drag + gravity.

    No exception: the value is returned as is (the engine reports, later saturates, it).
    """
    v, a, b, tau = 15.0, 0.0, 0.0, -5.0
    T, L, bank, _, _ = virtual_to_real(v, a, b, tau, 0.0, 0.0, 0.0, M, G, KD)
    assert T == pytest.approx(M * tau + AF.drag(v))
    assert T < 0.0
    assert fixedwing_rates(v, a, b, T, L, bank, M, G, KD)[3] == pytest.approx(tau)
    Ta = virtual_to_real_array(np.array([v, v]), 0.0, 0.0, np.array([tau, 0.0]), 0, 0, 0, M, G, KD)[
        0
    ]
    assert Ta[0] < 0.0 < Ta[1]
    # in a dive gravity helps even more
    Td = virtual_to_real(v, -0.3, b, -1.0, 0.0, 0.0, 0.0, M, G, KD)[0]
    assert Td == pytest.approx(-M + AF.drag(v) - M * G * math.sin(0.3))


def test_singularities_return_nonfinite_without_raising():
    """1/v and 1/cos α: the kernels do not check nor raise (the engine checks |α|, v)."""
    assert ALPHA_SINGULAR == pytest.approx(np.deg2rad(89.0))
    r = fixedwing_rates(0.0, 0.1, 0.2, 1.0, 15.0, 0.3, M, G, KD)
    assert not np.all(np.isfinite(r[4:]))
    big = fixedwing_rates(15.0, math.pi / 2, 0.2, 1.0, 15.0, 0.3, M, G, KD)[5]
    assert not math.isfinite(big) or abs(big) > 1e14
    bd = virtual_to_real(15.0, math.pi / 2, 0.2, 0.0, 0.1, 0.0, 0.0, M, G, KD)[4]
    assert not math.isfinite(bd) or abs(bd) > 1e14
    # within the guard the values are tame
    ok = virtual_to_real(15.0, ALPHA_SINGULAR, 0.2, 0.0, 0.01, 0.0, 0.0, M, G, KD)
    assert np.all(np.isfinite(ok)) and abs(ok[4]) < 1.0


def test_load_factor_level_turn():
    bank = np.deg2rad(45.0)
    L = M * G / math.cos(bank)
    assert load_factor(L, M, G) == pytest.approx(1.0 / math.cos(bank))
    pm = FixedWingPointMass(AF)
    np.testing.assert_allclose(
        pm.load_factor(np.array([[1.0, L, bank], [1.0, M * G, 0.0]])), [math.sqrt(2.0), 1.0]
    )


# --------------------------------------------------------------------------------------------
# the two parameterisations agree (eq. 3d_unicycle + eqs. 3D_Trans1-3 == eq. 3D_unicycle_matrix)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("perpendicular", [False, True], ids=["generic-omega", "omega-perp-h"])
def test_six_state_with_conversion_reproduces_matrix_model(perpendicular):
    xm, x6 = cross_check(perpendicular)
    alpha = x6[:, 4]
    assert np.ptp(alpha) > 0.2  # a genuinely 3-D run: climbs, dives and turns
    assert np.abs(alpha).max() < np.deg2rad(60)
    pos_err = np.linalg.norm(xm[:, :3] - x6[:, :3], axis=1).max()
    h6 = FixedWingPointMass.heading(x6)
    head_err = np.linalg.norm(xm[:, 3:6] - h6, axis=1).max()
    v_err = np.abs(xm[:, 6] - x6[:, 3]).max()
    assert pos_err < 1e-9, pos_err
    assert head_err < 1e-11, head_err
    assert v_err < 1e-11, v_err
    # the exact flow keeps |h| = 1; RK4 drifts by far less than the tolerance above
    assert np.abs(np.linalg.norm(xm[:, 3:6], axis=1) - 1.0).max() < 1e-11


def test_only_omega_perpendicular_to_h_matters_along_a_trajectory():
    """Removing ω's component along h changes neither model's trajectory (to round-off)."""
    xm_g, x6_g = cross_check(False, t_end=10.0)
    xm_p, x6_p = cross_check(True, t_end=10.0)
    assert np.abs(xm_g - xm_p).max() < 1e-11
    assert np.abs(x6_g - x6_p).max() < 1e-11


def test_literal_omega_z_as_beta_dot_disagrees():
    """Using ω_z as β̇ (the paper's literal eqs. 3D_Trans2-3) does not follow the matrix model
    (docs/clarifications.md §3). For ω ⊥ h the true heading rate is β̇ = ω_z / cos²α, so the
    literal reading turns too slowly whenever α ≠ 0; over this 20 s run (|α| ≤ 12°) it ends up
    metres off (measured 6.4 m), while the correct conversion stays at round-off (measured
    8e-13 m)."""
    xm, x6_lit = cross_check(True, literal=True)
    lit_err = np.linalg.norm(xm[:, :3] - x6_lit[:, :3], axis=1).max()
    xm2, x6 = cross_check(True)
    ok_err = np.linalg.norm(xm2[:, :3] - x6[:, :3], axis=1).max()
    assert lit_err > 1e-4, lit_err
    assert ok_err < 1e-9, ok_err
    assert lit_err > 1e5 * ok_err


def test_vectorised_classes_cross_check_batch():
    """The numpy classes, vectorised over 4 agents, reproduce the same agreement."""
    n_ag, dt, n = 4, 0.01, 1000
    phases = np.linspace(0.0, 2.0, n_ag)
    pm, mm = FixedWingPointMass(AF), FixedWingMatrixModel()
    x6_0 = np.column_stack(
        [
            np.zeros((n_ag, 2)),
            np.full(n_ag, 100.0),
            np.linspace(12, 20, n_ag),
            np.linspace(-0.2, 0.2, n_ag),
            phases,
        ]
    )

    def tw(t):
        d = [drive(t, p) for p in phases]
        return np.array([a for a, _ in d]), np.array([w for _, w in d])

    def f_m(t, s):
        tau, w = tw(t)
        return mm.rates(s, np.column_stack([tau, w]))

    def f_6(t, s):
        tau, w = tw(t)
        return pm.rates(s, pm.inputs_from_virtual(s, tau, w))

    xm = rk4(f_m, pm.to_matrix_state(x6_0), dt, n)
    x6 = rk4(f_6, x6_0, dt, n)
    err = np.linalg.norm(xm[..., :3] - x6[..., :3], axis=-1).max()
    assert err < 1e-8, err
    np.testing.assert_allclose(mm.renormalize(xm[-1, :, 3:6]), pm.heading(x6[-1]), atol=1e-10)


# --------------------------------------------------------------------------------------------
# 2-D unicycle (Remark rema:2D), shapes and errors
# --------------------------------------------------------------------------------------------


def test_unicycle_circle():
    v, om, th0 = 10.0, 0.2, 0.5
    uni = Unicycle2D()
    dt, n = 0.5, 120  # large step: the dt^4 term (3.5e-8 m) dominates round-off
    traj = rk4(lambda t, s: uni.rates(s, [v, om]), np.array([0.0, 0.0, th0]), dt, n)
    t = np.arange(n + 1) * dt
    x = (v / om) * (np.sin(th0 + om * t) - math.sin(th0))
    y = -(v / om) * (np.cos(th0 + om * t) - math.cos(th0))
    err = traj[:, :2] - np.column_stack([x, y])
    bound = 2.0 * v * om**3 * dt**4 / 2880.0
    np.testing.assert_allclose(err, circle_error_prediction(t, dt, v, om, th0), atol=0.02 * bound)
    np.testing.assert_allclose(traj[:, 2], th0 + om * t, atol=1e-12)
    np.testing.assert_allclose(
        uni.heading(traj[-1]), [math.cos(traj[-1, 2]), math.sin(traj[-1, 2])]
    )
    # agrees with the compiled kernel
    k = np.array([unicycle_rates(v, th, om) for th in traj[:, 2]])
    np.testing.assert_allclose(k, uni.rates(traj, [v, om]), rtol=1e-15, atol=1e-15)


def test_class_metadata_and_shape_errors():
    pm, mm, uni = FixedWingPointMass(), FixedWingMatrixModel(), Unicycle2D()
    assert pm.state_names == ("x", "y", "z", "v", "alpha", "beta")
    assert pm.input_names == ("T", "L", "bank")
    assert mm.state_names == ("x", "y", "z", "hx", "hy", "hz", "v")
    assert mm.input_names == ("tau", "wx", "wy", "wz")
    assert uni.state_names == ("x", "y", "theta") and uni.input_names == ("v", "omega")
    assert (pm.n_states, pm.n_inputs, mm.n_states, mm.n_inputs) == (6, 3, 7, 4)
    # single agent and broadcasting of one input row over agents
    s = np.array([0.0, 0.0, 0.0, 15.0, 0.0, 0.0])
    assert pm.rates(s, [AF.drag(15.0), M * G, 0.0]).shape == (6,)
    assert pm.rates(np.tile(s, (5, 1)), [1.0, 10.0, 0.1]).shape == (5, 6)
    assert mm.rates(np.zeros((5, 7)), [1.0, 0.0, 0.0, 0.1]).shape == (5, 7)
    with pytest.raises(ModelError, match="state"):
        pm.rates(np.zeros((3, 5)), np.zeros((3, 3)))
    with pytest.raises(ModelError, match="inputs"):
        mm.rates(np.zeros((3, 7)), np.zeros((3, 3)))
    with pytest.raises(ModelError, match="inputs"):
        uni.rates(np.zeros(3), np.zeros(3))
    with pytest.raises(ModelError, match="nonzero"):
        mm.renormalize([0.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="Airframe"):
        FixedWingPointMass({"mass": 1.0})  # type: ignore[arg-type]
