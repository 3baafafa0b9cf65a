"""Per-step cost of the compiled loop against a tight kernel of the same step (issue 25).

Run ``python benchmarks/bench_step.py`` (about 5 minutes warm; ``--quick``: about 2).  One
process; every figure is CPU seconds (``time.process_time``, all threads: the maneuver grid
of the next chunk is computed on a second thread), best of ``--repeat``, slaft and the
anchor timed alternately so a change of the machine's load hits both.

a. Each bundled scenario (its own plant, sensing, communication; the whole run): µs per
   RK4 step of slaft's runner (``engine._run_rk4``: maneuver grid, compiled loop, record),
   the same with the maneuver grid reused (the engine keeps a maneuver's grid from its second
   request on, for a sweep's blocks: every timed run here computes it again unless marked
   "reused"), and of ``tight_kernel.py`` on the scenario's stress edges, and the ratios.
b. ``circuit_formation(n)``, n = 10², 10³, 10⁴ (3-D, matrix plant, eq. SLAF_ori, one run):
   the same, per edge.
c. paper-2d and paper-3d against ``naive.py`` (a numpy RK4 loop, maneuver evaluated per
   stage): the speed-up per step.
d. Batch throughput: runs · steps per CPU second of 2-D batches of 1, 8 and 64 perturbed
   runs of the paper's 2-D study, and of a sweep's block (64 runs of paper-3d-realistic,
   seeds 0..63, its grid reused as by a grid point's later blocks), one thread.

Goals (issue 25): paper-3d ≤ 3× the tight kernel, 10⁴ agents ≤ 1.5×, paper-2d ≥ 100× naive.
docs/performance.md ("Per step") has the table and the profile.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# one core each: numpy's BLAS threads (naive.py's matrix products) would otherwise spin on
# the other core and count as CPU time of the baseline
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import tight_kernel
from _studies import perturbed_initial_2d, study_2d, study_3d
from naive import run_naive
from slaft.control import ControllerConfig
from slaft.formation import circuit_formation
from slaft.maneuver import AffineManeuver
from slaft.models.plants import PLANTS, is_stepping
from slaft.scenario import bundled_scenarios, load_scenario
from slaft.sim import InitialConditions, SimConfig, engine
from slaft.sim.status import ST_OK

GOALS = {"paper-3d": 3.0, 10_000: 1.5}


def _setup(f, man, plant, controller, ic, sim, sensor=None, comm=None, seeds=None):  # type: ignore[no-untyped-def]
    return engine._prepare(f, man, plant, None, controller, sensor, comm, ic, sim, seeds, None)


def _cpu(setup, reuse_grid: bool = False) -> float:  # type: ignore[no-untyped-def]
    """CPU seconds of one run of the engine's runner (it must end ok), the maneuver grid
    computed as a run computes it (on the runner's second thread, counted: CPU time of all
    threads); ``reuse_grid``: the grid kept from a previous run, as the later blocks of a
    sweep's grid point reuse it (docs/sweeps.md), i.e. the compiled loop and the record."""
    if not reuse_grid:
        engine._CHUNK_GRIDS.pop(setup.maneuver, None)
    t0 = time.process_time()
    out = engine._run_rk4(setup, None)
    cpu = time.process_time() - t0
    if not (out.status == ST_OK).all():
        raise RuntimeError(f"the run ended with status {out.status}")
    return cpu


def _side_by_side(setup, steps, f, repeat, reused=True):  # type: ignore[no-untyped-def]
    """(slaft, slaft with its grid reused, tight kernel) CPU seconds per step, best of
    ``repeat`` alternate rounds each (``reused`` False: no reused-grid rounds, NaN)."""
    _cpu(setup)  # compile or load
    E = np.asarray(f.stress_edges)
    w = np.asarray(f.stresses, dtype=float)
    best_s = best_l = best_t = np.inf
    for _ in range(repeat):
        best_s = min(best_s, _cpu(setup) / steps)
        best_t = min(best_t, tight_kernel.seconds_per_step(E, w, f.nominal, steps, repeat=1))
    if not reused:
        return best_s, np.nan, best_t
    _cpu(setup, reuse_grid=True)  # the engine keeps a grid from its second request on
    for _ in range(repeat):
        best_l = min(best_l, _cpu(setup, reuse_grid=True) / steps)
        best_t = min(best_t, tight_kernel.seconds_per_step(E, w, f.nominal, steps, repeat=1))
    return best_s, best_l, best_t


