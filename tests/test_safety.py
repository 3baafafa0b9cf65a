"""Safe outputs and resource guards (docs/cli.md: run directory, atomicity, locking, cost guards).

A hostile or unlucky user: names that point elsewhere, symbolic links, read-only and full
disks, runs killed while they write, two runs into one folder, runs that would never end or
never fit in memory, and the Python API called with wrong types.  Every case ends with the
documented exit code and one line; after every interruption the run directory holds either
the previous complete run or the new complete run (:func:`assert_complete_run`).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from slaft import cli
from slaft.analysis import summarize
from slaft.control import ControllerConfig
from slaft.errors import OutputError, ResourceError, SimulationError, SlaftError
from slaft.formation import paper_2d_formation
from slaft.maneuver.plan import paper_2d_maneuver
from slaft.rundir import RunDirectory, SignalHold
from slaft.scenario import bundled_scenarios, load_scenario
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim.cost import DEFAULT_LIMITS, check_cost, estimate_cost

runner = CliRunner()

BASE = """\
dim = 2
name = "base"
[formation]
nominal = [[2.0, 0.0], [0.0, 2.0], [-2.0, 0.0], [0.0, -2.0], [0.3, 0.2]]
leaders = [0, 1, 2]
edges = [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4], [2, 4], [3, 4], [1, 3]]
stresses = "design"
[sim]
t_end = 2.0
[outputs]
figures = false
"""


def invoke(*args: object, **kw: object):
    return runner.invoke(cli.app, [str(a) for a in args], **kw)


def one_line_error(res, code: int, *needles: str) -> str:
    """The result exited with ``code`` and said one line ``error: ...`` holding ``needles``."""
    assert res.exit_code == code, res.output
    assert "Traceback" not in res.output
    err = res.stderr.rstrip("\n")
    assert "\n" not in err and err.startswith("error: "), err
    for needle in needles:
        assert needle in err, err
    return err


def write_base(folder: Path, text: str = BASE, name: str = "base.toml") -> Path:
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_complete_run(folder: Path) -> dict:
    """``folder`` holds one complete run: every file opens and belongs to the summary's run."""
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    run_id = summary["run_id"]
    assert len(run_id) == 32
    with xr.open_dataset(folder / "result.nc", engine="h5netcdf") as ds:
        ds.load()
        assert ds.attrs["run_id"] == run_id
        assert ds.attrs["status"] == summary["status"]
        assert ds.attrs["steps"] == summary["steps"]
        assert np.isfinite(ds["position"].values).all()
        final = float(ds["track_error"].isel(time=-1).values[ds["is_leader"].values == 0].max())
        rows = 1 + ds.sizes["time"] * ds.sizes["agent"]
    assert summary["final_tracking_error"] == pytest.approx(final, rel=1e-12, abs=1e-300)
    on_disk = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
    assert on_disk == set(summary["files"]) | {"summary.json"}
    for rel, meta in summary["files"].items():
        assert (folder / rel).stat().st_size == meta["bytes"]
        assert sha256(folder / rel) == meta["sha256"], rel
    if "trajectories.csv" in summary["files"]:
        lines = (folder / "trajectories.csv").read_text(encoding="utf-8").splitlines()
        assert len(lines) == rows and lines[0].startswith("time,agent,leader,")
    return summary


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if ".tmp-" in p.name)


# ----------------------------------------------------------------------------- names
@pytest.mark.parametrize(
    "name", ["/tmp/x", "../../x", "..", ".", "a/b/c", ".hidden", "a\\u0000b", "", "a b", "é"]
)
def test_hostile_names_are_refused(name: str, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_base(tmp_path, BASE.replace('name = "base"', f'name = "{name}"'))
    before = sorted(os.listdir(tmp_path))
    res = invoke("run", "base.toml")
    one_line_error(res, 2, "name", "plain run name")
    assert sorted(os.listdir(tmp_path)) == before  # nothing written anywhere


def test_a_file_name_that_is_no_run_name_needs_out(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    write_base(tmp_path, BASE.replace('name = "base"\n', ""), "we ird.toml")
    one_line_error(invoke("run", "we ird.toml"), 2, "the run name", "plain run name")
    assert not (tmp_path / "runs").exists()
    res = invoke("run", "we ird.toml", "--out", tmp_path / "ok", "-q")
    assert res.exit_code == 0, res.output
    assert_complete_run(tmp_path / "ok")


def test_init_refuses_names_slaft_cannot_read_back(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for dest in ("back\\slash.toml", 'we"ird.toml', ".hidden.toml"):
        one_line_error(invoke("init", "paper-2d", dest), 2, "not a plain run name")
    assert os.listdir(tmp_path) == []
    assert invoke("init", "paper-2d", "fine_name-1.toml").exit_code == 0
    assert load_scenario("fine_name-1.toml").name == "fine_name-1"


# ----------------------------------------------------------------------------- symlinks
def test_symlinked_out_is_refused(tmp_path: Path) -> None:
    write_base(tmp_path)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("precious")
    link = tmp_path / "link"
    link.symlink_to(victim)
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", link), 2, "symbolic link")
    assert os.listdir(victim) == ["keep.txt"]


def test_symlink_inside_the_run_directory_is_refused(tmp_path: Path) -> None:
    write_base(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", tmp_path / "base.toml", "--out", out, "-q").exit_code == 0
    target = tmp_path / "elsewhere.nc"
    target.write_text("not yours")
    (out / "result.nc").unlink()
    (out / "result.nc").symlink_to(target)
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", out), 2, "symbolic link",
                   "result.nc")  # fmt: skip
    assert target.read_text() == "not yours"


def test_a_folder_that_is_not_a_run_is_never_replaced(tmp_path: Path) -> None:
    write_base(tmp_path)
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", home), 2,
                   "not a slaft run directory", "thesis.tex")  # fmt: skip
    assert os.listdir(home) == ["thesis.tex"]
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", fifo), 2, "not a directory")


def test_single_file_writers_refuse_links_and_existing_files(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    dangling = tmp_path / "mine.toml"
    dangling.symlink_to(tmp_path / "nowhere.toml")
    one_line_error(invoke("init", "paper-2d", "mine.toml"), 2, "symbolic link")
    one_line_error(invoke("init", "paper-2d", "mine.toml", "--force"), 2, "symbolic link")
    assert not (tmp_path / "nowhere.toml").exists()
    write_base(tmp_path)
    one_line_error(invoke("design", "base.toml", "--write", "mine.toml", "--force"), 2,
                   "symbolic link")  # fmt: skip
    assert not (tmp_path / "nowhere.toml").exists()
    schema = tmp_path / "schema.json"
    schema.write_text("old")
    one_line_error(invoke("schema", "--out", schema), 2, "exists", "--force")
    assert schema.read_text() == "old"
    assert invoke("schema", "--out", schema, "--force").exit_code == 0
    assert json.loads(schema.read_text())["title"] == "slaft scenario"
    assert leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- atomic runs
def test_a_rerun_replaces_the_previous_run_as_a_whole(tmp_path: Path) -> None:
    write_base(tmp_path)
    out = tmp_path / "out"
    res = invoke("run", tmp_path / "base.toml", "--out", out)
    assert res.exit_code == 0 and "wrote" in res.stdout and "replaced" not in res.stdout
    first = assert_complete_run(out)
    assert "trajectories.csv" in first["files"]
    res = invoke("run", tmp_path / "base.toml", "--out", out, "--set", "outputs.csv=false")
    assert res.exit_code == 0 and "replaced previous run" in res.stdout
    second = assert_complete_run(out)
    assert second["run_id"] != first["run_id"]
    assert not (out / "trajectories.csv").exists()  # nothing of the first run survives
    assert leftovers(tmp_path) == []


def test_unwritable_output_fails_before_simulating(tmp_path: Path, monkeypatch) -> None:
    write_base(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:  # root ignores permission bits: a read-only file system instead
        rc = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)],
                            capture_output=True).returncode  # fmt: skip
        if rc != 0:
            pytest.skip("running as root without permission to mount a read-only tmpfs")
    else:
        ro.chmod(0o555)
    called = []
    monkeypatch.setattr(cli, "_simulate", lambda *a: called.append(1))
    try:
        res = invoke("run", tmp_path / "base.toml", "--out", ro / "run")
        one_line_error(res, 2, "cannot write into", str(ro))
        assert not called  # refused before the simulation
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(ro)], check=True)
        else:
            ro.chmod(0o755)


