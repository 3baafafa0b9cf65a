"""One definition per setting: the run settings are one model for the Python API and the
scenario file, each derived default is one function, each set-up check one function whose
keyed error the scenario builder places at the file's line."""

from __future__ import annotations

import numpy as np
import pytest

from slaft.errors import ScenarioError, SimulationError
from slaft.models.plants import default_kind
from slaft.scenario import load_scenario, parse_scenario, schema
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.config import effective_v_min
from slaft.sim.engine import velocity_angles

MINIMAL = """\
[formation]
nominal = [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [0.3, 0.2]]
leaders = [0, 1, 2]
edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4], [2, 4], [3, 4], [1, 3]]
"""


def _file_error(text: str, overrides: tuple[str, ...] = ()) -> ScenarioError:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, label="bad.toml", overrides=overrides)
    return err.value


def _api_error(make) -> SimulationError:
    with pytest.raises(SimulationError) as err:
        make()
    return err.value


def test_sim_config_is_the_scenarios_sim_table() -> None:
    assert schema.ScenarioConfig.model_fields["sim"].annotation is SimConfig
    assert not hasattr(schema, "SimSpec")
    scn = load_scenario("paper-2d", ["sim.t_end=3", "sim.seed=4"])
    assert type(scn.sim) is SimConfig and scn.sim is scn.config.sim
    assert scn.sim == SimConfig(t_end=3, dt=0.01, seed=4)
    defs = schema.scenario_json_schema()["$defs"]["SimConfig"]["properties"]
    assert list(defs) == list(SimConfig.model_fields)
    assert defs["alpha_max_deg"]["maximum"] == 89.0  # models.fixedwing.ALPHA_SINGULAR
    # numbers as the Python API has always taken them, stored as Python's (JSON-ready)
    sim = SimConfig(t_end=np.float32(5), dt=1, record_interval=2, seed=np.int64(3),
                    record_eigenvalues=np.True_)  # fmt: skip
    assert [type(v) for v in (sim.t_end, sim.dt, sim.seed, sim.record_eigenvalues)] == [
        float, float, int, bool]  # fmt: skip
    for bad in ({"seed": True}, {"seed": 2.0}, {"t_end": "5"}, {"record_eigenvalues": 1}):
        with pytest.raises(SimulationError, match=rf"^sim\.{next(iter(bad))} must be "):
            SimConfig(**bad)
    # a copy with changes is validated like a new config
    assert SimConfig().replace(dt=0.005).dt == 0.005
    with pytest.raises(SimulationError, match=r"^sim\.dt = 2\.0 is larger than sim\.t_end"):
        SimConfig(t_end=1.0).replace(dt=2.0)


@pytest.mark.parametrize(
    ("settings", "key"),
    [
        ({"t_end": 1.0, "dt": 2.0}, ("sim", "dt")),  # across keys: a model validator
        ({"dt": 0.1, "record_interval": 0.05}, ("sim", "record_interval")),
        ({"t_end": 1e6, "dt": 1e-14}, ("sim", "t_end")),  # steps out of range
    ],
)
def test_a_check_across_keys_is_one_keyed_line_from_python_and_from_a_file(
    settings: dict, key: tuple
) -> None:
    api = _api_error(lambda: SimConfig(**settings))
    text = MINIMAL + "[sim]\n" + "".join(f"{k} = {v!r}\n" for k, v in settings.items())
    line = 6 + list(settings).index(key[1])
    exc = _file_error(text)
    assert api.key == exc.key == key
    assert exc.line == line
    assert str(exc) == f"{api} (bad.toml, line {line})"
    assert "\n" not in str(exc)


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("alpha_max_deg", 89.5, "≤ 89"),
        ("chunk_steps", 2.5, "integer"),
        ("method", "euler", "'rk4' or 'solve_ivp'"),
        ("v_min", -1.0, "≥ 0"),
    ],
)
def test_a_bad_value_is_keyed_alike_from_python_and_from_a_file(
    key: str, value: object, needle: str
) -> None:
    api = _api_error(lambda: SimConfig(**{key: value}))
    assert str(api).startswith(f"sim.{key} must be ") and needle in str(api)
    exc = _file_error(MINIMAL + f"[sim]\n{key} = {value!r}\n".replace("'", '"'))
    assert api.key == exc.key == ("sim", key) and exc.line == 6
    assert str(exc).startswith(f"sim.{key}: ") and str(exc).endswith("(bad.toml, line 6)")