def bench_scenarios(repeat: int, t_end: float | None) -> None:
    print("== a. bundled scenarios: µs per step, slaft vs the tight kernel (CPU, best of "
          f"{repeat})")  # fmt: skip
    hdr = f"{'scenario':20s} {'agents':>6s} {'edges':>6s} {'steps':>6s} {'slaft':>9s} " \
          f"{'loop':>8s} {'tight':>8s} {'ratio':>6s} {'loop':>6s} {'goal':>5s}"  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for name in bundled_scenarios():
        over = ["sim.record_eigenvalues=false"] + ([f"sim.t_end={t_end}"] if t_end else [])
        scn = load_scenario(name, overrides=over)
        if is_stepping(PLANTS[scn.config.plant.kind]):
            continue
        setup = _setup(scn.formation, scn.maneuver, scn.config.plant, scn.controller,
                       scn.initial, scn.sim, scn.sensing, scn.communication)  # fmt: skip
        steps = scn.sim.n_steps
        s, lp, t = _side_by_side(setup, steps, scn.formation, repeat)
        goal = GOALS.get(name)
        print(f"{name:20s} {scn.formation.n:6d} {len(scn.formation.stress_edges):6d} "
              f"{steps:6d} {s * 1e6:8.2f}µ {lp * 1e6:7.2f}µ {t * 1e6:7.2f}µ {s / t:5.2f}x "
              f"{lp / t:5.2f}x {'' if goal is None else f'≤{goal:g}':>5s}")  # fmt: skip
    print("slaft = the whole runner per step (maneuver grid, targets, sensing, communication,")
    print("  estimator, controller, plant, events, record); loop = the same with the maneuver")
    print("  grid reused (as a sweep's later blocks reuse it); tight = tight_kernel.py on the")
    print("  stress edges. The goal is for slaft's figure (ratio).")
    print()


