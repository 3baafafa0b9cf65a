"""Speed of the slaft engine: vs a plain-numpy baseline, vs swarm size, batch throughput.

Run ``python benchmarks/bench_sim.py`` (about 5 minutes) or ``--quick`` (about 1 minute:
shorter runs, fewer repetitions).  Everything runs in one process on one machine, so the
numbers are comparable; the machine's load average is printed because other jobs skew them.

a. slaft vs ``naive.py`` on the paper's 2-D (dt 0.01) and 3-D (dt 0.005) studies, 170 s:
   wall times (slaft warm, best of 3; the first call and a cold JIT compile are reported
   separately), speed-up, and the largest position difference over the record.
b. time per RK4 step vs swarm size for a 3-D formation of 10², 10³, 10⁴ agents
   (``slaft.formation.circuit_formation``: a solver-free stress that satisfies Assumption 1);
   per-edge cost and the log-log slope of time vs edges.
c. throughput of 256 perturbed 2-D runs as one batch vs 256 single runs one after another,
   with the default record (L_Bff eigenvalues at every record step) and without them.
d. with ``--ref PATH`` (another checkout of slaft, e.g. ``git worktree add /tmp/ref 9c5facd``):
   the compiled loop of this checkout and of PATH side by side, in two worker processes
   timed alternately (``_step_worker.py``): µs per step of the 10⁴- and 10³-agent steps of b
   and of the two 170-s studies, µs per run-step of 2-D batches of 1, 8 and 64 runs (batch
   throughput), min and median of ``--repeats``, and the ratio.
e. ``--cold N``: CPU time of the first run of each combination (unicycle/slaft,
   matrix/slaft, and paper-3d-realistic's matrix/slaft/sampled/sampled) in a fresh process
   with an empty cache, N rounds (min, median); with ``--ref PATH`` alternately with that
   checkout, and the ratio of each round.

``--only abcde`` runs a subset of the sections (default: a, b, c; d with ``--ref``, e with
``--cold``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _studies import Study, perturbed_initial_2d, study_2d, study_3d
from naive import run_naive
from slaft.control import ControllerConfig
from slaft.formation import circuit_formation
from slaft.maneuver import AffineManeuver
from slaft.sim import InitialConditions, SimConfig, engine, simulate
from slaft.sim.status import ST_OK

HERE = Path(__file__).resolve().parent


def _sim(study: Study, initial: InitialConditions | None = None, sim: SimConfig | None = None):
    engine._CHUNK_GRIDS.pop(study.maneuver, None)  # a single run computes its grid (_one_run)
    return simulate(
        study.formation, study.maneuver, study.initial if initial is None else initial,
        plant=study.plant, controller=study.controller, sim=study.sim if sim is None else sim,
    )  # fmt: skip


def _best(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _one_run(setup):  # type: ignore[no-untyped-def]
    """The engine's runner as a single run: its maneuver grid computed (the engine keeps a
    maneuver's grid from its second request on, for a sweep's blocks)."""
    engine._CHUNK_GRIDS.pop(setup.maneuver, None)
    return engine._run_rk4(setup, None)


def hardware() -> None:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print("== machine")
    print(f"cpu: {cpu}; nproc = {os.cpu_count()}; numba threads = {numba.get_num_threads()}")
    print(f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}"
          f"; OPENBLAS_NUM_THREADS = "
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")  # fmt: skip
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print()


# ------------------------------------------------------------------------- a. vs naive
_COLD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {here!r})
    from _studies import study_2d, study_3d
    from slaft.scenario import load_scenario
    from slaft.sim import simulate

    def study_realistic(t_end):
        return load_scenario("paper-3d-realistic", overrides=[f"sim.t_end={{t_end}}"])

    out = []
    for mk in {studies}:
        s = mk(t_end=1.0)
        t0 = time.perf_counter()
        c0 = time.process_time()
        if mk is study_realistic:
            s.simulate()
        else:
            simulate(s.formation, s.maneuver, s.initial, plant=s.plant, controller=s.controller,
                     sim=s.sim)
        out += [time.perf_counter() - t0, time.process_time() - c0]
    print(*out)
    """
)


