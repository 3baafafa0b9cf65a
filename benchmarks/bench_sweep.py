"""Throughput of ``slaft sweep``: in-process batched, a 2-worker LocalCluster, single runs.

Run ``python benchmarks/bench_sweep.py`` (about 5 minutes on 2 loaded cores) or with
``--runs 200`` for a shorter one.  The sweep: ``paper-3d-realistic`` (sampled, noisy,
delayed, lossy bearings and messages, the small-uav envelope) with ``sim.t_end=60``,
``controller.k_delta`` ∈ {0.5, 1, 2, 4} × runs/4 seeds, initial perturbation 2 m / 5 m,
blocks of ``DEFAULT_BLOCK_SIZE`` runs (64).  Printed:

a. in-process: the whole sweep through :func:`slaft.sweep.run_sweep` (one process,
   numba's threads), runs/s;
b. ``LocalCluster`` of 2 single-threaded workers (start-up included, and without it);
c. single runs: a few ``slaft run``-equivalent runs (scenario, ``simulate`` of one run,
   ``summarize``) timed in three groups, before a., between a. and b., after b. (the
   machine's speed drifts over minutes: a. is compared with the first two groups, b. with
   the last two), and extrapolated to the sweep's count; c'. real ``slaft run``
   processes (start-up, load, simulate, summarize, write the run directory);
d. the peak resident memory of this process during a. and of each worker process after
   a block of the default size.

The numbers depend on the machine's load (printed at the start).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numba

from slaft.analysis import summarize
from slaft.sim import InitialConditions
from slaft.sweep import load_sweep, run_sweep

SWEEP = """\
name = "bench"
scenario = "paper-3d-realistic"
seeds = {seeds}
set = ["sim.t_end=60", "outputs.figures=false"]
[[axes]]
key = "controller.k_delta"
values = [0.5, 1.0, 2.0, 4.0]
[initial_perturbation]
position_std = 2.0
estimate_std = 5.0
"""


def _peak_mb() -> float:
    """Peak resident memory of this process (VmHWM), MB.

    Not ``getrusage(...).ru_maxrss``: a worker process spawned by Dask (fork + exec) inherits
    its parent's maximum there, so every worker reported the parent's peak.
    """
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _reset_peak() -> None:
    """Reset this process's peak resident memory (Linux: ``5`` into ``clear_refs``), so
    that the next :func:`_peak_mb` is the peak since (not that of the runs before)."""
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")
    except OSError:  # not Linux, or not permitted: the peak since the start
        pass


def cli_runs(sweep_file: Path, n: int) -> float:
    """Median wall time of ``n`` ``slaft run`` processes of the sweep's first grid point."""
    import subprocess

    spec = load_sweep(sweep_file)
    point = spec.point(1)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(max(1, n)):
            sets = [*spec.sets, *point.overrides, f"sim.seed={k}"]
            exe = Path(sys.executable).with_name("slaft")  # the console script of this venv
            cmd = [str(exe), "run", spec.scenario, "--quiet", "--out", str(Path(tmp) / f"r{k}")]
            for item in sets:
                cmd += ["--set", item]
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
    return sorted(times)[len(times) // 2]


def single_runs(spec, n: int) -> list[float]:
    """Wall times of ``n`` ``slaft run``-equivalent runs (scenario, ``simulate`` of one run,
    ``summarize``) of the sweep's first grid point with the sweep's perturbations."""
    from slaft.sweep import perturbed_initial

    scn = spec.scenario_at(spec.point(1))
    ic = perturbed_initial(scn.initial, spec.run_seeds(0, n), spec)
    times = []
    for k in range(n):
        t0 = time.perf_counter()
        one = InitialConditions(ic.positions[k], ic.estimates[k], ic.headings[k],
                                ic.speeds[k])  # type: ignore[index]  # fmt: skip
        summarize(dataclasses.replace(scn, initial=one).simulate())
        times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="runs of the sweep (default 1000)")
    ap.add_argument("--singles", type=int, default=12,
                    help="single runs to time, in three groups (default 12)")  # fmt: skip
    ap.add_argument("--cli-only", action="store_true", help="only c'. (slaft run processes)")
    args = ap.parse_args()
    seeds = max(1, args.runs // 4)
    runs = 4 * seeds
    if args.cli_only:
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "bench.toml"
            f.write_text(SWEEP.format(seeds=seeds), encoding="utf-8")
            print(f"c'. `slaft run` processes: median {cli_runs(f, args.singles // 2):.2f} s/run")
        return
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, numba threads "
          f"{numba.get_num_threads()}, load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    print("scenario: paper-3d-realistic with sim.t_end=60")
    if runs != 1000:
        print(f"NOTE: reduced to {runs} runs (--runs); the issue's figure is for 1,000")
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "bench.toml"
        f.write_text(SWEEP.format(seeds=seeds), encoding="utf-8")
        spec = load_sweep(f)
        # warm the numba cache (a cold compile is not part of a sweep's throughput): blocks of
        # 16 runs compile the parallel loop the in-process sweep uses, blocks of 1 run the
        # serial one that single-threaded Dask workers and single runs use
        run_sweep(dataclasses.replace(spec, seeds=16), Path(tmp) / "warm")
        run_sweep(dataclasses.replace(spec, seeds=1), Path(tmp) / "warm1")
        # c. is timed in three groups, before a., between a. and b., after b.: the host's
        # speed drifts over minutes, so each sweep is compared with the single runs timed
        # next to it (its two neighbouring groups)
        group = max(1, args.singles // 3)
        early = single_runs(spec, group)

        _reset_peak()
        t0 = time.perf_counter()
        a = run_sweep(spec, Path(tmp) / "a")
        ta = time.perf_counter() - t0
        rate_a = a.runs_now / ta
        print(f"a. in-process, batched:      {a.runs_now} runs in {ta:7.1f} s = "
              f"{rate_a:7.2f} runs/s ({a.failures} not ok)")  # fmt: skip
        mem_a = _peak_mb()
        middle = single_runs(spec, group)

        up: list[float] = []
        t0 = time.perf_counter()
        b = run_sweep(spec, Path(tmp) / "b", workers=2,
                      on_cluster=lambda *_: up.append(time.perf_counter()))  # fmt: skip
        tb = time.perf_counter() - t0
        rate_b = b.runs_now / tb
        rate_b_run = b.runs_now / (time.perf_counter() - up[0]) if up else float("nan")
        print(f"b. LocalCluster, 2 workers:  {b.runs_now} runs in {tb:7.1f} s = "
              f"{rate_b:7.2f} runs/s incl. start-up, {rate_b_run:7.2f} runs/s after it "
              f"({rate_b / rate_a:.2f}x in-process)")  # fmt: skip

        late = single_runs(spec, group)

        def med(t: list[float]) -> float:
            return sorted(t)[len(t) // 2]

        per = med(early + middle + late)
        per_a, per_b = med(early + middle), med(middle + late)
        print(f"c. single runs:              median {per:.3f} s/run over {3 * group} "
              f"(before a. {med(early):.3f}, between a. and b. {med(middle):.3f}, after b. "
              f"{med(late):.3f}) = {1.0 / per:7.2f} runs/s -> {runs} runs in {runs * per:.0f} s "
              f"(extrapolated); in-process batched is {rate_a * per_a:.1f}x the single runs "
              f"next to it (median {per_a:.3f} s), the cluster {rate_b * per_b:.1f}x "
              f"(median {per_b:.3f} s)")  # fmt: skip
        per_cli = cli_runs(f, args.singles // 2)
        print(f"c'. `slaft run` processes:    median {per_cli:.2f} s/run over {args.singles // 2}"
              f" (a new process per run: start-up, load, simulate, summarize, write result.nc,"
              f" CSV, summary) -> in-process batched is {rate_a * per_cli:.1f}x, the cluster "
              f"{rate_b * per_cli:.1f}x")  # fmt: skip
        print(f"d. peak memory: in-process sweep {mem_a:.0f} MB (this process during a.); "
              f"per worker: see below")  # fmt: skip
        from slaft.sweep.run import DEFAULT_BLOCK_SIZE, _client, run_block
        from slaft.sweep.store import blocks

        # a fresh cluster, set up as run_sweep's (docs/sweeps.md, "Start-up"), measures one
        # block of the default size per worker
        bs = DEFAULT_BLOCK_SIZE
        with _client(2, None, None) as cli:
            blk = dataclasses.replace(spec, seeds=bs)
            futs = [cli.submit(run_block, blk, b, pure=False) for b in list(blocks(blk, bs))[:2]]
            cli.gather(futs)
            peaks = cli.run(_peak_mb)
        for w, mb in sorted(peaks.items()):
            print(f"   worker {w}: peak RSS {mb:.0f} MB after a block of {bs} runs")


if __name__ == "__main__":
    main()
