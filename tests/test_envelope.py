"""Flight envelope: limits, the inverse conversion, clipping, guidance shaping, target checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slaft.analysis.envelope import target_demands, target_envelope_checks
from slaft.errors import ModelError
from slaft.formation import paper_3d_formation
from slaft.maneuver.plan import AffineManeuver, paper_3d_maneuver
from slaft.maneuver.stages import Rotation
from slaft.models.airframe import Airframe
from slaft.models.envelope import (
    SAT_BITS,
    Envelope,
    airframe_preset,
    apply_envelope,
    bank_limit,
    clip_real_inputs,
    flight_path_angle,
    flown_virtual,
    real_to_virtual,
    shape_guidance,
)
from slaft.models.fixedwing import angles_from_heading, fixedwing_rates, virtual_to_real

AF = Airframe()
M, G, KD = AF.mass, AF.g, AF.drag_coeff


def _random_commands(n: int, seed: int = 0) -> np.ndarray:
    """Rows (v, α, β, τ, ωx, ωy, ωz) with ω ⊥ h, as the SLAFT laws produce (ω = h × w / v)."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(5.0, 30.0, n)
    al = rng.uniform(-1.2, 1.2, n)
    be = rng.uniform(-np.pi, np.pi, n)
    tau = rng.normal(0.0, 3.0, n)
    h = np.stack([np.cos(al) * np.cos(be), np.cos(al) * np.sin(be), np.sin(al)], -1)
    w = np.cross(h, rng.normal(0.0, 10.0, (n, 3))) / v[:, None]
    return np.column_stack([v, al, be, tau, w])


def test_real_to_virtual_inverts_the_conversion() -> None:
    rows = _random_commands(2000)
    worst = 0.0
    for v, al, be, tau, wx, wy, wz in rows:
        T, L, bank, _, _ = virtual_to_real(v, al, be, tau, wx, wy, wz, M, G, KD)
        w = real_to_virtual(v, al, be, T, L, bank, M, G, KD)
        scale = max(1.0, abs(tau), math.hypot(wx, wy, wz))
        worst = max(
            worst, max(abs(a - b) for a, b in zip(w, (wx, wy, wz, tau), strict=True)) / scale
        )
    assert worst < 1e-12


def test_inactive_envelope_is_bit_for_bit() -> None:
    lim = Envelope().limits()
    for v, al, be, tau, wx, wy, wz in _random_commands(500, seed=1):
        ref = virtual_to_real(v, al, be, tau, wx, wy, wz, M, G, KD)[:3]
        T, L, bank, Td, Ld, bd, flags = apply_envelope(v, al, be, tau, wx, wy, wz, M, G, KD, lim)
        assert (T, L, bank) == ref and (Td, Ld, bd) == ref and flags == 0


def test_inputs_inside_the_envelope_pass_unchanged() -> None:
    """Limits that do not bite change nothing, bit for bit (push-overs included)."""
    lim = Envelope(
        thrust_min=-1e6, thrust_max=1e6, bank_max_deg=89.9, load_factor_min=-1e3,
        load_factor_max=1e3, speed_min=0.1, speed_max=1e3, flight_path_max_deg=88.9,
        guidance_rate=1e9,
    ).limits()  # fmt: skip
    n_same = n_flip = 0
    for v, al, be, tau, wx, wy, wz in _random_commands(500, seed=2):
        ref = virtual_to_real(v, al, be, tau, wx, wy, wz, M, G, KD)[:3]
        T, L, bank, *_, flags = apply_envelope(v, al, be, tau, wx, wy, wz, M, G, KD, lim)
        if flags:
            continue
        if abs(ref[2]) <= 0.5 * math.pi:
            assert (T, L, bank) == ref
            n_same += 1
        else:  # a push-over: the same force, written with signed lift and |ϱ| ≤ 90°
            assert abs(bank) <= 0.5 * math.pi and L < 0 and T == ref[0]
            for f in (math.cos, math.sin):
                assert L * f(bank) == pytest.approx(ref[1] * f(ref[2]), rel=1e-12, abs=1e-9)
            n_flip += 1
    assert n_same > 300 and n_flip > 10  # the test is not vacuous


