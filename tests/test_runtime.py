"""The decentralised runtime over Zenoh (docs/runtime.md): lock-step equality with the
simulator, one-line errors, Ctrl-C, a killed agent rejoining (loopback only)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from slaft.runtime import transport as tr

FAST = ["--set", "outputs.figures=false", "--set", "outputs.csv=false"]


def slaft(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slaft", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


def children(pid: int) -> list[int]:
    """The child processes of ``pid`` (Linux /proc)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def is_agent(pid: int) -> bool:
    """An agent process of the runtime (not another child, e.g. one a library spawns
    while it loads, which has exited by the time a test picks its victim)."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False
    return b"slaft.runtime.agent" in cmd


def error_line(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("error:")]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "t_end", "topology"),
    [("paper-2d", 2.0, "peer"), ("paper-3d-realistic", 2.0, "peer"), ("paper-2d", 1.0, "routed")],
)
def test_lockstep_equals_run(name: str, t_end: float, topology: str, tmp_path: Path) -> None:
    sets = ["--set", f"sim.t_end={t_end}", "--set", "sim.control_dt=0.02", *FAST]
    ran = slaft("run", name, *sets, "--out", tmp_path / "run", "--quiet")
    assert ran.returncode == 0, ran.stderr
    flown = slaft("fly", name, "--agents", "processes", "--topology", topology, *sets,
                  "--out", tmp_path / "fly")  # fmt: skip
    assert flown.returncode == 0, flown.stderr
    assert "lockstep:" in flown.stdout  # the runtime's measurements are reported
    a = xr.open_dataset(tmp_path / "run" / "result.nc")
    b = xr.open_dataset(tmp_path / "fly" / "result.nc")
    tgt = a["target"].values  # the formation's size: its spread about the centroid
    scale = float(np.linalg.norm(tgt - tgt.mean(axis=1, keepdims=True), axis=-1).max())
    for var in ("position", "estimate", "velocity"):
        assert a[var].shape == b[var].shape
        assert np.isfinite(b[var].values).all()
        assert np.abs(a[var].values - b[var].values).max() <= 1e-9 * scale, var
    assert a.attrs["status"] == b.attrs["status"] == "ok"
    stats = json.loads(b.attrs["runtime"])
    assert stats["mode"] == "lockstep" and stats["cmd_loss"] == 0.0
    assert stats["agents"] == int((~a["is_leader"].values.astype(bool)).sum())
    # the world's directory is a run directory: slaft view reads it
    view = slaft("view", tmp_path / "fly")
    assert view.returncode == 0, view.stderr
    assert (tmp_path / "fly" / "view.html").stat().st_size > 0


def test_fly_needs_control_dt(tmp_path: Path) -> None:
    res = slaft("fly", "paper-2d", "--set", "sim.t_end=1", "--out", tmp_path / "x")
    assert res.returncode == 2
    lines = error_line(res.stderr)
    assert len(lines) == 1 and "sim.control_dt" in lines[0]
    assert "Traceback" not in res.stderr


def test_unreachable_endpoint_is_one_line(tmp_path: Path) -> None:
    port = tr.free_port()  # nobody listens there
    conf = tmp_path / "zenoh.json5"
    conf.write_text(
        f'{{ mode: "peer", connect: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},\n'
        "  listen: { endpoints: [] }, scouting: { multicast: { enabled: false } } }\n"
    )
    start = time.monotonic()
    res = slaft("fly", "paper-2d", "--set", "sim.t_end=1", "--set", "sim.control_dt=0.02",
                "--zenoh-config", conf, "--out", tmp_path / "x")  # fmt: skip
    took = time.monotonic() - start
    assert res.returncode == 2, res.stderr
    lines = error_line(res.stderr)
    assert len(lines) == 1 and "Zenoh" in lines[0] and f"127.0.0.1:{port}" in lines[0]
    assert "Traceback" not in res.stderr
    assert took < 5.0 + 3.0  # interpreter start and imports on a loaded machine
    missing = slaft("fly", "paper-2d", "--set", "sim.control_dt=0.02", "--zenoh-config",
                    tmp_path / "nope.json5", "--out", tmp_path / "y")  # fmt: skip
    assert missing.returncode == 2
    assert len(error_line(missing.stderr)) == 1 and "nope.json5" in missing.stderr


def _start_fly(tmp_path: Path, *extra: str, name: str = "paper-2d") -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "slaft", "fly", name, "--set", "sim.control_dt=0.02",
         *FAST, "--out", str(tmp_path / "out"), *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_agents(pr: subprocess.Popen, n: int, timeout: float = 60.0) -> list[int]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        kids = [c for c in children(pr.pid) if alive(c) and is_agent(c)]
        if len(kids) >= n:
            return kids
        assert pr.poll() is None, pr.communicate()
        time.sleep(0.1)
    raise AssertionError("the agents did not start")


@pytest.mark.slow
def test_ctrl_c_leaves_no_process(tmp_path: Path) -> None:
    pr = _start_fly(tmp_path, "--set", "sim.t_end=60")
    kids = _wait_agents(pr, 3)
    time.sleep(1.0)  # flying
    pr.send_signal(signal.SIGINT)
    _, err = pr.communicate(timeout=20)
    assert pr.returncode == 130, err
    assert "Traceback" not in err
    deadline = time.monotonic() + 5
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(k) for k in kids)
    assert not (tmp_path / "out" / "result.nc").exists()


@pytest.mark.slow
def test_killed_agent_rejoins(tmp_path: Path) -> None:
    # fixed-wing aircraft (speed is a state: a rejoining agent's transient cannot command a
    # negative speed, as a unicycle's may), killed once roughly localized; a 10-Hz tick
    # (0.1 s) leaves the agents slack on a loaded 2-core machine (the test suite runs beside
    # them, compiling: at 50 Hz and, with a cold compile cache, at 20 Hz, held late
    # commands stalled a follower before the kill). A short lock-step flight of the same
    # combination first compiles the world's and the agents' kernels: the realtime world
    # compiles its own integration kernels after the join, and with a cold cache (a suite
    # run after an edit of the loop) that stalled a follower at t = 0.9 s
    warm = slaft("fly", "paper-3d", "--set", "sim.t_end=0.3", "--set", "sim.control_dt=0.1",
                 *FAST, "--out", tmp_path / "warm")  # fmt: skip
    assert warm.returncode == 0, warm.stderr
    pr = _start_fly(tmp_path, "--set", "sim.t_end=16", "--realtime",
                    "--set", "sim.control_dt=0.1", name="paper-3d")  # fmt: skip
    kids = _wait_agents(pr, 5)
    time.sleep(9.0)  # start-up, then several seconds of flight
    victim = next(k for k in kids if alive(k))
    os.kill(victim, signal.SIGKILL)
    out, err = pr.communicate(timeout=90)
    assert pr.returncode == 0, [ln for ln in out.splitlines() if "│" not in ln]
    ds = xr.open_dataset(tmp_path / "out" / "result.nc")
    stats = json.loads(ds.attrs["runtime"])
    assert stats["mode"] == "realtime"
    assert len(stats["restarts"]) == 1, (stats, err[-3000:])
    agent, t_kill, t_back = stats["restarts"][0]
    assert 0 <= t_kill <= t_back < 16
    est = ds["estimate"].sel(agent=agent).values
    after = ds["time"].values > t_back + 0.3  # restarted and publishing again
    assert after.any(), (ds.attrs["status_message"], t_kill, t_back)
    assert np.isfinite(est[after]).all()
    assert np.ptp(est[after], axis=0).max() > 0  # it flies on: its estimate moves
    assert 0 <= stats["cmd_loss"] < 0.5
    assert stats["latency_ms_p50"] is not None and stats["tick_jitter_ms_p99"] is not None
    assert "restart" in out


@pytest.mark.slow
def test_zenoh_config_file_with_local_agents(tmp_path: Path) -> None:
    port = tr.free_port()
    conf = tmp_path / "world.json5"
    conf.write_text(
        f'{{ mode: "peer", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},\n'
        "  scouting: { multicast: { enabled: false } } }\n"
    )
    res = slaft("fly", "paper-2d", "--set", "sim.t_end=0.5", "--set", "sim.control_dt=0.02",
                *FAST, "--zenoh-config", conf, "--out", tmp_path / "out")  # fmt: skip
    assert res.returncode == 0, res.stderr
    ds = xr.open_dataset(tmp_path / "out" / "result.nc")
    assert np.isfinite(ds["estimate"].values).all()
    assert json.loads(ds.attrs["runtime"])["cmd_loss"] == 0.0


def test_messages_and_keys() -> None:
    body = np.array([1.5, -2.0, 3.25])
    tick, sent, rest = tr.decode(tr.encode(7, body, 4.0))
    assert tick == 7 and abs(sent - time.time()) < 5
    assert rest.tolist() == [1.5, -2.0, 3.25, 4.0]
    assert tr.key("r1", 4, "state") == "slaft/r1/agent/4/state"
    assert tr.key("r1", None, "cmd") == "slaft/r1/agent/*/cmd"
    conf = tr.config(listen=["tcp/0.0.0.0:7447", "tcp/10.0.0.1:7448"])
    assert tr.reachable_here(conf) == ["tcp/127.0.0.1:7447", "tcp/10.0.0.1:7448"]
    assert json.loads(conf.get_json("scouting"))["multicast"]["enabled"] is False


@pytest.mark.slow
def test_lockstep_event_and_short_last_period_equal_run(tmp_path: Path) -> None:
    # a collision mid-period stops both the same way; t_end 1.01 s leaves a last period of
    # one step (m = 2)
    for tag, extra in (("event", ["--set", "sim.safety_distance=18", "--set", "sim.t_end=1"]),
                       ("short", ["--set", "sim.t_end=1.01"])):  # fmt: skip
        sets = ["--set", "sim.control_dt=0.02", *extra, *FAST]
        ran = slaft("run", "paper-2d", *sets, "--out", tmp_path / f"run-{tag}", "--quiet")
        flown = slaft("fly", "paper-2d", *sets, "--out", tmp_path / f"fly-{tag}", "--quiet")
        assert ran.returncode == flown.returncode == (1 if tag == "event" else 0), flown.stderr
        a = xr.open_dataset(tmp_path / f"run-{tag}" / "result.nc")
        b = xr.open_dataset(tmp_path / f"fly-{tag}" / "result.nc")
        assert a.attrs["status_message"] == b.attrs["status_message"]
        for var in ("position", "estimate"):
            assert a[var].shape == b[var].shape
            assert np.array_equal(a[var].values, b[var].values, equal_nan=True), (tag, var)