def cold_compile(
    studies: str = "(study_2d, study_3d)", src: Path | None = None
) -> list[float] | None:
    """First 1-s run of each study in a fresh process with an empty numba cache:
    (wall, CPU) seconds per study, in order; with ``src``, of the slaft found there."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, SLAFT_CACHE_DIR=tmp)
        if src is not None:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(src), env.get("PYTHONPATH")]))
        res = subprocess.run(
            [sys.executable, "-c", _COLD.format(here=str(HERE), studies=studies)],
            env=env, capture_output=True, text=True, timeout=900,
        )  # fmt: skip
    if res.returncode != 0:
        print(res.stderr[-2000:])
        return None
    return [float(x) for x in res.stdout.split()]


def bench_vs_naive(quick: bool) -> None:
    t_end = 30.0 if quick else 170.0
    print(f"== a. slaft vs plain-numpy baseline (benchmarks/naive.py), t_end = {t_end:g} s")
    cold = None if quick else cold_compile()
    rows = []
    for mk in (study_2d, study_3d):
        study = mk(t_end=t_end)
        t0 = time.perf_counter()
        _sim(study)
        first = time.perf_counter() - t0
        warm, ds = _best(lambda study=study: _sim(study), 3)
        assert ds.attrs["status"] == "ok", ds.attrs["status_message"]
        runner = float(ds.attrs["wall_time_s"])
        t0 = time.perf_counter()
        t_n, pos_n = run_naive(study)
        naive = time.perf_counter() - t0
        t0 = time.perf_counter()
        t_p, pos_p = run_naive(study, precompute_maneuver=True)
        naive_pre = time.perf_counter() - t0
        assert np.array_equal(t_n, ds.time.values) and np.array_equal(t_p, t_n)
        diff = float(np.abs(ds.position.values - pos_n).max())
        diff_p = float(np.abs(ds.position.values - pos_p).max())
        rows.append((study, first, warm, runner, naive, naive_pre, diff, diff_p))
    hdr = (f"{'study':9s} {'dt':>6s} {'steps':>6s} {'slaft warm':>11s} {'(loop only)':>11s} "
           f"{'naive':>8s} {'speed-up':>9s} {'naive*':>8s} {'speed-up*':>10s} "
           f"{'max |Δp| [m]':>13s}")  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for study, _first, warm, runner, naive, naive_pre, diff, diff_p in rows:
        print(f"{study.name:9s} {study.sim.dt:6g} {study.sim.n_steps:6d} {warm:10.3f}s "
              f"{runner:10.3f}s {naive:7.2f}s {naive / warm:8.0f}x {naive_pre:7.2f}s "
              f"{naive_pre / warm:9.0f}x {max(diff, diff_p):13.2e}")  # fmt: skip
    print("slaft warm = best of 3 simulate() calls, total (set-up, Assumption-1 check, maneuver")
    print("  grid, compiled RK4 loop, result Dataset incl. eig L_Bff per record); loop only =")
    print("  the runner part of it (ds.attrs['wall_time_s']: maneuver grid + compiled loop).")
    print("naive  = Python RK4 loop, numpy RHS, maneuver.evaluate([t]) per RK stage (one run).")
    print("naive* = the same with the maneuver evaluated once, vectorised (a stronger baseline).")
    print("max |Δp| = max over records, agents, axes of |p_slaft - p_naive| (either baseline).")
    firsts = ", ".join(f"{r[0].name} {r[1]:.3f} s" for r in rows)
    print(f"first simulate() call in this process (numba cache on disk warm): {firsts}")
    if cold is not None:
        print(
            f"cold JIT compile (fresh process, empty numba cache, 1-s runs): first 2-D run "
            f"{cold[0]:.1f} s, then first 3-D run {cold[2]:.1f} s (one compiled loop per "
            "combination of components: unicycle/slaft, then matrix/slaft)"
        )
    print()


# --------------------------------------------------------------- b. time vs swarm size
def bench_scaling(quick: bool) -> None:
    """Time per RK4 step of the compiled loop vs swarm size (3-D, one run).

    Formations: :func:`slaft.formation.circuit_formation` (valid stresses without an SDP).
    The set-up (with the Assumption 1 check: dense up to n = 1500, sparse Schur complement
    above) is the engine's own ``_prepare``; the step time is the engine's runner
    (``_run_rk4``: maneuver grid + compiled loop) divided by the number of steps.
    """
    print("== b. time per RK4 step vs swarm size (3-D, matrix plant, eq. SLAF_ori, 1 run)")
    sizes = (100, 1000, 10000)
    dt = 0.005
    man = AffineManeuver(3, b0=(0.0, 0.0, 100.0), cruise_velocity=(15.0, 0.0, 0.0))
    ctrl = ControllerConfig(k_v=2.0)
    rows = []
    for n in sizes:
        t0 = time.perf_counter()
        f = circuit_formation(n, 3, seed=1)
        t_build = time.perf_counter() - t0
        ic = InitialConditions.from_target(f, man, position_std=0.3, estimate_std=0.5, seed=1)
        steps = max(100, int(4e5 // n)) // (2 if quick else 1)
        sim = SimConfig(t_end=steps * dt, dt=dt, record_interval=steps * dt, chunk_steps=steps)
        t0 = time.perf_counter()
        setup = engine._prepare(f, man, "matrix", None, ctrl, None, None, ic, sim, None, None)
        t_prep = time.perf_counter() - t0
        reps = 2 if quick else (5 if n <= 1000 else 3)
        wall, out = _best(lambda setup=setup: _one_run(setup), reps)
        if not (out.status == ST_OK).all():
            raise RuntimeError(f"n = {n}: run ended with status {out.status}")
        rows.append((n, f.m, steps, wall / steps, t_build, t_prep))
    hdr = (f"{'agents':>7s} {'edges':>7s} {'steps':>6s} {'µs/step':>10s} "
           f"{'ns/edge/step':>13s} {'build [s]':>10s} {'set-up+check [s]':>17s}")  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for n, m, steps, per, tb, tp in rows:
        print(f"{n:7d} {m:7d} {steps:6d} {per * 1e6:10.1f} {per / m * 1e9:13.1f} {tb:10.2f} "
              f"{tp:17.2f}")  # fmt: skip
    m = np.array([r[1] for r in rows], float)
    per = np.array([r[3] for r in rows])
    slope = np.polyfit(np.log(m), np.log(per), 1)[0]
    slope_hi = np.log(per[-1] / per[-2]) / np.log(m[-1] / m[-2])
    print(f"log-log slope of time/step vs edges: {slope:.3f} (fit over all 3 sizes), "
          f"{slope_hi:.3f} (10³ -> 10⁴); target ≤ 1.1")  # fmt: skip
    print(f"µs/step: best of {reps} runs of the engine's runner (maneuver grid + compiled RK4:")
    print("  4 right-hand sides + event checks per step); formations from circuit_formation.")
    print()


# -------------------------------------------------------------------- c. batch throughput
def bench_throughput(quick: bool) -> None:
    B = 256
    t_end = 30.0 if quick else 170.0
    n_single = 16 if quick else 64
    study = study_2d(t_end=t_end)
    ic = perturbed_initial_2d(B, std=2.0, seed=0)
    print(f"== c. throughput: {B} perturbed 2-D runs (positions + N(0, 2 m), seed 0), "
          f"t_end = {t_end:g} s, dt = {study.sim.dt}")  # fmt: skip
    _sim(study, InitialConditions(ic.positions[:2], ic.estimates[:2], ic.headings[:2]))  # warm
    print(f"{'record':14s} {'mode':24s} {'wall [s]':>9s} {'runs/s':>8s} {'loop [s]':>9s} "
          f"{'other [s]':>10s}")  # fmt: skip
    for eig in (True, False):
        sim = study.sim.replace(record_eigenvalues=eig)
        t0 = time.perf_counter()
        ds = _sim(study, ic, sim)
        t_batch = time.perf_counter() - t0
        loop_batch = float(ds.attrs["wall_time_s"])
        status = ds["status"].values
        t0 = time.perf_counter()
        loop_single = 0.0
        max_diff = 0.0
        for b in range(n_single):
            one = InitialConditions(ic.positions[b], ic.estimates[b], ic.headings[b])
            dsb = _sim(study, one, sim)
            loop_single += float(dsb.attrs["wall_time_s"])
            if dsb.attrs["status"] == "ok" and status[b] == "ok":
                diff = np.abs(dsb.position.values - ds.position.isel(run=b).values).max()
                max_diff = max(max_diff, float(diff))
        t_single = (time.perf_counter() - t0) * B / n_single
        loop_single *= B / n_single
        label = "with eig L_Bff" if eig else "no eig"
        print(f"{label:14s} {'one batch of ' + str(B):24s} {t_batch:9.2f} {B / t_batch:8.1f} "
              f"{loop_batch:9.2f} {t_batch - loop_batch:10.2f}")  # fmt: skip
        print(f"{'':14s} {str(B) + ' single runs':24s} {t_single:9.2f} {B / t_single:8.1f} "
              f"{loop_single:9.2f} {t_single - loop_single:10.2f}")  # fmt: skip
        print(f"{'':14s} throughput ratio batch / single: {t_single / t_batch:.1f}x "
              f"(target ≥ 10x); loop-only {loop_single / loop_batch:.1f}x; "
              f"max |Δp| batch vs single {max_diff:.1e} m")  # fmt: skip
    vals, counts = np.unique(status, return_counts=True)
    print("batch run status: " + ", ".join(f"{v} {c}" for v, c in zip(vals, counts, strict=True)))
    print(
        f"single runs: {n_single} timed, extrapolated to {B}.  loop = runner time (maneuver "
        "grid + compiled RK4, runs innermost"
    )
    print(f"  and vectorised, blocks of runs on {numba.get_num_threads()} threads); other = "
          "set-up + result Dataset.")  # fmt: skip
    print()


# ------------------------------------------------------ d. side by side with a reference
class _Worker:
    """A ``_step_worker.py`` process timing the slaft of ``src`` (None: this checkout)."""

    def __init__(self, src: Path | None) -> None:
        env = dict(os.environ)
        if src is not None:
            env["PYTHONPATH"] = os.pathsep.join(
                [str(src)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
            )
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "_step_worker.py")], env=env, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
        )  # fmt: skip

    def ask(self, request: str) -> tuple[float, int]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(request + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker failed on {request!r} (exit {self.proc.wait()})")
        per, count = line.split()
        return float(per), int(count)

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


_REF_CASES = {
    "10k": ("scale 10000 100", "10⁴ agents, 3-D matrix"),
    "1k": ("scale 1000 400", "10³ agents"),
    "2d": ("study 2d", "paper-2d, 170 s"),
    "3d": ("study 3d", "paper-3d, 170 s"),
    "b1": ("batch 1 30", "batch of 1, 2-D, 30 s"),
    "b8": ("batch 8 30", "batch of 8 (per run-step)"),
    "b64": ("batch 64 30", "batch of 64 (per run-step)"),
}


def bench_reference(ref: Path, repeats: int, which: str = "10k,1k,2d,3d,b1,b8,b64") -> None:
    """This checkout's compiled loop and a reference checkout's, timed alternately."""
    src = ref / "src"
    if not (src / "slaft").is_dir():
        raise SystemExit(f"--ref {ref}: no src/slaft there")
    rev = subprocess.run(["git", "-C", str(ref), "log", "-1", "--format=%h %s"],
                         capture_output=True, text=True).stdout.strip()  # fmt: skip
    print(f"== d. compiled loop side by side: this checkout vs {ref} ({rev[:70]})")
    cases = [_REF_CASES[c] for c in which.split(",")]
    this, other = _Worker(None), _Worker(src)
    try:
        times: dict[str, tuple[list[float], list[float]]] = {}
        for req, _ in cases:
            this.ask(req)  # warm: compile or load, set up
            other.ask(req)
            a, b = [], []
            for rep in range(repeats):  # alternate who goes first
                first, second = (this, other) if rep % 2 == 0 else (other, this)
                x = first.ask(req)[0]
                y = second.ask(req)[0]
                a.append(x if first is this else y)
                b.append(y if first is this else x)
            times[req] = (a, b)
    finally:
        this.close()
        other.close()
    hdr = (f"{'case':24s} {'this min':>10s} {'ref min':>10s} {'this/ref':>9s} "
           f"{'this med':>10s} {'ref med':>10s} {'this/ref':>9s}  [µs/step]")  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for req, label in cases:
        a, b = times[req]
        print(f"{label:24s} {min(a) * 1e6:10.1f} {min(b) * 1e6:10.1f} {min(a) / min(b):9.3f} "
              f"{statistics.median(a) * 1e6:10.1f} {statistics.median(b) * 1e6:10.1f} "
              f"{statistics.median(a) / statistics.median(b):9.3f}")  # fmt: skip
    print(
        f"{repeats} alternating repeats each (engine runner: maneuver grid + compiled RK4, "
        "one run, after a warm-up call); target for 10⁴ agents: this/ref ≤ 1.10"
    )
    print()


# ------------------------------------------------------------------ e. cold compile CPU time
_COLD_CASES = (("2-D then 3-D", "(study_2d, study_3d)"), ("3-D alone", "(study_3d,)"),
               ("realistic alone", "(study_realistic,)"))  # fmt: skip
_COLD_LABELS = {
    "2-D then 3-D": ("unicycle/slaft (2-D) from an empty cache",
                     "matrix/slaft (3-D) next (law kernels cached)"),
    "3-D alone": ("matrix/slaft (3-D) from an empty cache",),
    "realistic alone": ("matrix/slaft/sampled/sampled (paper-3d-realistic) from an empty cache",),
}  # fmt: skip


def bench_cold(repeats: int, ref: Path | None = None) -> None:
    """CPU time of the first run of a combination in a fresh process with an empty cache;
    with ``ref``, that checkout's too, alternately (this, ref, this, ref, ...): the host's
    speed drifts, so only the per-round ratios compare."""
    src = None if ref is None else ref / "src"
    if src is not None and not (src / "slaft").is_dir():
        raise SystemExit(f"--ref {ref}: no src/slaft there")
    print(f"== e. cold start: first 1-s run of a combination, empty cache, {repeats} rounds"
          + ("" if ref is None else f", alternately with {ref}"))  # fmt: skip
    runs: dict[tuple[str, str], list[list[float]]] = {}
    for _ in range(repeats):
        for key, studies in _COLD_CASES:
            for who, where in (("this", None), ("ref", src)) if src else (("this", None),):
                load = os.getloadavg()[0]
                out = cold_compile(studies, where)
                if out is not None:
                    runs.setdefault((key, who), []).append([*out, load])
    for key, _ in _COLD_CASES:
        this = np.array(runs.get((key, "this"), []))
        if not this.size:
            continue
        other = np.array(runs.get((key, "ref"), []))
        for i, label in enumerate(_COLD_LABELS[key]):
            cpu = this[:, 2 * i + 1]
            line = f"{label}: CPU min {cpu.min():.1f} s, median {np.median(cpu):.1f} s"
            if other.size:
                rc = other[:, 2 * i + 1]
                n = min(cpu.size, rc.size)
                ratios = ", ".join(f"{x:.2f}" for x in cpu[:n] / rc[:n])
                line += (f"; ref min {rc.min():.1f} s, median {np.median(rc):.1f} s; "
                         f"this/ref per round {ratios}")  # fmt: skip
            print(line)
        loads = ", ".join(f"{x:.2f}" for x in this[:, -1])
        print(f"  (1-minute load average before each try: {loads})")
    print(
        "CPU = time.process_time() of the first simulate() call (compile + the 1-s run, "
        "~0.1 s); target ≤ 15 s"
    )
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    ap.add_argument("--ref", type=Path, help="another checkout to time side by side (d, e)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats of d (default 7)")
    ap.add_argument("--cases", default="10k,1k,2d,3d,b1,b8,b64",
                    help="cases of d (default: all)")  # fmt: skip
    ap.add_argument("--cold", type=int, default=0, metavar="N", help="cold starts of e")
    ap.add_argument("--only", default=None, help="sections to run, e.g. 'de'")
    args = ap.parse_args()
    only = args.only or ("abc" + ("d" if args.ref else "") + ("e" if args.cold else ""))
    t0 = time.perf_counter()
    hardware()
    if "a" in only:
        bench_vs_naive(args.quick)
    if "b" in only:
        bench_scaling(args.quick)
    if "c" in only:
        bench_throughput(args.quick)
    if "d" in only:
        if args.ref is None:
            raise SystemExit("section d needs --ref PATH")
        bench_reference(args.ref, args.repeats, args.cases)
    if "e" in only:
        bench_cold(max(args.cold, 1), args.ref)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"total benchmark time {time.perf_counter() - t0:.0f} s; load average at the end: "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; numba threading layer used: "
          f"{numba.threading_layer()}")  # fmt: skip


if __name__ == "__main__":
    main()