def test_clipping_holds_for_every_command() -> None:
    env = airframe_preset("small-uav")[1]
    lim = env.limits()
    w = M * G
    seen = 0
    for v, al, be, tau, wx, wy, wz in _random_commands(3000, seed=3):
        T, L, bank, *_, flags = apply_envelope(v, al, be, tau, wx, wy, wz, M, G, KD, lim)
        assert lim.thrust_min - 1e-9 <= T <= lim.thrust_max + 1e-9
        assert abs(bank) <= lim.bank_max + 1e-9
        assert lim.n_min - 1e-9 <= L / w <= lim.n_max + 1e-9
        seen |= flags
    # every input limit was exercised by the random commands
    for key in ("thrust_min", "thrust_max", "bank_max_deg", "load_factor_min", "load_factor_max"):
        assert seen & SAT_BITS[key], key


def test_stall_prevention_limits_bank_by_load_factor() -> None:
    """ArduPlane: 1/cos ϱ ≤ (v/v_min)², so at v = √2 v_min the bank is limited to 60°."""
    lim = Envelope(speed_min=10.0, stall_prevention=True).limits()
    v = 10.0 * math.sqrt(2.0)
    _, _, bank, flags = clip_real_inputs(v, 5.0, 4.0 * M * G, math.radians(75.0), M, G, lim)
    assert bank == pytest.approx(math.radians(60.0), abs=1e-12)
    assert flags & SAT_BITS["bank_max_deg"]


def _fly(inputs, state, t_end: float, dt: float = 0.01) -> np.ndarray:
    """RK4 of eq. 3d_unicycle with the inputs a function of the state; returns the path."""
    path = [state.copy()]
    x = state.copy()

    def f(s: np.ndarray) -> np.ndarray:
        T, L, bank = inputs(s)
        return np.array(fixedwing_rates(s[3], s[4], s[5], T, L, bank, M, G, KD))

    for _ in range(round(t_end / dt)):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        path.append(x.copy())
    return np.array(path)


def test_coordinated_turn_flies_the_limited_bank_radius() -> None:
    """A level turn that needs bank 60° with bank_max 45°: radius v²/(g tan 45°), level."""
    v = 15.0
    rate60 = G * math.tan(math.radians(60.0)) / v  # β̇ of the 60° level turn
    lim = Envelope(bank_max_deg=45.0).limits()

    def inputs(s: np.ndarray) -> tuple[float, float, float]:
        # command: hold speed and flight path, turn at the 60° rate (ω = β̇ e_z, α = 0)
        T, L, bank, *_ = apply_envelope(s[3], s[4], s[5], 0.0, 0.0, 0.0, rate60, M, G, KD, lim)
        return T, L, bank

    _, _, b0 = inputs(np.array([0, 0, 0, v, 0.0, 0.0]))
    assert b0 == pytest.approx(math.radians(45.0), abs=1e-12)
    path = _fly(inputs, np.array([0.0, 0.0, 100.0, v, 0.0, 0.0]), t_end=20.0)
    xy = path[:, :2]
    # centre of the circle: from the start, a quarter of a circle to the left (+y)
    radius = v * v / (G * math.tan(math.radians(45.0)))
    centre = np.array([0.0, radius])
    assert np.abs(np.linalg.norm(xy - centre, axis=1) - radius).max() < 1e-6 * radius
    assert np.abs(path[:, 2] - 100.0).max() < 1e-9  # level
    assert np.abs(path[:, 3] - v).max() < 1e-9  # constant speed


def test_guidance_keeps_speed_above_speed_min() -> None:
    """A command that decelerates hard: v decays to speed_min and never crosses it."""
    lim = Envelope(speed_min=10.0, guidance_rate=2.0).limits()
    v, dt, vs = 15.0, 0.01, []
    for _ in range(1000):
        tau = shape_guidance(v, 0.0, 0.0, -5.0, 0.0, 0.0, 0.0, lim)[0]
        v += dt * tau
        vs.append(v)
    vs = np.array(vs)
    assert vs.min() >= 10.0 and vs[-1] == pytest.approx(10.0, abs=1e-6)
    # and from below it comes back up at the guidance rate
    tau, *_, flags = shape_guidance(8.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, lim)
    assert tau == pytest.approx(4.0) and flags == SAT_BITS["speed_min"]