def _fail_with_enospc(*args: object) -> int:
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_keeps_the_previous_run(tmp_path: Path, monkeypatch) -> None:
    write_base(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", tmp_path / "base.toml", "--out", out, "-q").exit_code == 0
    first = assert_complete_run(out)
    # a full disk while result.nc is written (os.write fails with ENOSPC) ...
    monkeypatch.setattr("slaft.rundir.os.write", _fail_with_enospc)
    res = invoke("run", tmp_path / "base.toml", "--out", out, "-q")
    one_line_error(res, 2, "no space left")
    monkeypatch.undo()
    assert assert_complete_run(out)["run_id"] == first["run_id"]
    assert leftovers(tmp_path) == []
    # ... and while the CSV is written (numpy's own file writes)
    monkeypatch.setattr(cli, "write_trajectories_csv", lambda ds, path: _fail_with_enospc())
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", out, "-q"), 2, "no space left")
    assert assert_complete_run(out)["run_id"] == first["run_id"]
    assert leftovers(tmp_path) == []


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs needs root")
def test_disk_full_on_a_small_tmpfs(tmp_path: Path, monkeypatch) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    rc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                        capture_output=True).returncode  # fmt: skip
    if rc != 0:
        pytest.skip("mount -t tmpfs is not permitted here")
    try:
        write_base(tmp_path)
        out = disk / "run"
        assert invoke("run", tmp_path / "base.toml", "--out", out, "-q").exit_code == 0
        first = assert_complete_run(out)
        # without the free-space check the real files hit ENOSPC (no crash, one line)
        with monkeypatch.context() as m:
            m.setattr(RunDirectory, "check_space", lambda self, nbytes: None)
            res = invoke("run", tmp_path / "base.toml", "--out", out, "-q",
                         "--set", "sim.t_end=40")  # fmt: skip
        one_line_error(res, 2, "cannot write the results into", "no space left on the device")
        assert assert_complete_run(out)["run_id"] == first["run_id"]
        assert leftovers(disk) == []
        # a run far too large is refused before it starts
        res = invoke("run", tmp_path / "base.toml", "--out", out, "-q",
                     "--set", "sim.t_end=2000")  # fmt: skip
        one_line_error(res, 2, "not enough free space")
        assert assert_complete_run(out)["run_id"] == first["run_id"]
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_a_second_run_into_a_locked_directory_fails_at_once(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with RunDirectory(out):
        with pytest.raises(OutputError, match="another slaft run is writing into it"):
            RunDirectory(out).open()
        write_base(tmp_path)
        t0 = time.monotonic()
        res = invoke("run", tmp_path / "base.toml", "--out", out)
        one_line_error(res, 2, "another slaft run is writing into it")
        assert time.monotonic() - t0 < 5
    with RunDirectory(out) as rd:  # the lock is released
        assert rd.tmp.is_dir()
    assert leftovers(tmp_path) == []


def _slaft(*args: str, cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.Popen([sys.executable, "-m", "slaft.cli", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


@pytest.mark.slow
def test_concurrent_runs_into_one_directory(tmp_path: Path) -> None:
    write_base(tmp_path)
    out = tmp_path / "out"
    # A: 6·10^5 steps (seconds of compiled loop), long enough for B to start meanwhile
    a = _slaft("run", "base.toml", "--out", str(out), "-q", "--set", "sim.t_end=600",
               "--set", "sim.dt=0.001", "--set", "sim.record_interval=1", cwd=tmp_path)  # fmt: skip
    deadline = time.monotonic() + 120
    while not leftovers(tmp_path) and a.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # until A holds the lock and writes into its temporary folder
    assert a.poll() is None, a.communicate()
    b = _slaft("run", "base.toml", "--out", str(out), "-q", cwd=tmp_path)
    _, err_b = b.communicate(timeout=120)
    assert b.returncode == 2, err_b
    assert err_b.count("\n") == 1 and "another slaft run is writing into it" in err_b
    assert a.wait(timeout=300) == 0, a.communicate()
    summary = assert_complete_run(out)
    assert summary["steps"] == 600_000
    assert leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- interruptions
class _SignalsInDel:
    def __init__(self, sig: int) -> None:
        self.sig = sig

    def __del__(self) -> None:
        os.kill(os.getpid(), self.sig)
        time.sleep(0.05)  # the handler raises here, and Python drops the exception


def test_a_signal_python_drops_is_still_reported(tmp_path: Path, monkeypatch) -> None:
    """A signal whose exception Python drops (raised in ``__del__`` or a weakref callback):
    the run goes on, then ends with the one line and 130, no traceback."""
    write_base(tmp_path)
    out = tmp_path / "out"
    real = cli._write_outputs

    def signalled(*a: object) -> object:
        _SignalsInDel(signal.SIGINT)  # dropped at once: __del__ runs
        return real(*a)

    monkeypatch.setattr(cli, "_write_outputs", signalled)
    hook = sys.unraisablehook
    res = invoke("run", tmp_path / "base.toml", "--out", out, "-q")
    one_line_error(res, 130, "interrupted after the run completed", str(out))
    assert_complete_run(out)
    assert sys.unraisablehook is hook


_HALF_BUILT = """
import os, signal, sys, time
from slaft import cli


class HalfBuilt:  # a finalizer that fails when __init__ was cut short
    def __init__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.5)  # the handler raises here, out of __init__
        self._closed = False

    def __del__(self):
        if not self._closed:
            pass


real = cli._write_outputs


def signalled(*a):
    HalfBuilt()
    return real(*a)


cli._write_outputs = signalled
cli.main(sys.argv[1:])
"""


def test_a_finalizer_failing_after_the_signal_prints_nothing(tmp_path: Path) -> None:
    """Interrupted while an object is built: its failing ``__del__`` adds no traceback to the
    one line (the signal corpus found h5netcdf's ``File.__del__``), in the ``slaft`` program
    whose handlers and unraisable hook are its own."""
    write_base(tmp_path)
    p = subprocess.run(
        [sys.executable, "-c", _HALF_BUILT, "run", str(tmp_path / "base.toml"), "--out",
         str(tmp_path / "out"), "-q"], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 143, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("error: terminated"), p.stderr


def test_a_signal_during_the_hold_is_delivered_after_it() -> None:
    """The hold is a Python-level handler: a signal that another thread takes still waits."""
    done = []
    with pytest.raises(KeyboardInterrupt):
        with SignalHold():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler has run: it only recorded the signal
            done.append(1)
    assert done == [1]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_signal_that_python_wraps_is_still_the_signal(tmp_path: Path, monkeypatch) -> None:
    """SIGINT while Python creates a class (a descriptor's ``__set_name__``, as in a lazy
    import) reaches the command as a RuntimeError caused by it: still exit 130, one line."""
    write_base(tmp_path)
    real = cli._write_outputs

    class Descriptor:
        def __set_name__(self, owner: type, name: str) -> None:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler raises here

    def signalled(*a: object) -> object:
        type("Made", (), {"field": Descriptor()})
        return real(*a)

    monkeypatch.setattr(cli, "_write_outputs", signalled)
    res = invoke("run", tmp_path / "base.toml", "--out", tmp_path / "out", "-q")
    err = one_line_error(res, 130, "interrupted")
    assert "internal error" not in err


@pytest.mark.parametrize(
    ("where", "sig", "code", "late"),
    [("_write_outputs", signal.SIGINT, 130, False),
     *(pytest.param(*case, marks=pytest.mark.slow) for case in (
         ("commit", signal.SIGINT, 130, True), ("commit", signal.SIGTERM, 143, True),
         ("_write_outputs", signal.SIGTERM, 143, False)))],
)  # fmt: skip
def test_a_signal_before_or_during_the_swap(where: str, sig: int, code: int, late: bool,
                                            tmp_path: Path, monkeypatch) -> None:  # fmt: skip
    """Before the swap: the previous run is kept; from the swap on: the new run is kept and
    the one line says so; both exit 130 / 143."""
    write_base(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", tmp_path / "base.toml", "--out", out, "-q").exit_code == 0
    previous = assert_complete_run(out)["run_id"]
    owner = RunDirectory if where == "commit" else cli
    real = getattr(owner, where)

    def signalled(*a: object) -> object:
        os.kill(os.getpid(), sig)
        time.sleep(0.05)
        return real(*a)

    monkeypatch.setattr(owner, where, signalled)
    res = invoke("run", tmp_path / "base.toml", "--out", out, "-q")
    word = "interrupted" if sig == signal.SIGINT else "terminated (SIGTERM)"
    err = one_line_error(res, code, word)
    assert ("after the run completed" in err) == late, err
    assert (assert_complete_run(out)["run_id"] != previous) == late
    assert leftovers(tmp_path) == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.slow
def test_interrupted_writes_leave_a_complete_run(tmp_path: Path) -> None:
    """≥ 20 runs killed by SIGINT, SIGTERM or SIGKILL at random moments (seeded)."""
    write_base(tmp_path)
    out = tmp_path / "out"
    args = ("run", "base.toml", "--out", str(out), "-q", "--set", "sim.t_end=60",
            "--set", "sim.record_interval=0.01")  # fmt: skip

    def start() -> tuple[subprocess.Popen, float]:
        """Start a run; return it once it holds the lock and has its temporary folder."""
        before = set(leftovers(tmp_path))
        p = _slaft(*args, cwd=tmp_path)
        deadline = time.monotonic() + 120
        while set(leftovers(tmp_path)) <= before and p.poll() is None:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        return p, time.monotonic()

    p, t0 = start()
    assert p.wait(timeout=300) == 0, p.communicate()
    span = time.monotonic() - t0  # simulating + writing + swapping + exiting, here
    ids = {assert_complete_run(out)["run_id"]}
    rng = random.Random(20261216)
    codes = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -9}
    words = {signal.SIGINT: "error: interrupted", signal.SIGTERM: "error: terminated (SIGTERM)"}
    sigs = [signal.SIGINT, signal.SIGTERM, signal.SIGKILL]
    outcomes: list[str] = []
    # until 21 runs observed their signal (7 per signal), at most 60 runs: a run that finished
    # before its signal shortens the span the next signals are drawn from
    while sum(o != "done" for o in outcomes) < 21:
        assert len(outcomes) < 60, outcomes
        sig = sigs[sum(o != "done" for o in outcomes) % 3]
        p, t0 = start()
        time.sleep(max(0.0, t0 + rng.uniform(0.0, span) - time.monotonic()))
        p.send_signal(sig)  # while it simulates, writes, swaps or exits (or just after)
        _, err = p.communicate(timeout=300)
        new = assert_complete_run(out)["run_id"]  # the previous or the new run, complete
        if p.returncode == 0:  # finished (or deciding its outcome) before the signal: ignored
            assert err == "" and new not in ids, err
            span = min(span, time.monotonic() - t0)
            outcomes.append("done")
        else:
            assert p.returncode == codes[sig], (sig, p.returncode, err)
            late = new not in ids  # the signal came once the new run was in place
            if sig != signal.SIGKILL:  # one line, saying whether the run completed
                assert err.count("\n") == 1 and err.startswith(words[sig]), err
                assert ("after the run completed" in err) == late, err
            outcomes.append(sig.name + (" after completion" if late else ""))
        ids.add(new)
    print("outcomes:", outcomes)
    p, _ = start()  # the next run cleans up what SIGKILL left behind
    assert p.wait(timeout=300) == 0
    assert_complete_run(out)
    assert leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- cost guards
@pytest.mark.parametrize(
    ("sets", "needles"),
    [
        (["sim.t_end=1e12"], ["agent-steps", "limits.max_agent_steps", "--force"]),
        (["sim.dt=1e-12"], ["agent-steps", "--force"]),
        (["sim.t_end=1e5", "sim.record_interval=0.01"],
         ["record needs", "sim.record_interval", "--force"]),
        (["limits.max_agent_steps=100"], ["limits.max_agent_steps = 100"]),
        (["limits.max_design_agents=4"], ["formation.stresses", "limits.max_design_agents = 4"]),
    ],
)  # fmt: skip
def test_cost_guards_refuse_with_the_figure(sets: list[str], needles: list[str],
                                            tmp_path: Path, monkeypatch) -> None:  # fmt: skip
    write_base(tmp_path)
    called = []
    monkeypatch.setattr(cli, "_simulate", lambda *a: called.append(1))
    args = [a for s in sets for a in ("--set", s)]
    one_line_error(invoke("run", tmp_path / "base.toml", "--out", tmp_path / "o", *args), 2,
                   *needles)  # fmt: skip
    assert not called and not (tmp_path / "o").exists()


def test_force_runs_above_the_limits(tmp_path: Path) -> None:
    write_base(tmp_path)
    res = invoke("run", tmp_path / "base.toml", "--out", tmp_path / "o", "-q", "--force",
                 "--set", "limits.max_agent_steps=100",
                 "--set", "limits.max_design_agents=4")  # fmt: skip
    assert res.exit_code == 0, res.output
    assert_complete_run(tmp_path / "o")


def test_cost_estimate_of_huge_teams() -> None:
    cost = estimate_cost(10**6, 3, 10**6 - 4, "matrix", 170.0, 0.005, 0.1)
    assert cost.steps == 34000 and cost.agent_steps == pytest.approx(3.4e10)
    # 8 B x 1702 samples x (3·3 + 8) x 10^6 agents + raw state: about 400 GB
    assert cost.record_bytes == pytest.approx(8 * 1702 * (10**6 * (3 * 3 + 8 + 3 + 15)), rel=1e-3)
    with pytest.raises(ResourceError, match="agent-steps"):
        check_cost(cost, DEFAULT_LIMITS)
    small = estimate_cost(6, 2, 3, "unicycle", 170.0, 0.01, 0.1)
    check_cost(small, DEFAULT_LIMITS)
    assert small.records == 1702 and small.record_bytes < 2**21


def test_dense_design_of_ten_thousand_agents_is_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 10_000
    r = rng.uniform(-1000, 1000, (n, 2))
    edges = [[k, k + 1] for k in range(n - 1)] + [[0, 2], [1, 3]]
    text = (
        "dim = 2\n[formation]\n"
        f"nominal = {json.dumps(r.round(3).tolist())}\n"
        "leaders = [0, 1, 2]\n"
        f"edges = {json.dumps(edges)}\n"
        'stresses = "design"\n'
    )
    write_base(tmp_path, text, "big.toml")
    t0 = time.monotonic()
    res = invoke("check", tmp_path / "big.toml")
    one_line_error(res, 2, "formation.stresses", "10000 agents", "limits.max_design_agents")
    assert time.monotonic() - t0 < 60


def test_the_api_refuses_a_record_that_cannot_fit_in_memory() -> None:
    f, man = paper_2d_formation(), paper_2d_maneuver()
    ic = InitialConditions.from_target(f, man)
    with pytest.raises(ResourceError, match="more than this machine's"):
        simulate(f, man, ic, sim=SimConfig(t_end=1e12, record_interval=0.01))


# ----------------------------------------------------------------------------- bad input
DEEP = "x = " + "[" * 500 + "]" * 500 + "\n"


@pytest.mark.parametrize(
    ("edit", "needles"),
    [
        (lambda t: DEEP + t, ["nested too deeply"]),
        (lambda t: t + "[maneuver]\nA0 = 1e200\n", ["maneuver.A0", "out of range"]),
        (lambda t: t.replace('"design"', "[" + ", ".join(["1e308"] * 9) + "]"),
         ["formation.stresses[0]", "out of range"]),
        (lambda t: t.replace("[2.0, 0.0], [0.0, 2.0]", "[2e300, 0.0], [-2e300, 2.0]"),
         ["formation.nominal[0][0]", "out of range"]),
        (lambda t: t.replace("[2.0, 0.0], [0.0, 2.0]", "[2e14, 0.0], [0.0, 2.0]"),
         ["numerically coincident", "apart"]),
        (lambda t: t.replace('name = "base"', 'name = "a\\u0000b"'), ["name", "plain run name"]),
        (lambda t: t + "[controller]\nk_delta = 1e6\n", ["sim.dt", "too large for the gains"]),
    ],
)  # fmt: skip
def test_bad_input_exits_2_with_one_line(edit, needles: list[str], tmp_path: Path) -> None:
    write_base(tmp_path, edit(BASE))
    for command in ("run", "check") if "sim.dt" not in needles else ("run",):
        res = invoke(
            command, tmp_path / "base.toml", *(["--out", tmp_path / "o"] * (command == "run"))
        )
        err = one_line_error(res, 2, *needles)
        assert "RuntimeWarning" not in res.output and "coincide (both" not in err
    assert not (tmp_path / "o").exists()


def test_a_huge_key_loads_fast(tmp_path: Path) -> None:
    for key in ("k" * 1_600_000, ".".join(["a"] * 200_000)):
        write_base(tmp_path, BASE + f"[outputs2]\n{key} = 1\n")
        t0 = time.monotonic()
        err = one_line_error(invoke("check", tmp_path / "base.toml"), 2)
        assert time.monotonic() - t0 < 10
        assert len(err) < 300


def test_fifo_and_folders_named_like_bundled_scenarios(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    os.mkfifo(tmp_path / "pipe.toml")
    one_line_error(invoke("check", "pipe.toml"), 2, "not a regular file")
    (tmp_path / "paper-2d").mkdir()  # e.g. the output of `slaft run paper-2d --out paper-2d`
    res = invoke("check", "paper-2d")
    assert res.exit_code == 0, res.output
    assert "slaft check paper-2d" in res.stdout
    (tmp_path / "folder").mkdir()
    one_line_error(invoke("check", "folder"), 2, "is a directory")


def test_messages_say_what_happened(tmp_path: Path) -> None:
    # the unicycle's stall message does not talk about fixed-wing aircraft
    write_base(tmp_path, BASE + "[initial]\nheadings_deg = [180.0, 180.0]\n")
    sc = load_scenario(tmp_path / "base.toml")
    assert sc.formation.n_f == 2
    ds = sc.simulate()
    assert ds.attrs["status"] == "stall"
    assert "unicycle" in ds.attrs["status_message"]
    assert "fixed-wing" not in ds.attrs["status_message"]


def test_pe_figures_do_not_depend_on_the_record_interval() -> None:
    ref = None
    for ri in (0.05, 0.1, 0.25):
        ds = load_scenario("paper-2d", ["sim.t_end=20", f"sim.record_interval={ri}"]).simulate()
        s = summarize(ds)
        ref = ref or s
        assert s["pe_alpha"] == pytest.approx(ref["pe_alpha"], rel=5e-3)
        assert s["rate_bound"] == pytest.approx(ref["rate_bound"], rel=5e-3)
    coarse = summarize(
        load_scenario("paper-2d", ["sim.t_end=20", "sim.record_interval=20"]).simulate()
    )
    assert coarse["pe_alpha"] is None and coarse["rate_bound"] is None
    assert "too coarse" in coarse["pe_skipped"]


# ----------------------------------------------------------------------------- progress
def test_progress_lines_when_stderr_is_not_a_terminal(tmp_path: Path, monkeypatch) -> None:
    write_base(tmp_path)
    monkeypatch.setattr(cli, "PROGRESS_EVERY_S", 0.0)
    from slaft.sim import compile as _compile

    # as if the combination were not compiled yet: the notice, then numba's (cached) compile
    cold = iter([True])
    monkeypatch.setattr(_compile.Loop, "is_cold", lambda self, entry: next(cold, False))
    res = invoke("run", tmp_path / "base.toml", "--out", tmp_path / "o",
                 "--set", "sim.chunk_steps=50")  # fmt: skip
    assert res.exit_code == 0, res.output
    lines = res.stderr.splitlines()
    notice = "slaft: compiling the simulation kernels for plant 'unicycle', controller 'slaft'"
    assert lines[0].startswith(notice), lines
    assert lines[1].startswith("slaft: compiled in ") and lines[1].endswith(" s")
    # 4 chunks: the first report starts the rate (after the compile), the last is the end
    assert [ln.split(":")[0] for ln in lines[2:]] == ["simulating base"] * 2
    assert lines[2].startswith("simulating base: 50% (t = 1 of 2 s), ETA ")
    res = invoke("run", tmp_path / "base.toml", "--out", tmp_path / "o", "-q")
    assert res.stderr == ""


# ----------------------------------------------------------------------------- API misuse
@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda: ControllerConfig(k_v="2"), "controller.k_v must be a number"),
        (lambda: ControllerConfig(k_p=True), "controller.k_p must be a number"),
        (lambda: ControllerConfig(extra_estimator_term=1), "controller.extra_estimator_term"),
        (lambda: SimConfig(chunk_steps=2.5), "sim.chunk_steps must be an integer"),
        (lambda: SimConfig(t_end=True), "sim.t_end must be a number"),
        (lambda: SimConfig(v_min=-5), "sim.v_min must be ≥ 0"),
        (lambda: SimConfig(rtol=-1), "sim.rtol must be > 0"),
        (lambda: SimConfig(method="euler"), "sim.method"),
        (lambda: SimConfig(record_eigenvalues="yes"), "sim.record_eigenvalues"),
        (lambda: InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver(),
                                               batch=0), "batch must be ≥ 1"),
        (lambda: InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver(),
                                               batch="4"), "batch must be an integer"),
        (lambda: InitialConditions(np.zeros((0, 3, 2)), np.zeros((0, 3, 2)), np.zeros((0, 3))),
         "initial.positions is empty"),
        (lambda: InitialConditions("abc", [0.0], [0.0]), "initial.positions must be numeric"),
        (lambda: simulate(paper_2d_formation(), paper_2d_maneuver(),
                          InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver()),
                          sim={"t_end": 5}), "sim must be a SimConfig, got dict"),
        (lambda: simulate(paper_2d_formation(), paper_2d_maneuver(), {"positions": 0}),
         "initial must be a InitialConditions"),
        (lambda: simulate(paper_2d_formation(), paper_2d_maneuver(),
                          InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver()),
                          plant=3), "plant must be one of"),
        (lambda: summarize({"status": "ok"}), "summarize() takes an xarray.Dataset"),
        (lambda: SimConfig(seed=2**70), "sim.seed must be ≤ 1e+15"),  # one range, as the CLI
        (lambda: simulate(paper_2d_formation(), paper_2d_maneuver(),
                          InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver()),
                          sensor="sampled"), "sensor must be the Config of a kind of"),
        (lambda: simulate(paper_2d_formation(), paper_2d_maneuver(),
                          InitialConditions.from_target(paper_2d_formation(), paper_2d_maneuver()),
                          communication="x"), "communication must be the Config of a kind of"),
    ],
)  # fmt: skip
def test_api_misuse_raises_the_packages_errors(make, needle: str) -> None:
    with pytest.raises(SlaftError) as info:
        make()
    assert needle in str(info.value)
    assert isinstance(info.value, SimulationError | SlaftError)