def bench_sizes(repeat: int, quick: bool) -> None:
    print("== b. circuit_formation(n), 3-D, matrix plant, one run: slaft vs the tight kernel")
    hdr = f"{'agents':>7s} {'edges':>7s} {'steps':>6s} {'slaft ns/edge':>14s} " \
          f"{'tight ns/edge':>14s} {'ratio':>6s} {'goal':>5s}"  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    dt = 0.005
    man = AffineManeuver(3, b0=(0.0, 0.0, 100.0), cruise_velocity=(15.0, 0.0, 0.0))
    for n in (100, 1000, 10_000):
        f = circuit_formation(n, 3, seed=1)
        ic = InitialConditions.from_target(f, man, position_std=0.3, estimate_std=0.5, seed=1)
        steps = max(50, int(2e5 // n)) // (2 if quick else 1)
        sim = SimConfig(t_end=steps * dt, dt=dt, record_interval=steps * dt, chunk_steps=steps,
                        record_eigenvalues=False)  # fmt: skip
        setup = _setup(f, man, "matrix", ControllerConfig(k_v=2.0), ic, sim)
        s, _, t = _side_by_side(setup, steps, f, repeat, reused=False)  # grid: < 0.1 %
        m = len(f.stress_edges)
        goal = GOALS.get(n)
        print(f"{n:7d} {m:7d} {steps:6d} {s / m * 1e9:14.1f} {t / m * 1e9:14.1f} "
              f"{s / t:5.2f}x {'' if goal is None else f'≤{goal:g}':>5s}")  # fmt: skip
    print()


def bench_naive(quick: bool, repeat: int) -> None:
    t_end = 10.0 if quick else 40.0
    print(f"== c. slaft vs naive.py (numpy RK4), t_end = {t_end:g} s, µs per step (CPU)")
    hdr = (f"{'study':9s} {'steps':>6s} {'slaft':>9s} {'naive':>10s} {'speed-up':>9s} "
           f"{'naive*':>10s} {'speed-up*':>10s} {'goal':>5s}")  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for mk in (study_2d, study_3d):
        st = mk(t_end=t_end)
        setup = _setup(st.formation, st.maneuver, st.plant, st.controller, st.initial, st.sim)
        _cpu(setup)
        s = min(_cpu(setup) for _ in range(repeat)) / st.sim.n_steps
        per = []
        for pre in (False, True):
            t0 = time.process_time()
            run_naive(st, precompute_maneuver=pre)
            per.append((time.process_time() - t0) / st.sim.n_steps)
        goal = "≥100*" if st.name == "paper-2d" else ""
        print(f"{st.name:9s} {st.sim.n_steps:6d} {s * 1e6:8.2f}µ {per[0] * 1e6:9.1f}µ "
              f"{per[0] / s:8.0f}x {per[1] * 1e6:9.1f}µ {per[1] / s:9.0f}x {goal:>5s}")  # fmt: skip
    print("naive = maneuver.evaluate([t]) per RK stage; naive* = the maneuver evaluated once,")
    print("  vectorised (the stronger baseline, the one the goal is for); numpy on one thread.")
    print()


def bench_batches(quick: bool) -> None:
    t_end = 10.0 if quick else 40.0
    print(f"== d. batch throughput, paper-2d perturbed, t_end = {t_end:g} s, one thread")
    hdr = f"{'runs':>5s} {'run·steps per CPU s':>20s} {'µs per run·step':>16s}"
    print(hdr)
    print("-" * len(hdr))
    numba.set_num_threads(1)
    st = study_2d(t_end=t_end)
    for B in (1, 8, 64):
        setup = _setup(st.formation, st.maneuver, st.plant, st.controller,
                       perturbed_initial_2d(B), st.sim)  # fmt: skip
        _cpu(setup)
        per = min(_cpu(setup) for _ in range(3)) / (B * st.sim.n_steps)
        print(f"{B:5d} {1 / per:20.3g} {per * 1e6:16.3f}")
    # a sweep's block: 64 runs of the realistic 3-D scenario, one random key per run
    over = [f"sim.t_end={t_end}", "sim.record_eigenvalues=false"]
    scn = load_scenario("paper-3d-realistic", overrides=over)
    ic = scn.initial
    batch = InitialConditions(*(None if x is None else np.repeat(x, 64, axis=0) for x in (
        ic.positions, ic.estimates, ic.headings, ic.speeds)))  # fmt: skip
    setup = _setup(scn.formation, scn.maneuver, scn.config.plant, scn.controller, batch,
                   scn.sim, scn.sensing, scn.communication, seeds=np.arange(64))  # fmt: skip
    _cpu(setup)
    per = min(_cpu(setup, reuse_grid=True) for _ in range(3)) / (64 * scn.sim.n_steps)
    print(f"{64:5d} {1 / per:20.3g} {per * 1e6:16.3f}  paper-3d-realistic (a sweep's block, "
          "grid reused)")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    ap.add_argument("--repeat", type=int, default=5, help="alternate rounds (default 5)")
    ap.add_argument("--only", default="abcd", help="sections to run, e.g. 'ab'")
    a = ap.parse_args()
    repeat = 2 if a.quick else a.repeat
    print(f"numba {numba.__version__}, numpy {np.__version__}, {os.cpu_count()} cores, load "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    if "a" in a.only:
        bench_scenarios(repeat, 30.0 if a.quick else None)
    if "b" in a.only:
        bench_sizes(repeat, a.quick)
    if "c" in a.only:
        bench_naive(a.quick, a.repeat)
    if "d" in a.only:
        bench_batches(a.quick)
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
