"""The `slaft` command line, end to end (typer's CliRunner, in process)."""

from __future__ import annotations

import csv
import importlib
import json
import re
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from slaft import __version__
from slaft.cli import app
from slaft.errors import ScenarioError
from slaft.scenario import bundled_scenarios, load_scenario

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

SUMMARY_KEYS = {
    "status", "final_localization_error", "final_tracking_error", "max_tracking_error",
    "t_localized", "t_tracked", "min_neighbor_distance", "pe_alpha", "pe_window",
    "rate_bound", "measured_rate", "wall_time_s", "steps",
}  # fmt: skip

# t_end for the end-to-end runs: long enough for a PE window (10 s), short enough to be fast
SHORT = {"paper-2d": 20, "paper-2d-prism": 12, "paper-3d": 12, "paper-3d-perturbed": 12,
         "gap-2d": 12}  # fmt: skip


def viz_available() -> bool:
    try:
        return hasattr(importlib.import_module("slaft.viz"), "save_figures")
    except ImportError:
        return False


def invoke(*args: str, **kw: object):
    return runner.invoke(app, [str(a) for a in args], **kw)


# ----------------------------------------------------------------------------- run
# the fast tier runs one 2-D and one 3-D study end to end; the slow tier every bundled one
_FAST_RUNS = {"paper-2d", "paper-3d"}


