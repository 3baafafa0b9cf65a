"""The flight envelope in the fixed-wing plants: clipping in closed loop, bit-for-bit inside
the envelope, the analytic turn in the plant kernels, presets and scenario errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slaft.analysis import summarize
from slaft.control import ControllerConfig
from slaft.errors import ScenarioError
from slaft.formation import paper_3d_formation
from slaft.maneuver import paper_3d_maneuver
from slaft.models.envelope import AIRFRAME_PRESETS, LIMIT_NAMES, SAT_BITS
from slaft.models.plants import PLANTS
from slaft.scenario import load_scenario
from slaft.sim import InitialConditions, SimConfig, simulate

FIXED_WING = ("matrix", "sixstate")

#: Tight limits that paper-3d's transient must hit (thrust, bank, load factor, speed, γ).
TIGHT = {
    "thrust_min": 0.0,
    "thrust_max": 2.0,
    "bank_max_deg": 20.0,
    "load_factor_min": 0.5,
    "load_factor_max": 1.1,
    "speed_min": 14.0,
    "speed_max": 16.0,
    "flight_path_max_deg": 5.0,
}


def _run(plant: str, envelope: dict | None, t_end: float = 30.0, **plant_keys):
    f, m = paper_3d_formation(), paper_3d_maneuver()
    off = np.array([[5.0, -3, 2], [-4, 4, -2], [3, 3, 3], [-3, -5, 1], [2, -2, -4]])
    ic = InitialConditions.from_target(f, m, position_offset=off, estimate_offset=2 * off)
    cfg = PLANTS[plant].Config(kind=plant, envelope=envelope, **plant_keys)
    sim = SimConfig(t_end=t_end, dt=0.01, record_interval=0.05)
    return simulate(f, m, ic, plant=cfg, controller=ControllerConfig(), sim=sim)


@pytest.mark.parametrize("plant", FIXED_WING)
def test_clipping_holds_at_every_record(plant: str) -> None:
    ds = _run(plant, TIGHT)
    assert ds.attrs["status"] == "ok"
    fol = np.flatnonzero(ds.is_leader.values == 0)
    T = ds.thrust.values[:, fol]
    bank = ds.bank.values[:, fol]
    n = ds.load_factor.values[:, fol]
    tol = 1e-9
    assert T.min() >= TIGHT["thrust_min"] - tol and T.max() <= TIGHT["thrust_max"] + tol
    assert np.abs(bank).max() <= math.radians(TIGHT["bank_max_deg"]) + tol
    assert n.min() >= TIGHT["load_factor_min"] - tol and n.max() <= TIGHT["load_factor_max"] + tol
    # the demands went beyond the limits (the test is not vacuous) and were flagged
    assert ds.thrust_demand.values[:, fol].max() > TIGHT["thrust_max"] + 1.0
    assert np.abs(ds.bank_demand.values[:, fol]).max() > math.radians(TIGHT["bank_max_deg"] + 5)
    for name in ("thrust_max", "bank_max_deg", "speed_min", "speed_max", "flight_path_max_deg"):
        assert ds[f"saturated_{name}"].values[:, fol].any(), name
        assert not ds[f"saturated_{name}"].values[:, ds.is_leader.values == 1].any()
    sat = summarize(ds)["saturation"]
    assert set(sat) == set(LIMIT_NAMES)
    assert sat["thrust_max"]["peak_demanded"] == pytest.approx(
        float(ds.thrust_demand.values[:, fol].max())
    )
    frac = float(ds.saturated_bank_max_deg.values[:, fol].mean())
    assert sat["bank_max_deg"]["fraction"] == pytest.approx(frac) and 0 < frac < 1
    assert sat["bank_max_deg"]["agents"] == sorted(
        int(a) for a in fol[ds.saturated_bank_max_deg.values[:, fol].any(axis=0)]
    )
    assert sat["speed_min"]["time_outside"] >= 0.0


@pytest.mark.parametrize("plant", FIXED_WING)
def test_inside_the_envelope_is_bit_for_bit(plant: str) -> None:
    """Limits that paper-3d never reaches: every variable equals the run without them."""
    wide = {"thrust_min": -100.0, "thrust_max": 100.0, "bank_max_deg": 89.0,
            "load_factor_min": -10.0, "load_factor_max": 10.0}  # fmt: skip
    ref = _run(plant, None, t_end=15.0)
    env = _run(plant, wide, t_end=15.0)
    for name in ref.data_vars:
        assert np.array_equal(ref[name].values, env[name].values, equal_nan=True), name
    for name in wide:
        assert not env[f"saturated_{name}"].values.any()
    assert "saturation" not in summarize(ref)


def _fly_plant(plant: str, envelope: dict, cmd: np.ndarray, v: float, t_end: float, dt: float):
    """RK4 of one follower under a constant command through the plant's own kernels."""
    P = PLANTS[plant]
    par = P.params(P.Config(kind=plant, envelope=envelope))
    pos = np.array([[[0.0, 0.0, 100.0]]])
    X = np.ascontiguousarray(P.initial_state(pos, np.zeros((1, 1, 2)), np.array([[v]]))
                             .transpose(1, 2, 0))  # fmt: skip
    S = X.shape[1]
    fol = np.array([0])
    CMD = np.ascontiguousarray(cmd.reshape(1, 4, 1))
    VEL, U = np.zeros((1, 3, 1)), np.zeros((1, len(P.INPUTS), 1))

    def f(x):
        dX = np.zeros((1, S, 1))
        P.rates(x, CMD, fol, par, VEL, dX, U, True)
        return dX

    path, inputs = [X[0, :3, 0].copy()], []
    for _ in range(round(t_end / dt)):
        k1 = f(X)
        inputs.append(U[0, :, 0].copy())
        k2 = f(X + 0.5 * dt * k1)
        k3 = f(X + 0.5 * dt * k2)
        k4 = f(X + dt * k3)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        P.project(X)
        path.append(X[0, :3, 0].copy())
    return np.array(path), np.array(inputs)


