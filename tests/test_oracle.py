"""The controller ``oracle`` (the SLAFT laws on the true positions, no estimator): it is the
SLAFT closed loop with a perfect estimate, and every reader of a result copes with a result
that has no estimate (docs/clarifications.md, "The oracle controller")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from slaft.analysis import summarize
from slaft.analysis.summary import NO_ESTIMATOR
from slaft.cli import app
from slaft.control import CONTROLLERS, ControllerConfig
from slaft.errors import ScenarioError, SimulationError, SlaftError
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.scenario import load_scenario
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.results import open_result, save_result

runner = CliRunner()

#: Positions of the paper studies reach ~320 m: one ulp there is 5.7e-14 m.  The two loops
#: differ only by slaft's estimate error δ, which starts at 0 and is driven by round-off
#: alone (π_{g_ij}(p_i - p_j) = 0 to ε‖e_ij‖ with ideal bearings) through a contracting
#: closed loop, so their positions agree to a few ulp (measured: 1 ulp, 5.7e-14 m, over 20
#: s).  1e-9 m leaves four orders of magnitude for other CPUs and libms and is still six
#: orders below what any change of the law does (k_p 1 → 1.1 moves them by > 1e-3 m).
AGREE_ATOL = 1e-9


def _study(d: int) -> tuple:
    f = paper_2d_formation() if d == 2 else paper_3d_formation()
    m = paper_2d_maneuver() if d == 2 else paper_3d_maneuver()
    off = np.random.default_rng(1).normal(size=(f.n_f, d)) * 2.0
    # estimates start exact (p̂_i(0) = p_i(0)): the oracle's assumption
    ic = InitialConditions.from_target(f, m, position_offset=off)
    np.testing.assert_array_equal(ic.estimates, ic.positions)
    sim = SimConfig(t_end=20.0, dt=0.01 if d == 2 else 0.005, record_interval=0.1)
    return f, m, ic, sim


@pytest.mark.parametrize("d", [2, 3])
def test_oracle_is_slaft_with_a_perfect_estimate(d: int) -> None:
    """paper-2d / paper-3d (unicycle / matrix plant), ideal sensing, exact initial
    estimates: the oracle flies slaft's trajectories to round-off, and a different gain
    does not (the agreement is not vacuous)."""
    f, m, ic, sim = _study(d)
    ref = simulate(f, m, ic, controller=ControllerConfig(scheme="slaft"), sim=sim)
    ds = simulate(f, m, ic, controller=ControllerConfig(scheme="oracle"), sim=sim)
    assert ref.attrs["status"] == ds.attrs["status"] == "ok"
    assert float(ref["loc_error"].max()) < AGREE_ATOL  # slaft's estimate stays on the truth
    np.testing.assert_allclose(ds["position"].values, ref["position"].values, rtol=0,
                               atol=AGREE_ATOL)  # fmt: skip
    np.testing.assert_allclose(ds["speed"].values, ref["speed"].values, rtol=0,
                               atol=AGREE_ATOL)  # fmt: skip
    other = simulate(f, m, ic, controller=ControllerConfig(scheme="oracle", k_p=1.1), sim=sim)
    assert np.abs(other["position"].values - ds["position"].values).max() > 1e-3


def test_oracle_component() -> None:
    """No state, no k_δ, its own parameter class; its step check has no estimator mode."""
    C = CONTROLLERS["oracle"]
    assert C.STATE == () and set(C.INPUTS) == {"unicycle", "fixedwing", "acceleration"}
    cfg = ControllerConfig(scheme="oracle")
    assert "k_delta" not in type(cfg).model_fields
    assert C.Params is not CONTROLLERS["slaft"].Params
    assert "k_delta" not in C.params(cfg)._fields
    with pytest.raises(SimulationError, match=r"controller\.k_delta") as exc:
        ControllerConfig(scheme="oracle", k_delta=1.0)
    assert "\n" not in str(exc.value)
    assert C.initial_state(np.zeros((2, 5, 3))).shape == (2, 5, 0)
    f, m, _, _ = _study(3)
    pos = m.targets(f.nominal, [0.0])[0][0]
    mine = [w for w, _, _ in C.step_modes(cfg, f, pos, False)]
    slaft = [w for w, _, _ in CONTROLLERS["slaft"].step_modes(ControllerConfig(), f, pos, False)]
    assert slaft[0].startswith("k_δ") and mine == slaft[1:]  # slaft's without its k_δ mode


def test_step_check_is_the_controllers() -> None:
    """A k_δ too stiff for sim.dt stops slaft but not the oracle (which has no estimator);
    a k_p too stiff stops both."""
    f, m, ic, _ = _study(2)
    sim = SimConfig(t_end=0.05, dt=0.01)
    with pytest.raises(SimulationError, match="k_δ") as exc:
        simulate(f, m, ic, controller=ControllerConfig(k_delta=1e4), sim=sim)
    assert exc.value.key_str == "sim.dt"
    for scheme in ("slaft", "oracle"):
        with pytest.raises(SimulationError, match=r"k_p·λ_max\(Ω_ff\)"):
            simulate(f, m, ic, controller=ControllerConfig(scheme=scheme, k_p=1e4), sim=sim)


def test_oracle_paper_3d_result_and_summary(tmp_path: Path) -> None:
    """The bundled paper-3d with --set controller.scheme=oracle (its k_δ is left out):
    tracks; the result has no estimate, no localization error; the summary has every key
    of a slaft summary and says there is no estimator instead of inventing a time."""
    ds = load_scenario("paper-3d", ["controller.scheme=oracle"]).simulate()
    assert ds.attrs["status"] == "ok"
    assert "estimate" not in ds and "loc_error" not in ds
    assert json.loads(ds.attrs["controller"])["scheme"] == "oracle"
    s = summarize(ds)
    assert s["tracked"] is True and s["final_tracking_error"] < 1e-3
    assert s["localization_skipped"] == NO_ESTIMATOR
    for key in ("final_localization_error", "steady_localization_rms", "t_localized",
                "localized", "loc_threshold", "noise_floor", "measured_rate", "rate_bound",
                "rate_bound_ideal"):  # fmt: skip
        assert s[key] is None, key
    assert s["pe_alpha"] is not None  # the geometry's PE is still evaluated
    ref = summarize(load_scenario("paper-3d", ["sim.t_end=12"]).simulate())
    assert ref["localization_skipped"] is None
    assert set(ref) <= set(s)
    # NetCDF round trip: a result without an estimate is a result
    back = open_result(save_result(ds, tmp_path / "r.nc"))
    assert "loc_error" not in back and summarize(back)["localization_skipped"] == NO_ESTIMATOR
    bad = ds.copy()
    bad["estimate"] = ds["position"]  # an estimate without its error is not a result
    with pytest.raises(SlaftError, match="loc_error"):
        open_result(save_result(bad, tmp_path / "bad.nc"))


def _mcap_messages(data: bytes) -> tuple[list[bytes], list[dict]]:
    """The ``/scene`` messages (raw) and the ``/errors`` messages (JSON) of a recording."""
    import io

    from mcap.reader import make_reader

    scene, errors = [], []
    for _, channel, message in make_reader(io.BytesIO(data)).iter_messages():
        if channel.topic == "/scene":
            scene.append(message.data)
        elif channel.topic == "/errors":
            errors.append(json.loads(message.data))
    assert scene and errors
    return scene, errors


def test_oracle_readers_of_a_result(tmp_path: Path) -> None:
    """Figures, viewer, MCAP and CSV of a result without an estimate."""
    pytest.importorskip("matplotlib")
    from slaft.cli import write_trajectories_csv
    from slaft.viz import plot_compare, plot_errors

    ds = load_scenario("paper-3d", ["controller.scheme=oracle", "sim.t_end=12"]).simulate()
    fig = plot_errors(ds)
    assert len(fig.axes) == 1 and "no estimator" in fig.axes[0].get_title()
    ref = load_scenario("paper-3d", ["sim.t_end=12"]).simulate()
    assert len(plot_errors(ref).axes) == 2
    fig = plot_compare([ds, ref], ["oracle", "slaft"])
    assert len(fig.legends[0].get_texts()) == 2  # both runs, from the tracking panel
    write_trajectories_csv(ds, tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    assert "track_error" in header and "loc_error" not in header and "est_x" not in header
    from slaft.viz.animate import animation_frames
    from slaft.viz.export import mcap_bytes
    from slaft.viz.viewer import build_view

    ghosts = [tr for tr in build_view(ds, max_frames=5).data if "estimate" in (tr.name or "")]
    assert ghosts and all(tr.showlegend is False for tr in ghosts)
    for res, has in ((ds, False), (ref, True)):  # the scene's entity ids are plain bytes
        scene, errors = _mcap_messages(mcap_bytes(res))
        assert all((b"estimates" in m) is has for m in scene)
        assert all(("loc_error" in e) is has and "track_error" in e for e in errors)
    frames, n = animation_frames(ds, fps=1.0, speed=12.0, size=(160, 120), max_frames=4)
    assert n >= 1 and next(iter(frames)).shape == (120, 160, 3)


def test_cli_run_and_check_with_the_oracle(tmp_path: Path) -> None:
    """``slaft run paper-3d --set controller.scheme=oracle`` writes its files and says
    "localized: no estimator"; ``slaft check`` passes; a k_δ set for it is refused."""
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "paper-3d", "--set", "controller.scheme=oracle", "--set",
                              "sim.t_end=12", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "localized: no estimator" in res.stdout
    assert "final localization error" not in res.stdout
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["localization_skipped"] == NO_ESTIMATOR and summary["t_localized"] is None
    figures = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "errors.png" in figures and "trajectories.png" in figures
    res = runner.invoke(app, ["check", "paper-3d", "--set", "controller.scheme=oracle"])
    assert res.exit_code == 0, res.output
    assert "no estimator" in res.stdout
    res = runner.invoke(app, ["run", "paper-3d", "--set", "controller.scheme=oracle", "--set",
                              "controller.k_delta=1", "--out", str(tmp_path / "x")])  # fmt: skip
    assert res.exit_code == 2
    err = res.stderr.strip()
    assert "\n" not in err and err.startswith("error: controller.k_delta: unknown key")
    with pytest.raises(ScenarioError, match=r"controller\.k_delta"):
        load_scenario("paper-3d", ["controller.scheme=oracle", "controller.k_delta=1"])


def test_sweep_over_the_scheme(tmp_path: Path) -> None:
    """A sweep with ``controller.scheme`` as an axis: the oracle's grid point stores NaN
    localization values (and record) and its report has no localized share, not 0."""
    import xarray as xr

    spec = tmp_path / "s.toml"
    spec.write_text('name = "oracle-axis"\nscenario = "paper-3d"\nseeds = 1\n'
                    'set = ["sim.t_end=12"]\nrecord = "decimated"\nrecord_interval = 1.0\n\n'
                    '[[axes]]\nkey = "controller.scheme"\nvalues = ["slaft", "oracle"]\n',
                    encoding="utf-8")  # fmt: skip
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = json.loads((out / "report.json").read_text(encoding="utf-8"))["points"]
    by = {r["values"]["controller.scheme"]: r for r in rows}
    assert by["slaft"]["localized_fraction"] == 1.0 and by["oracle"]["localized_fraction"] is None
    assert by["oracle"]["successes"] == 1 and by["oracle"]["steady_tracking_rms_median"] > 0
    with xr.open_zarr(out / "results.zarr") as ds:
        o = ds.sel({"controller.scheme": "oracle"})
        assert np.isnan(o["loc_error"].values).all() and np.isnan(o["t_localized"]).all()
        assert np.isfinite(o["track_error"].values).any()