def test_guidance_limits_the_flight_path_and_keeps_the_turn() -> None:
    lim = Envelope(flight_path_max_deg=20.0, guidance_rate=1.0).limits()
    al, be, v = math.radians(19.0), 0.3, 15.0
    h = np.array([math.cos(al) * math.cos(be), math.cos(al) * math.sin(be), math.sin(al)])
    e_al = np.array([-math.sin(al) * math.cos(be), -math.sin(al) * math.sin(be), math.cos(al)])
    e_be = np.array([-math.sin(be), math.cos(be), 0.0])
    hd = 0.5 * e_al + 0.2 * e_be  # pitch up at 0.5 rad/s while turning
    w = np.cross(h, hd)
    _, wx, wy, wz, flags = shape_guidance(v, al, be, 0.0, *w, lim)
    hd2 = np.cross([wx, wy, wz], h)
    assert flags == SAT_BITS["flight_path_max_deg"]
    assert hd2 @ e_al == pytest.approx(math.radians(1.0), rel=1e-12)  # k (γ_max - α)
    assert hd2 @ e_be == pytest.approx(0.2, rel=1e-12)


@pytest.mark.parametrize(
    ("kw", "key"),
    [
        ({"thrust_min": 5.0, "thrust_max": 1.0}, "thrust_min"),
        ({"thrust_max": -1.0}, "thrust_max"),
        ({"bank_max_deg": 90.0}, "bank_max_deg"),
        ({"bank_max_deg": 0.0}, "bank_max_deg"),
        ({"load_factor_min": 2.0, "load_factor_max": 1.0}, "load_factor_min"),
        ({"speed_min": 20.0, "speed_max": 10.0}, "speed_min"),
        ({"flight_path_max_deg": 95.0}, "flight_path_max_deg"),
        ({"bank_max_deg": True}, "bank_max_deg"),
        ({"thrust_max": float("nan")}, "thrust_max"),
        ({"stall_prevention": True}, "stall_prevention"),
        ({"bogus": 1.0}, "bogus"),
    ],
)
def test_bad_limits_are_one_line_errors(kw: dict, key: str) -> None:
    with pytest.raises(ModelError) as exc:
        Envelope.make(**kw)
    msg = str(exc.value)
    assert "\n" not in msg and key in msg and msg.startswith("plant.envelope.")


def test_presets() -> None:
    af, env = airframe_preset("small-uav")
    assert af.mass == 2.5 and (env.speed_min, env.speed_max, env.bank_max_deg) == (10, 20, 50)
    assert env.flight_path_max_deg == pytest.approx(math.degrees(math.asin(5 / 15)))
    af, env = airframe_preset("paper")
    assert af == Airframe() and not env.active
    with pytest.raises(ModelError, match="plant.airframe"):
        airframe_preset("cessna")


def test_target_demands_of_a_level_cruise() -> None:
    f, man = paper_3d_formation(), paper_3d_maneuver()
    dem = target_demands(f, man, AF, [0.0, 10.0])
    assert np.allclose(dem["speed"], 15.0) and np.allclose(dem["load_factor"], 1.0)
    assert np.allclose(dem["bank"], 0.0) and np.allclose(dem["thrust"], KD * 15.0**2)


def test_target_checks_name_stage_time_and_agent() -> None:
    """A 170° roll about x in 2 s (the issue's example) needs far more bank than 45°."""
    f = paper_3d_formation()
    base = paper_3d_maneuver()
    man = AffineManeuver(
        3, A0=base.A0, b0=base.b0, cruise_velocity=base.cruise_velocity,
        stages=[Rotation(20.0, 22.0, math.radians(170.0), axis=(1.0, 0.0, 0.0))],
    )  # fmt: skip
    t = np.arange(0.0, 30.0, 0.05)
    env = Envelope(bank_max_deg=45.0, load_factor_max=3.0, speed_max=25.0)
    checks = {c.name: c for c in target_envelope_checks(f, man, AF, env, t)}
    bank = checks["envelope.target.bank_max_deg"]
    assert not bank.passed and bank.value < 0
    assert bank.detail.startswith("maneuver.stages[0] needs bank ")
    assert "> bank_max_deg 45 at t = " in bank.detail and "(agent " in bank.detail
    tt = float(bank.detail.split("at t = ")[1].split(" s")[0])
    assert 20.0 <= tt <= 22.0
    # the worst excess is reported: recompute it independently of the message
    dem = target_demands(f, man, AF, t)
    assert bank.value == pytest.approx(45.0 - np.degrees(np.abs(dem["bank"])).max())
    assert checks["envelope.target.load_factor_max"].passed is False
    # cruise only: passes
    ok = target_envelope_checks(f, base, AF, Envelope(bank_max_deg=45.0), [0.0, 5.0])
    assert ok[0].passed


