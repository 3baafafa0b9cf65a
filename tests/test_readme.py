"""The README's two commands are exactly what CI runs."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"```bash\n(.+?)\n```", text, flags=re.S)[:2]


def test_ci_runs_the_readme_install_then_test_command() -> None:
    install, test = readme_commands()
    assert "pip install" in install and "pytest" in test
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert install in ci and test in ci
    assert ci.index(install) < ci.index(test)


def readme_block(lang: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(rf"```{lang}\n(.+?)\n```", text, flags=re.S)
    assert blocks, f"no {lang} block in the README"
    return blocks[0]


def test_readme_scenario_example_is_valid(tmp_path) -> None:
    from slaft.scenario import load_scenario

    path = tmp_path / "my.toml"
    path.write_text(readme_block("toml"), encoding="utf-8")
    sc = load_scenario(path, ["sim.t_end=45"])
    assert sc.formation.n == 7 and sc.maneuver.stage_names == ("cruise", "rotation")
    assert sc.check().ok
    ds = sc.simulate()
    assert ds.attrs["status"] == "ok"


def test_readme_python_example_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code = readme_block("python")
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["ds"].attrs["status"] == "ok"
    assert (tmp_path / "run.nc").exists()