@pytest.mark.parametrize("plant", FIXED_WING)
def test_coordinated_turn_in_the_plant_flies_the_45_degree_radius(plant: str) -> None:
    """A level turn that needs bank 60° with bank_max 45°: radius v²/(g tan 45°), level."""
    v, g = 15.0, 9.81
    rate60 = g * math.tan(math.radians(60.0)) / v  # the command: turn at the 60° rate
    cmd = np.array([0.0, 0.0, 0.0, rate60])
    path, u = _fly_plant(plant, {"bank_max_deg": 45.0}, cmd, v, t_end=12.0, dt=0.005)
    radius = v * v / (g * math.tan(math.radians(45.0)))
    centre = np.array([0.0, radius])
    assert np.abs(np.linalg.norm(path[:, :2] - centre, axis=1) - radius).max() < 1e-6 * radius
    assert np.abs(path[:, 2] - 100.0).max() < 1e-8
    bank_col, flag_col = (
        PLANTS[plant].INPUTS.index("bank"),
        PLANTS[plant].INPUTS.index("saturation"),
    )
    assert np.allclose(u[:, bank_col], math.radians(45.0), atol=1e-12)
    assert np.all(u[:, flag_col].astype(int) & SAT_BITS["bank_max_deg"])
    assert np.allclose(u[:, PLANTS[plant].INPUTS.index("bank_demand")], math.radians(60.0),
                       atol=1e-9)  # fmt: skip


def test_plant_parameters_carry_the_limits_by_name() -> None:
    """The kernels pass a plant's parameters as the limits: the same fields, in SI."""
    from slaft.models.envelope import Envelope, EnvelopeLimits

    P = PLANTS["matrix"]
    par = P.params(P.Config(kind="matrix", envelope={"bank_max_deg": 45.0}))
    assert par.enveloped and par.bank_max == pytest.approx(math.pi / 4)
    lim = Envelope(bank_max_deg=45.0).limits()
    assert tuple(getattr(par, f) for f in EnvelopeLimits._fields) == tuple(lim)


