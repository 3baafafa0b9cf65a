"""Size and time of the run outputs of slaft.viz: figures, HTML viewer, MCAP, video.

Run from the repository root: ``python benchmarks/bench_outputs.py [--quick]``.  Prints, for
the paper's 3-D study (170 s, 9 agents) and a synthetic 10-agent, 300 s result at 0.1 s
records (the size budget of ``slaft view``: <= 20 MB), the time to build and the size of each
output.  ``--quick`` skips the video.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

from slaft.formation import Formation
from slaft.scenario import load_scenario
from slaft.viz import mcap_bytes, save_figures, view_html, write_animation


def synthetic(n: int = 10, t_end: float = 300.0, dt: float = 0.1) -> xr.Dataset:
    """A helix-like 3-D result of n agents (only what the outputs read)."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    ang = 2 * np.pi * np.arange(n) / n
    r = np.stack([np.cos(ang), np.sin(ang), 0.3 * np.cos(2 * ang)], axis=1)
    edges = [[i, (i + 1) % n] for i in range(n)] + [[i, (i + 3) % n] for i in range(n)]
    leaders = [0, 1, 2, 5]
    f = Formation(r, edges, leaders)
    c = np.stack([15.0 * t, 20 * np.sin(t / 30), 100 + 5 * np.sin(t / 20)], axis=1)
    P = c[:, None, :] + 10.0 * r[None] * (1 + 0.2 * np.sin(t / 10))[:, None, None]
    V = np.gradient(P, t, axis=0)
    err = np.exp(-t / 10)[:, None] * np.ones(n)
    tn, ta, tna = ("time", "agent"), ("time",), ("time", "agent", "axis")
    return xr.Dataset(
        {"position": (tna, P), "estimate": (tna, P), "target": (tna, P), "velocity": (tna, V),
         "loc_error": (tn, err), "track_error": (tn, err), "thrust": (tn, err),
         "bank": (tn, err), "lift": (tn, err), "speed": (tn, np.linalg.norm(V, axis=-1)),
         "stage": (ta, np.zeros(t.size, int)), "is_leader": ("agent", f.is_leader.astype(int))},
        coords={"time": t, "agent": np.arange(n), "axis": ["x", "y", "z"]},
        attrs={"dimension": 3, "nominal": json.dumps(r.tolist()), "edges": json.dumps(edges),
               "leaders": json.dumps(leaders), "stresses": json.dumps([0.0] * len(edges)),
               "sensing": json.dumps([1] * len(edges)), "stage_names": '["cruise"]',
               "controller": '{"scheme": "slaft"}', "plant": "matrix", "status": "ok",
               "scenario_name": "synthetic-10x300"},
    )  # fmt: skip


def _row(what: str, seconds: float, nbytes: int) -> None:
    print(f"  {what:<32} {seconds:7.2f} s  {nbytes / 1e6:7.2f} MB")


def measure(label: str, ds: xr.Dataset, out: Path, video: bool) -> None:
    print(f"\n{label}: {ds.sizes['agent']} agents, {ds.sizes['time']} records, "
          f"t_end {float(ds.time[-1]):g} s")  # fmt: skip
    t0 = time.perf_counter()
    paths = save_figures(ds, out / "figures")
    _row(f"figures (PNG, {len(paths)} files)", time.perf_counter() - t0,
         sum(p.stat().st_size for p in paths))  # fmt: skip
    t0 = time.perf_counter()
    html = view_html(ds)
    _row("view.html (300 frames)", time.perf_counter() - t0, len(html.encode()))
    t0 = time.perf_counter()
    data = mcap_bytes(ds)
    _row("run.mcap (every record)", time.perf_counter() - t0, len(data))
    if video:
        t0 = time.perf_counter()
        path, frames = write_animation(ds, out / "formation.mp4")
        _row(f"formation.mp4 ({frames} frames)", time.perf_counter() - t0, path.stat().st_size)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the video")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}, nproc {os.cpu_count()}")
    with tempfile.TemporaryDirectory() as tmp:
        ds = load_scenario("paper-3d").simulate()
        ds.attrs["scenario_name"] = "paper-3d"
        measure("paper-3d (170 s)", ds, Path(tmp) / "a", not args.quick)
        measure("synthetic 10 agents x 300 s", synthetic(), Path(tmp) / "b", not args.quick)


if __name__ == "__main__":
    main()