def test_an_initial_speed_check_is_the_engines_from_python_and_from_a_file() -> None:
    base = load_scenario("paper-3d", ["sim.t_end=1"])
    slow = base.initial.speeds[0].copy()
    slow[2] = 2.0
    ic = InitialConditions(base.initial.positions[0], base.initial.estimates[0],
                           base.initial.headings[0], slow)  # fmt: skip
    api = _api_error(lambda: simulate(base.formation, base.maneuver, ic, plant=base.plant,
                                      controller=base.controller, sim=base.sim))  # fmt: skip
    vmin = effective_v_min(base.sim, "matrix")
    assert str(api) == (f"initial.speeds: follower 6 starts at 2 m/s, at or below the stall "
                        f"speed sim.v_min = {vmin:g} m/s")  # fmt: skip
    speeds = ", ".join(f"{v:.17g}" for v in slow)
    text = base.text.replace("[initial]", f"[initial]\nspeeds = [{speeds}]")
    exc = _file_error(text, ("sim.t_end=1",))
    line = text.splitlines().index(f"speeds = [{speeds}]") + 1
    assert exc.key == api.key == ("initial", "speeds")
    assert str(exc) == f"{api} (bad.toml, line {line})"


def test_a_flight_path_check_is_the_engines_from_python_and_from_a_file() -> None:
    base = load_scenario("paper-3d", ["sim.t_end=1", "sim.alpha_max_deg=10"])
    steep = base.initial.headings[0].copy()
    steep[1, 0] = np.radians(12.0)
    ic = InitialConditions(base.initial.positions[0], base.initial.estimates[0], steep,
                           base.initial.speeds[0])  # fmt: skip
    api = _api_error(lambda: simulate(base.formation, base.maneuver, ic, plant=base.plant,
                                      controller=base.controller, sim=base.sim))  # fmt: skip
    assert api.key == ("initial", "headings")
    assert str(api) == ("the initial flight-path angle of follower 5, 12°, is beyond ±10° "
                        "(sim.alpha_max_deg)")  # fmt: skip
    text = base.text.replace("[initial]", "[initial]\nflight_path_deg = [0, 12, 0, 0, 0]")
    exc = _file_error(text, ("sim.t_end=1", "sim.alpha_max_deg=10"))
    line = text.splitlines().index("flight_path_deg = [0, 12, 0, 0, 0]") + 1
    assert exc.key == ("initial", "flight_path_deg")
    assert str(exc) == f"initial.flight_path_deg: {api} (bad.toml, line {line})"


def test_a_plant_of_the_other_dimension_is_the_engines_check_from_python_and_from_a_file(
) -> None:  # fmt: skip
    base = load_scenario("paper-2d", ["sim.t_end=1"])
    api = _api_error(lambda: simulate(base.formation, base.maneuver, base.initial,
                                      plant="matrix", sim=base.sim))  # fmt: skip
    assert api.key == ("plant", "kind")
    exc = _file_error(MINIMAL + '[plant]\nkind = "matrix"\n')
    assert exc.key == ("plant", "kind") and str(exc) == f"{api} (bad.toml, line 6)"


@pytest.mark.parametrize("name", ["paper-2d", "paper-3d"])
def test_each_derived_default_is_one_function(name: str) -> None:
    """A scenario without plant.kind, sim.v_min or initial headings gets the answers of
    default_kind, effective_v_min and velocity_angles, as the Python API does."""
    base = load_scenario(name, ["sim.t_end=1"])
    d = base.formation.d
    text = base.text.replace('kind = "matrix"\n', "").replace('kind = "unicycle"\n', "")
    text = text.replace("headings_deg = [0.0, 0.0, 0.0]\n", "")  # paper-2d's
    assert "kind =" not in text.partition("[plant]")[2].partition("[")[0]
    velocity = "[12.0, 5.0, 3.0]" if d == 3 else "[12.0, 5.0]"  # headings off the axes
    scn = parse_scenario(text, overrides=("sim.t_end=1", f"maneuver.cruise_velocity={velocity}"))
    assert scn.plant == default_kind(d) == ("matrix" if d == 3 else "unicycle")
    assert scn.v_min == effective_v_min(scn.sim, default_kind(d))
    # the initial headings are the target's (velocity_angles), in the builder as in from_target
    f, man = scn.formation, scn.maneuver
    _, v0, _ = man.targets(f.nominal[f.followers], [0.0])
    beta, alpha = velocity_angles(v0[0])
    want = beta if d == 2 else np.stack([alpha, beta], -1)
    assert np.all(np.abs(want) > 0.1)
    np.testing.assert_array_equal(scn.initial.headings[0], want)
    np.testing.assert_array_equal(InitialConditions.from_target(f, man).headings[0], want)
    # the engine's default plant is the same function's answer
    ds = simulate(f, man, scn.initial, controller=scn.controller, sim=scn.sim.replace(t_end=0.05))
    assert ds.attrs["plant"] == default_kind(d)