def test_airframe_preset_fills_what_the_scenario_leaves_out() -> None:
    P = PLANTS["sixstate"]
    af, env = AIRFRAME_PRESETS["small-uav"]
    cfg = P.Config(kind="sixstate", airframe="small-uav")
    assert cfg.mass == af.mass and cfg.envelope == env and cfg.enveloped
    cfg = P.Config(kind="sixstate", airframe="small-uav", mass=3.0,
                   envelope={"bank_max_deg": 45.0})  # fmt: skip
    assert cfg.mass == 3.0 and cfg.wing_area == af.wing_area
    assert cfg.envelope.bank_max_deg == 45.0 and cfg.envelope.speed_max == env.speed_max
    assert not P.Config(kind="sixstate", airframe="paper").enveloped
    assert not P.Config(kind="sixstate").enveloped


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (["plant.envelope.thrust_min=30", "plant.envelope.thrust_max=20"],
         "plant.envelope.thrust_max"),
        (["plant.envelope.thrust_max=-1"], "plant.envelope.thrust_max"),
        (["plant.envelope.bank_max_deg=90"], "plant.envelope.bank_max_deg"),
        (["plant.envelope.load_factor_min=2", "plant.envelope.load_factor_max=1"],
         "plant.envelope.load_factor_max"),
        (["plant.envelope.stall_prevention=true"], "plant.envelope.stall_prevention"),
        (["plant.airframe='cessna'"], "plant.airframe"),
    ],
)  # fmt: skip
def test_bad_limits_in_a_scenario_are_one_line_errors(overrides: list[str], key: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper-3d", overrides)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(key) and "Value error" not in msg


def test_a_bad_limit_points_at_its_line(tmp_path: Path) -> None:
    text = load_scenario("paper-3d-envelope").text.replace(
        "[plant.envelope]\n", "[plant.envelope]\nbank_max_deg = 95.0\n"
    )
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    line = text.splitlines().index("bank_max_deg = 95.0") + 1
    assert exc.value.line == line and "bank_max_deg" in str(exc.value)


def test_the_unicycle_has_no_envelope() -> None:
    with pytest.raises(ScenarioError, match=r"plant\.envelope"):
        load_scenario("paper-2d", ["plant.envelope.bank_max_deg=30"])


def test_check_compares_the_target_with_the_envelope(tmp_path: Path) -> None:
    """A 60° roll of the formation in 2 s asks for far more bank than 50°: the check names
    the stage, the time and the agent; paper-3d's own 20 s roll passes."""
    text = load_scenario("paper-3d-envelope").text
    assert "t0 = 120.0\nt1 = 140.0" in text
    path = tmp_path / "fast-roll.toml"
    path.write_text(text.replace("t0 = 120.0\nt1 = 140.0", "t0 = 120.0\nt1 = 122.0"))
    rep = load_scenario(path).check()
    c = rep["envelope.target.bank_max_deg"]
    assert not c.passed and c.value < 0
    assert "maneuver.stages[3] needs bank" in c.detail and "> bank_max_deg 50 at t = 12" in c.detail
    assert load_scenario("paper-3d-envelope").check()["envelope.target.bank_max_deg"].passed
    assert "envelope.target.bank_max_deg" not in {c.name for c in load_scenario("paper-3d")
                                                  .check().checks}  # fmt: skip


def test_cli_run_reports_saturation(tmp_path: Path) -> None:
    """`slaft run` prints a row per limit and writes saturation.<limit> to summary.json."""
    import json

    from typer.testing import CliRunner

    from slaft.cli import app

    out = tmp_path / "run"
    args = ["run", "paper-3d-envelope", "--set", "sim.t_end=10", "--set", "outputs.figures=false"]
    res = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    sat = summary["saturation"]
    assert set(sat) == set(LIMIT_NAMES)
    assert sat["thrust_min"]["fraction"] > 0 and sat["thrust_min"]["peak_demanded"] < 0
    for name in LIMIT_NAMES:
        assert f"saturated: {name}" in res.output
