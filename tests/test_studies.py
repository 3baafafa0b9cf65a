"""The bundled paper studies, full length, end to end through the command line.

Marked slow (they simulate 170 s each, figures included); CI runs them too.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from slaft.cli import app

runner = CliRunner()


def run(name: str, out: Path) -> dict:
    res = runner.invoke(app, ["run", name, "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (out / "figures").glob("*.png"))
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))


@pytest.mark.slow
def test_paper_3d_study(tmp_path: Path) -> None:
    s = run("paper-3d", tmp_path)
    assert s["status"] == "ok" and s["steps"] == 34000
    assert s["final_localization_error"] < 1e-6 and s["final_tracking_error"] < 1e-6
    assert s["pe_holds"] and s["rate_bound"] > 0 and s["measured_rate"] > s["rate_bound"]
    lo, hi = s["speed_range"]
    assert 10 < lo < hi < 20  # the fixed-wing never comes near a stall


@pytest.mark.slow
def test_paper_3d_perturbed_study(tmp_path: Path) -> None:
    s = run("paper-3d-perturbed", tmp_path)
    assert s["status"] == "ok"
    assert s["final_localization_error"] < 1e-6 and s["final_tracking_error"] < 1e-6


@pytest.mark.slow
def test_paper_2d_study(tmp_path: Path) -> None:
    s = run("paper-2d", tmp_path)
    assert s["status"] == "ok" and s["steps"] == 17000
    assert s["final_localization_error"] < 1e-6 and s["final_tracking_error"] < 1e-3
    assert s["pe_holds"] and not s["negative_speed_command"]


@pytest.mark.slow
def test_paper_2d_prism_study_does_not_localize(tmp_path: Path) -> None:
    s = run("paper-2d-prism", tmp_path)
    assert s["status"] == "ok"  # it flies, but it never localizes: PE fails
    assert s["pe_holds"] is False and s["rate_bound"] == 0.0
    assert s["final_localization_error"] > 1e-2 and s["t_localized"] is None