@pytest.mark.parametrize(
    "limits",
    [
        {},
        {"bank_max_deg": 30.0},
        {"load_factor_min": 0.5, "load_factor_max": 1.5},
        {"thrust_min": 0.0, "thrust_max": 5.0},
        {"speed_min": 10.0, "speed_max": 20.0, "stall_prevention": True},
        {"speed_min": 10.0, "stall_prevention": True, "bank_max_deg": 80.0},
        {"flight_path_max_deg": 20.0, "guidance_rate": 2.0},
        dict(airframe_preset("small-uav")[1].model_dump(exclude_unset=True)),
        {"thrust_min": 0.0, "thrust_max": 3.0, "bank_max_deg": 20.0, "load_factor_min": 0.8,
         "load_factor_max": 1.2, "speed_min": 14.0, "speed_max": 16.0,
         "flight_path_max_deg": 5.0, "stall_prevention": True},
    ],
)  # fmt: skip
def test_flown_virtual_is_the_angle_form_up_to_round_off(limits: dict) -> None:
    """The direction-cosine kernel of the matrix plant equals apply_envelope followed by
    real_to_virtual (the angle form) to round-off, for headings of any length, and passes a
    command inside the envelope bit for bit."""
    lim = Envelope(**limits).limits()
    cbm, sbm = bank_limit(lim)
    signed_lift = lim.bank_max < math.inf or lim.stall_prevention > 0 or lim.n_min > -math.inf
    signed_lift = signed_lift or lim.n_max < math.inf
    rng = np.random.default_rng(7)
    worst, clipped = 0.0, 0
    for v, al, be, tau, wx, wy, wz in _random_commands(3000, seed=3):
        scale_h = rng.uniform(0.98, 1.02)  # an RK4 stage's h is off unit length
        hx = scale_h * math.cos(al) * math.cos(be)
        hy = scale_h * math.cos(al) * math.sin(be)
        hz = scale_h * math.sin(al)
        a, b = angles_from_heading(hx, hy, hz)
        T, L, bank, _, _, _, flags = apply_envelope(v, a, b, tau, wx, wy, wz, M, G, KD, lim)
        ref = (tau, wx, wy, wz)
        if flags:
            clipped += 1
            w = real_to_virtual(v, a, b, T, L, bank, M, G, KD)
            ref = (w[3], w[0], w[1], w[2])
        out = flown_virtual(hx, hy, hz, v, tau, wx, wy, wz, M, G, KD, lim, cbm, sbm)
        got = out[:4]
        # what the plant records: apply_envelope's outputs
        T2, ell, cr, sr, td2, num, den, flags2 = out[4:]
        assert flags2 == flags
        ref_rec = apply_envelope(v, a, b, tau, wx, wy, wz, M, G, KD, lim)
        signed = signed_lift
        rec = (T2, ell if signed else M * math.hypot(num, den),
               math.atan2(sr, cr) if signed else math.atan2(num, den), td2,
               M * math.hypot(num, den), math.atan2(num, den))  # fmt: skip
        for x, y in zip(rec, ref_rec[:6], strict=True):
            worst = max(worst, abs(x - y) / max(1.0, abs(y)))
        if not flags:
            assert got == ref  # inside the envelope: the command itself
        scale = max(1.0, abs(tau), math.hypot(wx, wy, wz), abs(ref[0]), math.hypot(*ref[1:]))
        worst = max(worst, max(abs(x - y) for x, y in zip(got, ref, strict=True)) / scale)
    assert worst < 1e-12
    assert clipped > 0 or not limits


def test_flight_path_angle_is_atan2_to_an_ulp_or_two() -> None:
    """The branch-free atan2(h_z, |h_xy|) of the matrix plant's envelope against libm."""
    rng = np.random.default_rng(11)
    hz = np.concatenate([rng.normal(0.0, 1.0, 20000), rng.normal(0.0, 1e-3, 2000),
                         [0.0, -0.0, 1.0, -1.0, 0.66, 2.414213562373095, 1e-300]])  # fmt: skip
    hxy = np.abs(np.concatenate([rng.normal(0.0, 1.0, 20000), rng.normal(0.0, 1.0, 2000),
                                 [1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0]]))  # fmt: skip
    got = np.array([flight_path_angle(z, r) for z, r in zip(hz, hxy, strict=True)])
    ref = np.arctan2(hz, hxy)
    assert np.all(np.abs(got - ref) <= 2 * np.spacing(np.abs(ref)) + 1e-300)