@pytest.mark.parametrize(
    "name",
    [n if n in _FAST_RUNS else pytest.param(n, marks=pytest.mark.slow) for n in sorted(SHORT)],
)
def test_run_bundled(name: str, tmp_path: Path) -> None:
    out = tmp_path / name
    res = invoke("run", name, "--set", f"sim.t_end={SHORT[name]}", "--out", out)
    assert res.exit_code == 0, res.output
    assert "Traceback" not in res.output
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert SUMMARY_KEYS <= set(summary)
    assert summary["status"] == "ok" and summary["scenario"] == name
    assert summary["steps"] == round(SHORT[name] / load_scenario(name).sim.dt)
    assert summary["pe_alpha"] is not None
    assert f"slaft run {name}" in res.stdout and "final tracking error" in res.stdout
    # NetCDF round trip: the scenario text travels with the result
    with xr.open_dataset(out / "result.nc", engine="h5netcdf") as ds:
        assert {"position", "estimate", "target", "loc_error", "track_error"} <= set(ds)
        assert ds.attrs["scenario"] == bundled_scenarios()[name][0].read_text(encoding="utf-8")
        assert json.loads(ds.attrs["scenario_overrides"]) == [f"sim.t_end={SHORT[name]}"]
        assert float(ds.time[-1]) == pytest.approx(SHORT[name])
        n, T, d = ds.sizes["agent"], ds.sizes["time"], ds.sizes["axis"]
        final = float(ds.track_error.isel(time=-1).max())
        ref = ds.load()
    assert summary["final_tracking_error"] == pytest.approx(final, abs=1e-12)
    with open(out / "trajectories.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    axes = ["x", "y", "z"][:d]
    assert rows[0][: 4 + d] == ["time", "agent", "leader", "stage", *axes]
    assert {"loc_error", "track_error", *(f"est_{a}" for a in axes)} <= set(rows[0])
    assert len(rows) == 1 + n * T
    # inputs and stage in the CSV, in the NetCDF's units (angle columns say radians)
    col = {name: k for k, name in enumerate(rows[0])}
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(data[:, col["stage"]].reshape(T, n)[:, 0], ref.stage.values)
    angle = "bank" if d == 3 else "turn_rate"
    column = "bank_rad" if d == 3 else "turn_rate_rad_s"
    assert ref[angle].attrs["units"] == ("rad" if d == 3 else "rad/s")
    np.testing.assert_allclose(data[:, col[column]].reshape(T, n), ref[angle].values, rtol=1e-8,
                               atol=1e-12)  # fmt: skip
    if d == 3:
        assert "thrust" in col and "flight_path_angle_rad" in col
        lo, hi = np.rad2deg([ref.bank.values.min(), ref.bank.values.max()])
        assert summary["bank_range_deg"] == pytest.approx([lo, hi])
    else:
        assert "speed_command" in col and "heading_rad" in col
    assert summary["localized"] == (summary["final_localization_error"] < 1e-3)
    assert summary["tracked"] == (summary["final_tracking_error"] < 1e-2)
    figures = sorted((out / "figures").glob("*.png")) if (out / "figures").is_dir() else []
    if viz_available():
        assert figures and summary["figures"] and summary["figures_skipped"] is None
        assert all((out / f).is_file() for f in summary["figures"])
    else:
        assert not figures and "figures skipped" in res.output


def test_run_netcdf_round_trip_matches_the_simulation(tmp_path: Path) -> None:
    res = invoke("run", "paper-2d", "--set", "sim.t_end=3", "--out", tmp_path, "--quiet",
                 "--set", "outputs.figures=false")  # fmt: skip
    assert res.exit_code == 0, res.output
    assert res.output == ""  # --quiet, figures disabled: nothing to say
    ref = load_scenario("paper-2d", ["sim.t_end=3"]).simulate()
    with xr.open_dataset(tmp_path / "result.nc", engine="h5netcdf") as ds:
        assert set(ds.data_vars) == set(ref.data_vars)
        assert set(ds.coords) == set(ref.coords)
        for var in ref.data_vars:
            np.testing.assert_allclose(ds[var].values, ref[var].values, rtol=0, atol=0)
        assert {k for k in ref.attrs if k != "wall_time_s"} <= set(ds.attrs)
        assert ds.attrs["stresses"] == ref.attrs["stresses"]
    assert not (tmp_path / "figures").exists()


def test_run_default_out_and_event_exit_code(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    # squeezed to 30% width the closest neighbours are 4.8 m apart: a 6 m safety distance
    # ends the run with status collision -> exit 1
    res = invoke("run", "gap-2d", "--set", "sim.t_end=60", "--set", "sim.safety_distance=6",
                 "--set", "outputs.figures=false", "--set", "outputs.csv=false")  # fmt: skip
    assert res.exit_code == 1, res.output
    assert "collision" in res.output
    summary = json.loads((tmp_path / "runs" / "gap-2d" / "summary.json").read_text())
    assert summary["status"] == "collision"
    assert not (tmp_path / "runs" / "gap-2d" / "trajectories.csv").exists()


def test_run_progress_bar_on_a_terminal(tmp_path: Path) -> None:
    res = invoke("run", "paper-2d", "--set", "sim.t_end=2", "--set", "sim.chunk_steps=50",
                 "--set", "outputs.figures=false", "--out", tmp_path,
                 env={"FORCE_COLOR": "1", "TTY_COMPATIBLE": "1"})  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "simulating paper-2d" in res.stderr


# ----------------------------------------------------------------------------- bad input
BASE = """\
dim = 2
name = "base"
[formation]
nominal = [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [0.3, 0.2]]
leaders = [0, 1, 2]
edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4], [2, 4], [3, 4], [1, 3]]
stresses = "design"
"""
EDGES = "edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4], [2, 4], [3, 4], [1, 3]]"


def edit(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new)


def stage(body: str) -> str:
    return BASE + "[[maneuver.stages]]\n" + body


BAD = {
    "not_toml": ("dim = 2\n[formation\nnominal = 1\n", "not valid TOML", 2),
    "unknown_top_key": ("colour = 3\n" + BASE, "colour", 1),
    "unknown_key": (BASE + "[sim]\nt_edn = 3.0\n", "sim.t_edn", 9),
    "unknown_table": (BASE + "[simulation]\nt_end = 3.0\n", "simulation", 8),
    "wrong_type": (BASE + '[sim]\nt_end = "long"\n', "sim.t_end", 9),
    "wrong_type_bool": (BASE + "[controller]\nk_p = true\n", "controller.k_p", 9),
    "wrong_type_enum": (BASE + '[controller]\nscheme = "fast"\n', "controller.scheme", 9),
    "missing_formation": ("dim = 2\n[sim]\nt_end = 3.0\n", "formation", None),
    "missing_edges": (edit(EDGES + "\n", ""), "formation.edges", 3),
    "bad_dim": (edit("dim = 2", "dim = 4"), "dim", 1),
    "dim_mismatch": (edit("dim = 2", "dim = 3"), "formation.nominal", 4),
    "ragged_nominal": (edit("[0.3, 0.2]]", "[0.3, 0.2, 1.0]]"), "formation.nominal[4]", 4),
    "stress_count": (edit('stresses = "design"', "stresses = [1.0, 2.0]"),
                     "formation.stresses", 7),
    "index_out_of_range": (edit("[1, 3]]", "[1, 7]]"), "formation.edges[8]", 6),
    "negative_index": (edit("[1, 3]]", "[-1, 3]]"), "formation.edges[8]", 6),
    "float_index": (edit("[1, 3]]", "[1.5, 3]]"), "formation.edges[8]", 6),
    "duplicate_leader": (edit("leaders = [0, 1, 2]", "leaders = [0, 1, 1]"),
                         "formation.leaders[2]", 5),
    "leader_out_of_range": (edit("leaders = [0, 1, 2]", "leaders = [0, 1, 9]"),
                            "formation.leaders[2]", 5),
    "self_edge": (edit("[1, 3]]", "[3, 3]]"), "formation.edges[8]", 6),
    "repeated_edge": (edit("[1, 3]]", "[1, 3], [0, 3]]"), "formation.edges[9]", 6),
    "sensing_repeats_edge": (BASE.replace("stresses", "sensing_edges = [[1, 0]]\nstresses"),
                             "formation.sensing_edges[0]", 7),
    "nan": (edit("[0.3, 0.2]]", "[0.3, nan]]"), "formation.nominal[4][1]", 4),
    "inf": (BASE + "[sim]\nt_end = inf\n", "sim.t_end", 9),
    "inf_stress": (edit('stresses = "design"', "stresses = [1, 1, 1, 1, 1, 1, 1, 1, -inf]"),
                   "formation.stresses", 7),
    "coincident": (edit("[0.3, 0.2]]", "[2.0, 0.0]]"), "formation.nominal[4]", 4),
    "disconnected": (edit(EDGES, "edges = [[0, 1], [1, 2], [2, 3], [3, 0], [1, 3], [0, 2]]"),
                     "formation.edges", 6),
    "not_localizable": (edit(EDGES, "edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4]]"),
                        "formation.stresses", 7),
    "no_stress_of_rank": (edit(EDGES, EDGES.replace(", [1, 3]]", "]")), "formation.stresses", 7),
    "few_leaders": (edit("leaders = [0, 1, 2]", "leaders = [0, 1]"), "formation.leaders", 5),
    "leaders_collinear": (edit("[0.0, 2.0], [-2.0, 0.0]", "[0.0, 0.0], [-2.0, 0.0]"),
                          "formation.leaders", 5),
    "not_equilibrium": (edit('stresses = "design"', "stresses = [1, 1, 1, 1, 1, 1, 1, 1, 1]"),
                        "formation.stresses", 7),
    "violates_assumption1": (edit('stresses = "design"', "stresses = [0, 0, 0, 0, 0, 0, 0, 0, 0]"),
                             "formation.stresses", 7),
    "stall": (BASE + "[maneuver]\nA0 = 10.0\n[[maneuver.stages]]\nkind = \"scaling\"\n"
              "t0 = 10.0\nt1 = 20.0\nfactor = 0.5\n[sim]\nv_min = 14.0\n",
              "maneuver.stages[0]", 10),
    "stage_kind": (stage('kind = "spin"\nt0 = 1.0\nt1 = 2.0\n'), "maneuver.stages[0].kind", 9),
    "stage_missing_field": (stage('kind = "translation"\nt0 = 1.0\nt1 = 2.0\n'),
                            "maneuver.stages[0].offset", 8),
    "stage_window": (stage('kind = "rotation"\nt0 = 5.0\nt1 = 2.0\nangle_deg = 3.0\n'),
                     "maneuver.stages[0]", 8),
    "shear_singular": (stage('kind = "shear"\nt0 = 1.0\nt1 = 2.0\n'
                             "matrix = [[1.0, 0.0], [0.0, -1.0]]\n"), "maneuver.stages[0]", 8),
    "axis_in_2d": (stage('kind = "rotation"\nt0 = 1.0\nt1 = 2.0\nangle_deg = 3.0\n'
                         "axis = [0.0, 0.0, 1.0]\n"), "maneuver.stages[0].axis", 13),
    "offset_size": (stage('kind = "translation"\nt0 = 1.0\nt1 = 2.0\noffset = [1.0]\n'),
                    "maneuver.stages[0].offset", 12),
    "A0_shape": (BASE + "[maneuver]\nA0 = [[1.0, 0.0]]\n", "maneuver.A0", 9),
    "A0_singular": (BASE + "[maneuver]\nA0 = [[1.0, 1.0], [1.0, 1.0]]\n", "maneuver.A0", 9),
    "plant_for_3d": (BASE + '[plant]\nkind = "matrix"\n', "plant.kind", 9),
    "negative_mass": (BASE + "[plant]\nmass = -1.0\n", "plant.mass", 9),
    "kappa": (BASE + "[controller]\nkappa_scale = 1.5\n", "controller.kappa_scale", 9),
    "initial_rows": (BASE + "[initial]\npositions = [[0.0, 0.0]]\n", "initial.positions", 9),
    "initial_both": (BASE + "[initial]\npositions = [[0.0, 0.0], [1.0, 1.0]]\n"
                     "position_offsets = [[0.0, 0.0], [1.0, 1.0]]\n",
                     "initial.position_offsets", 10),
    "speeds_in_2d": (BASE + "[initial]\nspeeds = [1.0, 1.0]\n", "initial.speeds", 9),
    "dt_larger_than_t_end": (BASE + "[sim]\nt_end = 1.0\ndt = 2.0\n", "sim.dt", 10),
    "record_interval": (BASE + "[sim]\nrecord_interval = 0.001\n", "sim.record_interval", 9),
}  # fmt: skip


def assert_one_line_error(res, key: str, line: int | None) -> str:
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert res.stdout == ""
    err = res.stderr.rstrip("\n")
    assert "\n" not in err and err.startswith("error: "), err
    assert key in err, err
    if line is not None:
        assert re.search(rf"\bline {line}\b", err), err
    return err


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("command", ["run", "check"])
def test_bad_files_give_one_line_and_exit_2(case: str, command: str, tmp_path: Path) -> None:
    text, key, line = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    res = invoke(command, path, "--out", tmp_path / "out") if command == "run" else invoke(
        command, path)  # fmt: skip
    err = assert_one_line_error(res, key, line)
    assert "bad.toml" in err
    assert not (tmp_path / "out").exists()


def test_the_base_of_the_bad_files_is_good(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(BASE, encoding="utf-8")
    res = invoke("check", path, "--set", "sim.t_end=12")
    assert res.exit_code == 0, res.output


def test_unreadable_inputs(tmp_path: Path) -> None:
    binary = tmp_path / "image.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    err = assert_one_line_error(invoke("run", binary), "image.toml", None)
    assert "not a text file" in err
    err = assert_one_line_error(invoke("check", tmp_path / "missing.toml"), "missing.toml", None)
    assert "no such file" in err
    assert_one_line_error(invoke("check", "no-such-scenario"), "no-such-scenario", None)
    assert_one_line_error(invoke("check", tmp_path), "is a directory", None)
    err = assert_one_line_error(invoke("run", "paper-2d", "--set", "sim.t_end"), "--set", None)
    assert "KEY=VALUE" in err


def test_debug_shows_the_exception(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BAD["self_edge"][0], encoding="utf-8")
    res = invoke("--debug", "check", path)
    assert isinstance(res.exception, ScenarioError)
    assert "self edge" in str(res.exception)


# ----------------------------------------------------------------------------- check
def test_check_exit_codes_and_output(tmp_path: Path) -> None:
    res = invoke("check", "paper-3d")
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].startswith("slaft check paper-3d: 3-D, 9 agents (4 leaders), 24 edges")
    body = [x for x in lines if x[:4] in ("PASS", "FAIL", "WARN")]
    assert len(body) == 14 and all(x.startswith(("PASS", "WARN")) for x in body)
    assert any(x.startswith("WARN  proposition1") for x in body)  # advisory only
    assert lines[-1].startswith("ok: all 13 required checks pass")
    res = invoke("check", "paper-2d-prism")
    assert res.exit_code == 1, res.output
    fails = [x.split()[1] for x in res.stdout.splitlines() if x.startswith("FAIL")]
    assert fails == ["bearing.nominal", "bearing.target", "pe.target"]
    assert "failed: 3 of 13 required checks fail" in res.stdout
    path = tmp_path / "bad.toml"
    path.write_text(BAD["disconnected"][0], encoding="utf-8")
    assert invoke("check", path).exit_code == 2


def test_check_json() -> None:
    res = invoke("check", "paper-2d-prism", "--json")
    assert res.exit_code == 1
    data = json.loads(res.stdout)
    assert data["ok"] is False and data["scenario"] == "paper-2d-prism"
    names = [c["name"] for c in data["checks"]]
    assert {"assumption1.stress.psd", "bearing.nominal", "bearing.target", "pe.target",
            "maneuver.feasibility", "proposition1"} <= set(names)  # fmt: skip
    for c in data["checks"]:
        assert set(c) == {"name", "passed", "value", "detail", "advisory"}
        assert c["advisory"] == (c["name"] == "proposition1")
    pe = next(c for c in data["checks"] if c["name"] == "pe.target")
    assert pe["passed"] is False and abs(pe["value"]) < 1e-9
    res = invoke("check", "paper-3d", "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["ok"] is True


def test_check_target_spacing_against_the_safety_distance() -> None:
    # gap-2d squeezes neighbours 3 and 4 to 4.8 m: fine for 2 m, a collision for 5 m
    res = invoke("check", "gap-2d", "--json")
    spacing = next(c for c in json.loads(res.stdout)["checks"]
                   if c["name"] == "safety.target_spacing")  # fmt: skip
    assert res.exit_code == 0 and spacing["passed"] and spacing["advisory"] is False
    assert spacing["value"] == pytest.approx(4.8, abs=1e-6)
    res = invoke("check", "gap-2d", "--set", "sim.safety_distance=5")
    assert res.exit_code == 1
    fails = [x.split()[1] for x in res.stdout.splitlines() if x.startswith("FAIL")]
    assert fails == ["safety.target_spacing"]
    assert "neighbours 3 and 4 4.8 m apart" in " ".join(res.stdout.split())


# ----------------------------------------------------------------------------- design
def test_design_failure_proposes_edges_to_add(tmp_path: Path) -> None:
    # gap-2d without its last four edges has a 1-dimensional stress space and no PSD stress
    edges = "[[0,3],[0,4],[3,4],[1,3],[2,4],[1,5],[2,6],[5,6],[3,5],[4,6],[1,2]]"
    sets = ("--set", f"formation.edges={edges}", "--set", 'formation.stresses="design"')
    res = invoke("design", "gap-2d", *sets)
    assert res.exit_code == 2
    err = " ".join(res.stderr.split())
    assert "no positive semidefinite stress of rank n-d-1 = 4" in err
    assert "not above the required" in err and "tolerance" not in err
    m = re.search(r"edges = (\[\[.*\]\])$", err)
    assert m, err
    proposed = json.loads(m.group(1))
    assert proposed[:11] == json.loads(edges) and len(proposed) > 11
    # the proposed line works: the design succeeds with it
    res = invoke("design", "gap-2d", "--set", f"formation.edges={m.group(1)}", "--set",
                 'formation.stresses="design"', "--json")  # fmt: skip
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["edges"] == proposed


def test_check_and_run_give_the_remedy_of_a_failed_design(tmp_path: Path) -> None:
    edges = "[[0,3],[0,4],[3,4],[1,3],[2,4],[1,5],[2,6],[5,6],[3,5],[4,6],[1,2]]"
    sets = ("--set", f"formation.edges={edges}", "--set", 'formation.stresses="design"')
    remedy = invoke("design", "gap-2d", *sets).stderr
    for args in (("check", "gap-2d"), ("run", "gap-2d", "--out", str(tmp_path / "r"))):
        res = invoke(*args, *sets)
        assert res.exit_code == 2 and "Traceback" not in res.output
        err = " ".join(res.stderr.split())
        assert "the design succeeds after adding" in err and "in [formation]: edges = [[" in err
        assert err == " ".join(remedy.split())  # the same remedy as slaft design
        assert "(negative: every equilibrium stress" in err or "zero to solver" in err


def test_design_json_reproduces_the_printed_2d_spectra() -> None:
    res = invoke("design", "paper-2d", "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert {"edges", "stresses", "eig_omega", "eig_omega_ff"} <= set(data)
    assert len(data["edges"]) == len(data["stresses"]) == 9  # the stress edges only
    eig, eig_ff = np.array(data["eig_omega"]), np.array(data["eig_omega_ff"])
    scale = eig[-1]
    np.testing.assert_allclose(eig / scale, np.array([0, 0, 0, 0.788, 2.3641, 2.3641]) / 2.3641,
                               atol=5e-5)  # fmt: skip
    np.testing.assert_allclose(eig_ff / scale, np.array([0.0676, 0.3940, 2.2965]) / 2.3641,
                               atol=5e-5)  # fmt: skip
    w = np.array(data["stresses"])
    np.testing.assert_allclose(w / w[4], [2, 2, 2, 2, 1, 1, -1, -1, -1], atol=1e-6)
    assert data["stress_space_dim"] == 1


def test_design_with_the_papers_normalisation_and_write(tmp_path: Path) -> None:
    out = tmp_path / "designed.toml"
    res = invoke("design", "paper-2d", "--set", 'design.normalization="max_eig"',
                 "--set", "design.value=2.3641", "--write", out)  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "eig Ω    = 0, 0, 0, 0.788033, 2.3641, 2.3641" in res.stdout
    assert "eig Ω_ff = 0.0676026, 0.394017, 2.2965" in res.stdout
    scn = load_scenario(out)
    ref = load_scenario("paper-2d")
    np.testing.assert_allclose(scn.formation.stresses, ref.formation.stresses, rtol=1e-4)
    text = out.read_text(encoding="utf-8")
    assert "# designed by `slaft design`" in text and text.count("stresses = [") == 1
    assert invoke("design", "paper-2d", "--write", out).exit_code == 2  # exists
    assert invoke("design", "paper-2d", "--write", out, "--force").exit_code == 0
    # a scenario that asks for "design" and has no stresses line gets one
    base = tmp_path / "base.toml"
    base.write_text(BASE.replace('stresses = "design"\n', ""), encoding="utf-8")
    filled = tmp_path / "filled.toml"
    assert invoke("design", base, "--write", filled, "--json").exit_code == 0
    assert isinstance(load_scenario(filled).config.formation.stresses, list)


# ----------------------------------------------------------------------------- verdicts
def test_verdicts_strict_and_record_precision(tmp_path: Path) -> None:
    # paper-2d-prism ends ok but cannot localize (its L_Bff is singular): 2.8 m at the end
    res = invoke("run", "paper-2d-prism", "--set", "sim.t_end=12", "--out", tmp_path / "a",
                 "--set", "outputs.figures=false")  # fmt: skip
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "a" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "ok" and summary["localized"] is False
    assert summary["tracked"] is False
    flat = " ".join(res.stdout.split())
    assert "localized: NO (" in flat
    assert "not localized: final localization error" in flat
    res = invoke("run", "paper-2d-prism", "--set", "sim.t_end=12", "--out", tmp_path / "b",
                 "--set", "outputs.figures=false", "--strict", "--quiet")  # fmt: skip
    assert res.exit_code == 1
    # a run that localizes: yes, and t_localized at the record's precision (0.1 s: 1 decimal)
    res = invoke("run", "paper-3d", "--set", "sim.t_end=30", "--out", tmp_path / "c",
                 "--set", "outputs.figures=false", "--strict")  # fmt: skip
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "c" / "summary.json").read_text(encoding="utf-8"))
    assert summary["localized"] is True
    t_loc = summary["t_localized"]
    row = next(x for x in res.stdout.splitlines() if "localized (error < loc_threshold)" in x)
    assert f" {t_loc:.1f} " in row


def test_compare_two_runs(tmp_path: Path) -> None:
    for name, sets in (("a", ()), ("b", ("--set", "controller.scheme=perturbed"))):
        res = invoke("run", "paper-3d", "--set", "sim.t_end=12", "--out", tmp_path / name,
                     "--quiet", "--set", "outputs.figures=false", *sets)  # fmt: skip
        assert res.exit_code == 0, res.output
    res = invoke("compare", tmp_path / "a", tmp_path / "b")
    assert res.exit_code == 0, res.output
    out = res.stdout
    assert f"run 1 = {tmp_path / 'a'}" in " ".join(out.split())
    scheme = next(x for x in out.splitlines() if x.startswith("│ scheme"))
    assert [c.strip() for c in scheme.split("│")[2:4]] == ["slaft", "perturbed"]
    for key in ("final localization error", "localized", "min neighbour distance"):
        assert key in out
    png = tmp_path / "a" / "compare.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert invoke("compare", tmp_path / "a").exit_code == 2


# ----------------------------------------------------------------------------- plot
@pytest.mark.slow
def test_plot_pdf_and_run_dir_only(tmp_path: Path) -> None:
    res = invoke("run", "gap-2d", "--set", "sim.t_end=2", "--out", tmp_path, "--quiet",
                 "--set", "outputs.figures=false")  # fmt: skip
    assert res.exit_code == 0, res.output
    before = {p for p in tmp_path.parent.iterdir()}
    res = invoke("plot", tmp_path, "--format", "pdf")
    assert res.exit_code == 0, res.output
    pdfs = sorted((tmp_path / "figures").glob("*.pdf"))
    assert [p.stem for p in pdfs] == ["eigenvalues", "errors", "inputs", "topology",
                                      "trajectories"]  # fmt: skip
    assert all(p.read_bytes()[:4] == b"%PDF" for p in pdfs)
    assert len(list((tmp_path / "figures").glob("*.png"))) == 5  # PNG always
    assert {p for p in tmp_path.parent.iterdir()} == before  # nothing outside the run dir
    assert invoke("plot", tmp_path, "--format", "bmp").exit_code == 2


def test_plot_redraws_the_figures(tmp_path: Path) -> None:
    res = invoke("run", "paper-3d", "--set", "sim.t_end=2", "--out", tmp_path, "--quiet",
                 "--set", "outputs.figures=false")  # fmt: skip
    assert res.exit_code == 0, res.output
    res = invoke("plot", tmp_path)
    if viz_available():
        assert res.exit_code == 0, res.output
        pngs = sorted((tmp_path / "figures").glob("*.png"))
        assert pngs and [str(p) for p in pngs] == sorted(res.stdout.split())
    else:
        assert_one_line_error(res, "figures", None)
    assert_one_line_error(invoke("plot", tmp_path / "nothing"), "result.nc", None)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "result.nc").write_text("not netcdf")
    assert_one_line_error(invoke("plot", broken), "cannot read the result", None)


@pytest.mark.slow
def test_run_and_plot_write_the_availability_figure_with_sampled_sensing(tmp_path: Path) -> None:
    out = tmp_path / "r"
    res = invoke("run", "paper-3d-realistic", "--set", "sim.t_end=3", "--set",
                 "sim.record_eigenvalues=false", "--out", out, "--quiet")  # fmt: skip
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["figures"] == [f"figures/{x}.png" for x in
                                  ("topology", "trajectories", "errors", "inputs",
                                   "availability")]  # fmt: skip
    assert (out / "figures" / "availability.png").read_bytes()[:4] == b"\x89PNG"
    assert "figures/availability.png" in summary["files"]
    res = invoke("plot", out, "--format", "svg")
    assert res.exit_code == 0, res.output
    assert str(out / "figures" / "availability.svg") in res.stdout.split()
    assert (out / "figures" / "availability.svg").read_bytes()[:5] == b"<?xml"


def test_without_viz_figures_are_skipped_not_fatal(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "slaft.viz", None)  # import slaft.viz -> ImportError
    res = invoke("run", "paper-2d", "--set", "sim.t_end=1", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert "figures skipped: slaft.viz.save_figures is not available" in res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["figures"] == [] and "not available" in summary["figures_skipped"]
    err = assert_one_line_error(invoke("plot", tmp_path), "cannot draw the figures", None)
    assert "not available" in err


# ----------------------------------------------------------------------------- list, init
def test_list() -> None:
    res = invoke("list")
    assert res.exit_code == 0
    lines = res.stdout.splitlines()
    bundled = bundled_scenarios()
    assert len(lines) == len(bundled) >= 5
    for line, (name, (_, desc)) in zip(lines, bundled.items(), strict=True):
        assert line.split()[0] == name and line.endswith(desc)


def test_init(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    res = invoke("init", "paper-3d")
    assert res.exit_code == 0, res.output
    copy = tmp_path / "paper-3d.toml"
    assert copy.read_bytes() == bundled_scenarios()["paper-3d"][0].read_bytes()
    assert_one_line_error(invoke("init", "paper-3d"), "exists", None)
    assert invoke("init", "paper-3d", "--force").exit_code == 0
    (tmp_path / "sub").mkdir()
    assert invoke("init", "gap-2d", "sub").exit_code == 0
    assert (tmp_path / "sub" / "gap-2d.toml").is_file()
    assert invoke("init", "paper-2d", "mine.toml").exit_code == 0
    mine = load_scenario("mine.toml")
    assert mine.name == "mine"  # its own runs/mine
    ref = bundled_scenarios()["paper-2d"][0].read_text(encoding="utf-8")
    assert mine.text == ref.replace('name = "paper-2d"', 'name = "mine"')
    assert_one_line_error(invoke("init", "nope"), "not a bundled scenario", None)


def test_python_dash_m_slaft_is_the_slaft_program() -> None:
    import subprocess

    res = subprocess.run([sys.executable, "-m", "slaft", "--version"], capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    assert (res.returncode, res.stdout.strip(), res.stderr) == (0, f"slaft {__version__}", "")
    # a bad command line: one line naming what is wrong and where the help is, exit 2
    for args, what, where in (
        (["nope"], "No such command 'nope'", "slaft --help"),
        (["run"], "Missing argument 'SCENARIO'", "slaft run --help"),
        (["check", "paper-2d", "--nope"], "No such option: --nope", "slaft check --help"),
    ):
        res = subprocess.run([sys.executable, "-m", "slaft", *args], capture_output=True,
                             text=True, timeout=120)  # fmt: skip
        assert res.returncode == 2 and res.stdout == "", args
        lines = res.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {what}"), res.stderr
        assert lines[0].endswith(f"(see {where})"), res.stderr


def test_the_program_tunes_the_collector_and_main_in_process_does_not() -> None:
    """``slaft`` (:func:`slaft.cli.entry`) collects the young generation less often and
    freezes what it made before the interpreter exits; :func:`slaft.cli.main` called in a
    process of its own caller's leaves the collector alone."""
    import gc
    import subprocess

    from slaft.cli import _GC_THRESHOLDS, main

    probe = (
        "import atexit, gc, sys\n"
        "atexit.register(lambda: print(gc.get_threshold(), gc.get_freeze_count() > 0))\n"
        "from slaft.cli import entry\n"
        "sys.argv = ['slaft', 'list']\n"
        "entry()\n"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == f"{_GC_THRESHOLDS} True"
    before = gc.get_threshold(), gc.get_freeze_count()
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with pytest.raises(SystemExit) as exc:
            main(["list"])
    finally:  # main ignores both signals once its outcome is decided
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    assert exc.value.code == 0
    assert (gc.get_threshold(), gc.get_freeze_count()) == before
    assert _GC_THRESHOLDS[0] > before[0][0]


def test_version_help_and_schema() -> None:
    res = invoke("--version")
    assert res.exit_code == 0 and res.stdout.strip() == f"slaft {__version__}"
    res = invoke("--help")
    assert res.exit_code == 0
    for cmd in ("run", "check", "design", "plot", "list", "init"):
        assert cmd in res.stdout
    res = invoke("schema")
    assert res.exit_code == 0
    on_disk = json.loads((ROOT / "docs" / "scenario-schema.json").read_text(encoding="utf-8"))
    assert json.loads(res.stdout) == on_disk