def test_summarize_checks_its_options() -> None:
    ds = load_scenario("paper-2d", ["sim.t_end=2"]).simulate()
    for kw, needle in ((dict(loc_threshold=-1), "loc_threshold"),
                       (dict(track_threshold="x"), "track_threshold"),
                       (dict(pe_window=0), "pe_window")):  # fmt: skip
        with pytest.raises(SlaftError, match=needle):
            summarize(ds, **kw)
    with pytest.raises(SlaftError, match="missing"):
        summarize(ds.drop_vars("position"))


def test_bundled_scenarios_fit_the_default_limits() -> None:
    for name in bundled_scenarios():
        sc = load_scenario(name)
        f, sim = sc.formation, sc.sim
        check_cost(estimate_cost(f.n, f.d, f.n_f, sc.plant, sim.t_end, sim.dt,
                                 sim.record_interval), DEFAULT_LIMITS)  # fmt: skip


# ============================================================================= issue 26
# The writers of the second wave (sweep, resume, report, view, export, animate, compare,
# plot) hold the run directory's promises: docs/cli.md, "Output folders".
SWEEP = """\
name = "tiny"
scenario = "paper-2d"
seeds = 1
set = ["sim.t_end=1", "sim.record_interval=0.5"]
[[axes]]
key = "controller.k_delta"
values = [0.5, 1.0]
"""


def write_sweep(folder: Path, text: str = SWEEP) -> Path:
    p = folder / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def outputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run directory R (2-D, no figures) and a finished sweep folder S (2 runs, blocks of 1)."""
    tmp = tmp_path_factory.mktemp("outputs")
    write_base(tmp)
    assert invoke("run", tmp / "base.toml", "--out", tmp / "R", "-q").exit_code == 0
    res = invoke("sweep", write_sweep(tmp), "--out", tmp / "S", "-q", "-b", "1")
    assert res.exit_code == 0, res.output
    return tmp


def tree_hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): sha256(p) for p in sorted(root.rglob("*")) if p.is_file()}


def _link(target: Path, rel: str, decoy: Path, *, folder: bool = False) -> None:
    """Replace ``target/rel`` by a symbolic link into the decoy tree."""
    p = target / rel
    if p.is_dir() and not p.is_symlink():
        import shutil

        shutil.move(p, decoy / "moved")  # the real folder now lives in the decoy tree
        p.symlink_to(decoy / "moved")
        return
    p.unlink(missing_ok=True)
    p.symlink_to(decoy / ("folder" if folder else "victim.txt"))


WRITERS = {
    "run": ("R", "result.nc", False, ["run", "{tmp}/base.toml", "--out", "{tmp}/R"]),
    "plot": ("R", "figures", True, ["plot", "{tmp}/R"]),
    "view": ("R", "view.html", False, ["view", "{tmp}/R"]),
    "export": ("R", "run.mcap", False, ["export", "{tmp}/R", "--mcap"]),
    "animate": ("R", "formation.mp4", False, ["animate", "{tmp}/R"]),
    "compare": ("R", "compare.png", False, ["compare", "{tmp}/R", "{tmp}/R"]),
    "report": ("S", "figures/axis_controller.k_delta.png", False, ["report", "{tmp}/S"]),
    "report-folder": ("S", "figures", True, ["report", "{tmp}/S"]),
    "resume": ("S", "results.zarr/status", False,
               ["sweep", "{tmp}/s.toml", "--out", "{tmp}/S", "--resume"]),
    "sweep": ("S", "results.zarr", False, ["sweep", "{tmp}/s.toml", "--out", "{tmp}/S"]),
}  # fmt: skip


@pytest.mark.parametrize("writer", list(WRITERS))
def test_no_writer_writes_through_a_symbolic_link(writer: str, outputs: Path,
                                                  tmp_path: Path) -> None:  # fmt: skip
    """Every writer, with a decoy tree around its target: one line, exit 2, the decoy's
    hashes unchanged, no lock file or temporary left."""
    import shutil

    folder, rel, as_folder, args = WRITERS[writer]
    for name in ("R", "S"):
        shutil.copytree(outputs / name, tmp_path / name, symlinks=True)
    shutil.copy(outputs / "base.toml", tmp_path / "base.toml")
    shutil.copy(outputs / "s.toml", tmp_path / "s.toml")
    decoy = tmp_path / "decoy"
    (decoy / "folder").mkdir(parents=True)
    (decoy / "victim.txt").write_text("precious")
    (decoy / "folder" / "keep.txt").write_text("precious too")
    _link(tmp_path / folder, rel, decoy, folder=as_folder)
    before = tree_hashes(decoy)
    res = invoke(*(a.format(tmp=tmp_path) for a in args))
    one_line_error(res, 2, "symbolic link")
    assert tree_hashes(decoy) == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_writers_remove_their_lock_and_scratch(outputs: Path, tmp_path: Path) -> None:
    import shutil

    shutil.copytree(outputs / "R", tmp_path / "R")
    r = tmp_path / "R"
    for args in (["view", r], ["export", r, "--mcap"], ["plot", r], ["compare", r, r]):
        res = invoke(*args)
        assert res.exit_code == 0, res.output
    res = invoke("sweep", write_sweep(tmp_path), "--out", tmp_path / "S", "-q")
    assert res.exit_code == 0, res.output
    assert invoke("report", tmp_path / "S").exit_code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R", "S", "s.toml"]
    assert sorted(os.listdir(tmp_path / "S")) == ["figures", "report.json", "report.md",
                                                  "results.zarr", "sweep.toml"]  # fmt: skip


def test_a_failed_figure_write_is_a_failed_run(tmp_path: Path, monkeypatch) -> None:
    import slaft.viz.figures as figures_module

    write_base(tmp_path)
    out = tmp_path / "out"
    assert invoke("run", tmp_path / "base.toml", "--out", out, "-q").exit_code == 0
    first = assert_complete_run(out)
    real = figures_module.write_new_file
    calls: list[Path] = []

    def full_after_two(path: Path, data: bytes, **kw: object) -> None:
        calls.append(path)
        if len(calls) > 2:
            from slaft.rundir import output_error

            raise output_error(OSError(errno.ENOSPC, "full"), f"cannot write {path}")
        real(path, data, **kw)

    monkeypatch.setattr(figures_module, "write_new_file", full_after_two)
    res = invoke("run", tmp_path / "base.toml", "--out", out, "-q", "--set", "outputs.figures=true")
    one_line_error(res, 2, "no space left")
    # the file is named where it was going, not in the staging folder
    assert ".tmp-" not in res.output and str(out / "figures") in res.output
    assert len(calls) == 3
    assert assert_complete_run(out)["run_id"] == first["run_id"]
    assert leftovers(tmp_path) == []


def test_animate_and_view_refuse_too_many_frames(outputs: Path, tmp_path: Path) -> None:
    import shutil
    import stat

    shutil.copytree(outputs / "R", tmp_path / "R")
    r = tmp_path / "R"
    for opt in (["--speed", "1e-6"], ["--fps", "1e9"]):
        one_line_error(invoke("animate", r, *opt), 2, "frames", "--force")
    one_line_error(invoke("animate", r, "--fps", "1e9", "--force"), 2, "memory")
    assert sorted(os.listdir(r)) == ["result.nc", "summary.json", "trajectories.csv"]
    res = invoke("animate", r)
    assert res.exit_code == 0, res.output
    umask = os.umask(0)
    os.umask(umask)
    video = next(r.glob("formation.*"))
    assert stat.S_IMODE(video.stat().st_mode) == 0o644 & ~umask  # like every other output
    assert stat.S_IMODE((r / "result.nc").stat().st_mode) == 0o644 & ~umask
    long = tmp_path / "long"
    write_base(tmp_path, BASE.replace("t_end = 2.0", "t_end = 400.0\nrecord_interval = 0.1"))
    assert invoke("run", tmp_path / "base.toml", "--out", long, "-q").exit_code == 0
    one_line_error(invoke("view", long, "--max-frames", "4000"), 2, "4000 frames", "--force")


def test_workers_are_bound_by_the_machine(tmp_path: Path) -> None:
    from slaft.errors import SweepError
    from slaft.sweep import load_sweep, run_sweep
    from slaft.sweep.run import max_workers

    most, why = max_workers()
    assert most >= 1 and "core" in why
    spec = load_sweep(write_sweep(tmp_path))
    with pytest.raises(SweepError, match=f"--workers 1000: .* at most {most} workers"):
        run_sweep(spec, tmp_path / "o", workers=1000)
    for bad in (2.5, 0, True):
        with pytest.raises(SweepError, match="--block-size must be an integer"):
            run_sweep(spec, tmp_path / "o", block_size=bad)  # type: ignore[arg-type]
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "--workers", "1000")
    one_line_error(res, 2, "--workers 1000", "--force")
    assert not (tmp_path / "o").exists() and sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_an_interrupted_store_creation_never_wedges_a_sweep(tmp_path: Path, monkeypatch) -> None:
    import slaft.sweep.run as sweep_run
    from slaft.sweep import load_sweep, run_sweep

    spec = load_sweep(write_sweep(tmp_path))
    out = tmp_path / "o"
    real = sweep_run.create_store

    def killed(path: Path, *args: object, **kw: object) -> None:
        real(path, *args, **kw)  # the store is (half) written, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "create_store", killed)
    res = invoke("sweep", tmp_path / "s.toml", "--out", out, "-q")
    err = one_line_error(res, 130, "before the sweep's store was created")
    assert "--resume" not in err
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["s.toml"]  # no folder left
    monkeypatch.undo()
    # a start killed by SIGKILL leaves a temporary store: the next start removes it
    (out / ".results.zarr.tmp-0123456789ab").mkdir(parents=True)
    (out / ".results.zarr.tmp-0123456789ab" / "zarr.json").write_text("{")
    res = run_sweep(spec, out, block_size=1)
    assert res.runs_done == res.runs_total == 2
    assert sorted(os.listdir(out)) == ["results.zarr", "sweep.toml"]


def test_a_full_disk_while_the_store_is_written(tmp_path: Path, monkeypatch) -> None:
    """A store that cannot be created or written (full disk): one keyed line, exit 2, no
    temporary store left; the blocks written stay, --resume continues."""
    import slaft.sweep.run as sweep_run

    def full(*args: object, **kw: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    write_sweep(tmp_path)
    monkeypatch.setattr(sweep_run, "create_store", full)
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "-q")
    one_line_error(res, 2, "cannot create the sweep's store in", "no space left on the device")
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]  # no folder, no temporary store
    monkeypatch.undo()
    monkeypatch.setattr(sweep_run.BlockWriter, "write", full)
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "-q", "-b", "1")
    one_line_error(res, 2, "o/results.zarr: no space left on the device")
    monkeypatch.undo()
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "-q", "--resume")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "o" / "report.json").read_text())["runs_done"] == 2


def test_a_video_ffmpeg_did_not_finish_is_refused(outputs: Path, tmp_path: Path) -> None:
    """imageio-ffmpeg ignores ffmpeg's exit code (a full disk while the index is written): the
    video is read back, one cut short is an OutputError, not a written formation.mp4."""
    import shutil

    from slaft.viz.animate import _check_video

    shutil.copytree(outputs / "R", tmp_path / "R")
    res = invoke("animate", tmp_path / "R")
    assert res.exit_code == 0, res.output
    video = tmp_path / "R" / "formation.mp4"
    if not video.exists():
        pytest.fail("imageio-ffmpeg is a dependency: animate must write an MP4")
    _check_video(video, video, 5)  # the whole video: 5 frames (2 s at speed 10, 20 fps)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(video.read_bytes()[:-2000])
    with pytest.raises(OutputError, match="ffmpeg did not finish the video"):
        _check_video(cut, video, 5)


def test_a_lost_chunk_is_redone_on_resume(outputs: Path, tmp_path: Path) -> None:
    import shutil

    from slaft.sweep import load_sweep, run_sweep, write_report

    out = tmp_path / "S"
    shutil.copytree(outputs / "S", out)
    spec = load_sweep(out / "sweep.toml")
    assert run_sweep(spec, out, resume=True).runs_now == 0
    # point 1's block: a chunk lost, one that holds only NaN (2-D runs have no saturation)
    (out / "results.zarr" / "saturation_thrust_min" / "c" / "1" / "0").unlink()
    rep = json.loads(Path(write_report(out, figures=False)[0]).read_text())
    assert rep["runs_done"] == 1  # the report counts only what --resume keeps
    assert [p["runs"] for p in rep["points"]] == [1, 0]
    chunk = out / "results.zarr" / "steady_tracking_rms" / "c" / "0" / "0"
    chunk.write_bytes(chunk.read_bytes()[:5])  # point 0's block: truncated
    res = run_sweep(spec, out, resume=True)
    assert (res.runs_now, res.runs_done) == (2, 2)
    rep = json.loads(Path(write_report(out, figures=False)[0]).read_text())
    assert rep["runs_done"] == 2
    ref = xr.open_zarr(outputs / "S" / "results.zarr").load()
    now = xr.open_zarr(out / "results.zarr").load()
    np.testing.assert_array_equal(now["steady_tracking_rms"], ref["steady_tracking_rms"])


def test_report_checks_the_store(outputs: Path, tmp_path: Path) -> None:
    import shutil

    from slaft.sweep import load_sweep
    from slaft.sweep.store import create_store

    empty = tmp_path / "E"
    empty.mkdir()
    create_store(empty / "results.zarr", load_sweep(outputs / "s.toml"), 1, n_agents=6, dim=2)
    res = invoke("report", empty)  # no finished block: a report of 0 runs, figures included
    assert res.exit_code == 0, res.output
    assert json.loads((empty / "report.json").read_text())["runs_done"] == 0
    assert (empty / "figures" / "axis_controller.k_delta.png").stat().st_size > 0
    bad = tmp_path / "S"
    shutil.copytree(outputs / "S", bad)
    chunk = bad / "results.zarr" / "status" / "c" / "0" / "0"
    chunk.write_bytes(b"\x28\xb5\x2f\xfd" + chunk.read_bytes()[4:9])
    one_line_error(invoke("report", bad), 2, "results.zarr", "damaged")
    meta = json.loads((bad / "results.zarr" / "zarr.json").read_text())
    del meta["consolidated_metadata"]["metadata"]["status"]
    (bad / "results.zarr" / "zarr.json").write_text(json.dumps(meta))
    shutil.rmtree(bad / "results.zarr" / "status")
    one_line_error(invoke("report", bad), 2, "results.zarr", "'status'")


SWEEP_BAD = {
    "seed axis": (SWEEP.replace("controller.k_delta", "sim.seed"), "sim.seed is set by the sweep"),
    "seed in set": (SWEEP.replace('"sim.t_end=1"', '"sim.t_end=1", "sim .seed=3"'),
                    "use `seeds` and `base_seed`"),
    "seed range": (SWEEP.replace("seeds = 1", "seeds = 2\nbase_seed = 1000000000000000"),
                   "above the largest seed 1000000000000000"),
    "seed near 2^63": (SWEEP.replace("seeds = 1", "seeds = 1\nbase_seed = 9223372036854775807"),
                       "base_seed: Input should be less than or equal to 1000000000000000"),
    "float seed": (SWEEP.replace("seeds = 1", "seeds = 1\nbase_seed = 2e15"),
                   "base_seed: Input should be a valid integer"),
    "huge seeds": (SWEEP.replace("seeds = 1", "seeds = 10_000_000_000_000"), "runs, above 1e+07"),
    "huge grid": (SWEEP.replace("[0.5, 1.0]", "[" + ", ".join(str(0.5 + k / 1e6)
                                                       for k in range(20_000)) + "]"),
                  "20000 grid points, above 10000"),
    "spaced duplicate axis": (SWEEP + '[[axes]]\nkey = "controller . k_delta"\nvalues = [2.0]\n',
                              "axes[1].key: controller.k_delta is already axis 0"),
    "duplicate values": (SWEEP.replace("[0.5, 1.0]", "[0.5, 1.0, 0.5]"), "0.5 is given twice"),
    "finer record": ('record = "decimated"\nrecord_interval = 0.25\n' + SWEEP,
                     "0.25 s is not a multiple of grid point 0's sim.record_interval 0.5 s"),
    "long integer": (SWEEP.replace("seeds = 1", "seeds = " + "9" * 5000),
                     "seeds (s.toml, line 3): a number of 5000 digits"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(SWEEP_BAD))
def test_bad_sweeps_are_one_line(case: str, tmp_path: Path) -> None:
    text, needle = SWEEP_BAD[case]
    res = invoke("sweep", write_sweep(tmp_path, text), "--out", tmp_path / "o")
    one_line_error(res, 2, needle)
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


def test_a_scheduler_address_is_checked_and_bounded(tmp_path: Path) -> None:
    import socket

    write_sweep(tmp_path)
    for address, needle in (("garbage", "not an address"), ("", "empty"),
                            ("ftp://h:1", "ftp:// protocol"), ("tls://h:1", "tls:// protocol"),
                            ("tcp://h:1/x", "not an address")):  # fmt: skip
        res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "--scheduler", address)
        one_line_error(res, 2, "--scheduler", needle)
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o",
                 env={"DASK_SCHEDULER_ADDRESS": "garbage"})  # fmt: skip
    one_line_error(res, 2, "--scheduler 'garbage'")
    with socket.socket() as silent:  # accepts connections, never answers (an HTTP port)
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        port = silent.getsockname()[1]
        res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "--scheduler",
                     f"127.0.0.1:{port}", "--connect-timeout", "0.5")  # fmt: skip
        one_line_error(res, 2, "no answer from a Dask scheduler within 0.5 s")
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "o", "--scheduler",
                 f"127.0.0.1:{port}")  # closed now  # fmt: skip
    one_line_error(res, 2, "cannot connect")
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]  # no lock file, no folder


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["check", "paper-3d-realistic", "--set", "sensing.latency_s=1e7"],
         "sensing.latency_s: a latency of 1e+07 s keeps 1e+08 samples pending"),
        (["check", "paper-3d-realistic", "--set", "communication.latency_s=1e12"],
         "communication.latency_s"),
        (["run", "paper-3d", "--set", "sim.t_end=1e9", "--force"],
         "sim.record_interval: the record needs about"),
        (["check", "paper-2d", "--set", "sim.t_end=" + "9" * 5000],
         "--set sim.t_end: a number of 5000 digits"),
    ],
)  # fmt: skip
def test_cost_guards_count_every_buffer(args: list[str], needle: str, tmp_path: Path) -> None:
    one_line_error(invoke(*args, "--out", tmp_path / "o") if args[0] == "run" else invoke(*args),
                   2, needle)  # fmt: skip
    assert not (tmp_path / "o").exists()


def test_a_long_integer_in_a_scenario_file(tmp_path: Path) -> None:
    write_base(tmp_path, BASE.replace("t_end = 2.0", "t_end = " + "1" * 5000))
    one_line_error(invoke("check", tmp_path / "base.toml"), 2,
                   "t_end (base.toml, line 9): a number of 5000 digits")  # fmt: skip


def test_inputs_are_checked_against_the_result_contract(outputs: Path, tmp_path: Path) -> None:
    import shutil

    r = tmp_path / "R"
    shutil.copytree(outputs / "R", r)
    with xr.open_dataset(r / "result.nc", engine="h5netcdf") as ds:
        ds = ds.load()
    (r / "result.nc").unlink()
    ds.transpose(*reversed(list(ds.dims))).to_netcdf(r / "result.nc", engine="h5netcdf")
    for args in (["view", r], ["export", r, "--mcap"], ["animate", r, "--gif"]):
        res = invoke(*args)
        assert res.exit_code == 0, res.output
    ds.drop_vars("loc_error").to_netcdf(tmp_path / "x.nc", engine="h5netcdf")
    one_line_error(invoke("view", tmp_path / "x.nc"), 2, "x.nc", "no variable 'loc_error'")
    n = ds.sizes["agent"]
    no_formation = ds.copy()
    del no_formation.attrs["leaders"]
    broken = {"1 agent of 5": ds.isel(agent=slice(0, 1)),
              "no records": ds.isel(time=slice(0, 0)),
              "strings": ds.assign(position=ds["position"].astype(str)),
              "no formation": no_formation}  # fmt: skip
    needles = {"1 agent of 5": f"attribute 'nominal' has shape ({n}, 2), the result has 1 agents",
               "no records": "no time records",
               "strings": "variable 'position' is not numeric",
               "no formation": "no formation attribute 'leaders'"}  # fmt: skip
    for case, bad in broken.items():
        bad.to_netcdf(tmp_path / "b.nc", engine="h5netcdf")
        for args in (["view"], ["export", "--mcap"], ["animate", "--gif"], ["plot"]):
            one_line_error(invoke(args[0], tmp_path / "b.nc", *args[1:]), 2, "b.nc",
                           needles[case])  # fmt: skip
        (tmp_path / "b.nc").unlink()
    fifo = tmp_path / "F"
    fifo.mkdir()
    os.mkfifo(fifo / "result.nc")
    one_line_error(invoke("view", fifo), 2, "result.nc: is not a regular file")
    (fifo / "result.nc").unlink()
    (fifo / "result.nc").mkdir()  # a folder of that name: not "no such file"
    one_line_error(invoke("view", fifo), 2, "result.nc: is not a regular file")
    r2 = tmp_path / "R2"
    shutil.copytree(outputs / "R", r2)
    for text, needle in ((b"[]", "not a slaft summary"), (b"", "not valid JSON"),
                         (b"\xff\xfe\x00", "not a text file")):  # fmt: skip
        (r2 / "summary.json").write_bytes(text)
        one_line_error(invoke("compare", r, r2), 2, "R2/summary.json", needle)


def test_long_exports_report_progress_and_quiet_sweeps_say_nothing(outputs: Path, tmp_path: Path,
                                                                  monkeypatch) -> None:  # fmt: skip
    import shutil

    import slaft.sweep.run as sweep_run
    from slaft.sim import compile as compile_module

    shutil.copytree(outputs / "R", tmp_path / "R")
    monkeypatch.setattr(cli, "PROGRESS_EVERY_S", 0.0)
    res = invoke("export", tmp_path / "R", "--mcap")
    assert res.exit_code == 0, res.output
    lines = res.stderr.splitlines()
    assert lines and all(ln.startswith("exporting run.mcap: ") for ln in lines), lines
    assert "records), ETA " in lines[0]
    real = sweep_run.run_block

    def compiling(spec, block):  # a block whose kernels are compiled: the notice is due
        if compile_module.NOTICE[0] is not None:
            compile_module.NOTICE[0]("slaft: compiling the simulation kernels")
        return real(spec, block)

    monkeypatch.setattr(sweep_run, "run_block", compiling)
    notices: list[str] = []
    monkeypatch.setattr(compile_module, "NOTICE", [notices.append])
    res = invoke("sweep", write_sweep(tmp_path), "--out", tmp_path / "S", "-q")
    assert res.exit_code == 0 and res.output == "", res.output
    assert notices == [] and compile_module.NOTICE[0] == notices.append  # restored after
    res = invoke("sweep", tmp_path / "s.toml", "--out", tmp_path / "S2")
    assert res.exit_code == 0 and notices == ["slaft: compiling the simulation kernels"] * 2


def test_per_run_keys_are_integers() -> None:
    from slaft.sim.randomness import run_keys

    for kw in ({"indices": [0.5]}, {"seeds": [1.0]}, {"seeds": [2**70]}, {"seeds": ["a"]}):
        with pytest.raises(SimulationError, match="must be integers"):
            run_keys(0, 1, **kw)
    seeds, idx = run_keys(0, 2, seeds=[3, 4])
    assert seeds.tolist() == [3, 4] and idx.tolist() == [0, 0]


@pytest.mark.slow
def test_a_local_cluster_keeps_its_scratch_inside_the_sweep(tmp_path: Path) -> None:
    # the system's temporary folder, for the sweep; longer than a fork server's socket path
    # leaves room for (the workers are then spawned: "AF_UNIX path too long" otherwise)
    shared = tmp_path / ("shared-tmp-" + "x" * 64)
    assert len(os.fsencode(shared)) + 32 > 107
    shared.mkdir()
    write_sweep(tmp_path)
    cmd = [sys.executable, "-m", "slaft.cli", "sweep", "s.toml", "--out", "S", "-q",
           "--workers", "1"]  # fmt: skip
    env = {**os.environ, "TMPDIR": str(shared)}
    res = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert sorted(os.listdir(tmp_path / "S")) == ["figures", "report.json", "report.md",
                                                  "results.zarr", "sweep.toml"]  # fmt: skip
    assert not any("dask-scratch" in p.name for p in shared.rglob("*"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["S", "s.toml", shared.name]
