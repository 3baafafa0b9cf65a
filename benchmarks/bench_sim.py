"""Speed of the slaft engine: vs a plain-numpy baseline, vs swarm size, batch throughput.

Run ``python benchmarks/bench_sim.py`` (about 5 minutes) or ``--quick`` (about 1 minute:
shorter runs, fewer repetitions).  Everything runs in one process on one machine, so the
numbers are comparable; the machine's load average is printed because other jobs skew them.

a. slaft vs ``naive.py`` on the paper's 2-D (dt 0.01) and 3-D (dt 0.005) studies, 170 s:
   wall times (slaft warm, best of 3; the first call and a cold JIT compile are reported
   separately), speed-up, and the largest position difference over the record.
b. time per RK4 step vs swarm size for a 3-D formation of 10², 10³, 10⁴ agents (a jittered
   lattice with a solver-free equilibrium stress that satisfies Assumption 1), timed on the
   compiled kernel directly; per-edge cost and the log-log slope of time vs edges.
c. throughput of 256 perturbed 2-D runs as one batch vs 256 single runs one after another.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numba
import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _studies import Study, perturbed_initial_2d, study_2d, study_3d
from naive import run_naive
from slaft.control import ControllerConfig
from slaft.formation import Formation, check_assumption1
from slaft.maneuver.plan import AffineManeuver, paper_3d_maneuver
from slaft.sim import InitialConditions, SimConfig, simulate
from slaft.sim import kernel as K

HERE = Path(__file__).resolve().parent


def _sim(study: Study, initial: InitialConditions | None = None, sim: SimConfig | None = None):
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
    from slaft.sim import simulate
    out = []
    for mk in (study_2d, study_3d):
        s = mk(t_end=1.0)
        t0 = time.perf_counter()
        simulate(s.formation, s.maneuver, s.initial, plant=s.plant, controller=s.controller,
                 sim=s.sim)
        out.append(time.perf_counter() - t0)
    print(*out)
    """
)


def cold_compile() -> tuple[float, float] | None:
    """First 1-s run of each study in a fresh process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        res = subprocess.run(
            [sys.executable, "-c", _COLD.format(here=str(HERE))],
            env=env, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
    if res.returncode != 0:
        print(res.stderr[-2000:])
        return None
    a, b = (float(x) for x in res.stdout.split())
    return a, b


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
            f"cold JIT compile (fresh process, empty NUMBA_CACHE_DIR, 1-s runs): first 2-D "
            f"run {cold[0]:.1f} s, then first 3-D run {cold[1]:.1f} s (same compiled kernel)"
        )
    print()


# --------------------------------------------------------------- b. time vs swarm size
def _pick4(r: np.ndarray, cand: list[int], tol: float) -> list[int] | None:
    """Four points of ``cand`` (nearest first) that are affinely independent with margin."""
    sel: list[int] = []
    for c in cand:
        trial = [*sel, c]
        if len(trial) >= 2:
            sv = np.linalg.svd(r[trial[1:]] - r[trial[0]], compute_uv=False)
            if sv[-1] <= tol:
                continue
        sel = trial
        if len(sel) == 4:
            return sel
    return None


def lattice_formation(n: int, seed: int = 0, jitter: float = 0.15) -> Formation:
    """A 3-D formation of ``n`` agents with a valid sparse stress, no SDP.

    Points: a unit cubic lattice, jittered, ordered by i+j+k.  For 5 points in general
    position in R³ the affine dependence a (Σ a_k = 0, Σ a_k r_k = 0) gives an equilibrium
    stress with stress matrix a aᵀ ⪰ 0 (ϖ_kl = -a_k a_l).  Summing such terms keeps Ω ⪰ 0
    and the equilibrium.  (1) Each point k ≥ 4 gets one term with 4 nearby *earlier* points:
    a triangular structure, so rank Ω = n - 4 = n-d-1 exactly.  (2) Each point gets one more
    term with 4 random ones of its 12 nearest neighbours (conditioning: without it λ_min(Ω_ff)
    falls to ~1e-8 at n = 10³).  Leaders: the points nearest 4 corners of the lattice forming
    a tetrahedron, so they affinely span R³ and Ω_ff ≻ 0.  Edges connect near neighbours
    (about 10.6 per agent); all edges carry bearings.
    """
    L = int(np.ceil(n ** (1 / 3) - 1e-9))
    g = np.array(np.meshgrid(*[np.arange(L)] * 3, indexing="ij")).reshape(3, -1).T.astype(float)
    g = g[np.lexsort((g[:, 2], g[:, 1], g[:, 0], g.sum(1)))][:n]
    rng = np.random.default_rng(seed)
    r = g + jitter * rng.uniform(-1, 1, g.shape)
    tree = cKDTree(r)
    _, NB = tree.query(r, k=min(n, 60))
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []

    def add(idx: list[int]) -> None:
        a = np.linalg.svd(np.vstack([r[idx].T, np.ones(5)]))[2][-1]
        a /= np.linalg.norm(a)
        for x in range(5):
            for y in range(x + 1, 5):
                i, j = idx[x], idx[y]
                rows.append(min(i, j))
                cols.append(max(i, j))
                vals.append(-a[x] * a[y])

    for k in range(4, n):
        sel = _pick4(r, [int(c) for c in NB[k] if c < k], 0.2)
        if sel is None:
            raise RuntimeError(f"no affinely independent earlier neighbours for point {k}")
        add([*sel, k])
    for k in range(n):
        cand = [int(c) for c in NB[k][1:13]]
        rng.shuffle(cand)
        sel = _pick4(r, cand, 0.2)
        if sel is not None:
            add([*sel, k])
    key = np.array(rows) * n + np.array(cols)
    uk, inv = np.unique(key, return_inverse=True)
    w = np.bincount(inv, weights=vals)
    corners = np.array([[0, 0, 0], [L - 1, L - 1, 0], [L - 1, 0, L - 1], [0, L - 1, L - 1]], float)
    leaders = sorted({int(tree.query(c)[1]) for c in corners})
    return Formation(r, np.c_[uk // n, uk % n], leaders, w)


class KernelCase:
    """The compiled kernel's inputs for one 3-D run, built the way ``engine._prepare`` does
    (matrix plant, eq. SLAF_ori, full feedforward) but without the Assumption-1 check."""

    def __init__(self, f: Formation, man: AffineManeuver, ic: InitialConditions,
                 c: ControllerConfig, sim: SimConfig) -> None:  # fmt: skip
        mode = K.MODE_MATRIX
        B, nf, _d = ic.positions.shape
        X0 = np.zeros((B, nf, K.STATE_SIZE[mode]))
        X0[..., :3] = ic.positions
        pc = K.PHAT_COL[mode]
        X0[..., pc : pc + 3] = ic.estimates
        al, be = ic.headings[..., 0], ic.headings[..., 1]
        X0[..., 3] = np.cos(al) * np.cos(be)
        X0[..., 4] = np.cos(al) * np.sin(be)
        X0[..., 5] = np.sin(al)
        X0[..., 6] = ic.speeds
        self.X0 = X0
        w = f.require_stresses()
        sens, on = f.sensing_edges, w != 0
        cont = np.ascontiguousarray
        self.graph = (
            cont(f.nominal, dtype=float), f.is_leader.copy(), f.followers.copy(),
            cont(sens[:, 0]), cont(sens[:, 1]), cont(f.edges[on, 0]), cont(f.edges[on, 1]),
            cont(w[on], dtype=float), cont(f.edges[:, 0]), cont(f.edges[:, 1]),
        )  # fmt: skip
        par = np.zeros(K.N_PAR)
        par[K.P_KDELTA], par[K.P_KP], par[K.P_KV] = c.k_delta, c.k_p, c.k_v
        par[K.P_KSCALE], par[K.P_KDECAY] = c.kappa_scale, c.kappa_decay
        par[K.P_MASS], par[K.P_G], par[K.P_DRAG] = 10.0, 9.81, 0.01  # unused by matrix rates
        opt = np.zeros(K.N_OPT, dtype=np.int64)
        opt[K.O_MODE] = mode
        opt[K.O_SCHEME] = K.SCHEME_SLAFT
        opt[K.O_FF] = 0  # FF_FULL
        lim = np.array([sim.safety_distance, 3.0, np.sin(np.deg2rad(sim.alpha_max_deg))])
        self.par, self.opt, self.lim = par, opt, lim
        self.dt = sim.dt
        self.man = man

    def run(self, steps: int) -> tuple[float, np.ndarray]:
        """Time ``steps`` RK4 steps of the compiled kernel (one chunk, 2 records)."""
        st = self.man.evaluate(0.5 * self.dt * np.arange(2 * steps + 1))
        grid = tuple(np.ascontiguousarray(a) for a in (st.A, st.dA, st.ddA, st.b, st.db, st.ddb))
        X = self.X0.copy()
        B, nf, S = X.shape
        recX = np.full((B, 2, nf, S), np.nan)
        recU = np.full((B, 2, nf, 4), np.nan)
        status = np.zeros(B, dtype=np.int64)
        ev_t = np.full(B, np.nan)
        ev_i = np.full(B, -1, dtype=np.int64)
        ev_j = np.full(B, -1, dtype=np.int64)
        t0 = time.perf_counter()
        K.run_chunk(X, 0.0, self.dt, steps, 0, steps, True, *grid, *self.graph, self.par,
                    self.opt, self.lim, recX, recU, status, ev_t, ev_i, ev_j)  # fmt: skip
        wall = time.perf_counter() - t0
        if status[0] != K.ST_OK or not np.isfinite(X).all():
            raise RuntimeError(f"kernel run ended with status {status[0]}")
        return wall, X


def bench_scaling(quick: bool) -> None:
    print("== b. time per RK4 step vs swarm size (3-D, matrix plant, eq. SLAF_ori, 1 run)")
    sizes = (100, 1000, 10000)
    dt = 0.005
    man = paper_3d_maneuver()
    ctrl = ControllerConfig(k_v=2.0)
    rows = []
    for n in sizes:
        t0 = time.perf_counter()
        f = lattice_formation(n)
        t_build = time.perf_counter() - t0
        ic = InitialConditions.from_target(f, man, position_std=0.3, estimate_std=0.5, seed=1)
        steps = max(200, int(4e5 // n)) // (2 if quick else 1)
        sim = SimConfig(t_end=steps * dt, dt=dt, record_interval=steps * dt)
        case = KernelCase(f, man, ic, ctrl, sim)
        reps = 2 if quick else (5 if n <= 1000 else 3)
        wall, X = min((case.run(steps) for _ in range(reps)), key=lambda x: x[0])
        t_chk = t_sim = None
        ok = None
        if n <= 1000:
            t_chk, rep = _best(lambda f=f: check_assumption1(f), 3)
            ok = rep.ok
            t0 = time.perf_counter()
            ds = simulate(f, man, ic, plant="matrix", controller=ctrl, sim=sim)
            t_sim = (time.perf_counter() - t0, float(ds.attrs["wall_time_s"]))
            xk = X[0, :, :3]
            xs = ds.position.isel(time=-1).values[f.followers]
            assert np.abs(xk - xs).max() < 1e-9, "kernel timing run differs from simulate()"
        rows.append((n, f.m, steps, wall / steps, t_build, ok, t_chk, t_sim))
    hdr = (f"{'agents':>7s} {'edges':>7s} {'steps':>6s} {'µs/step':>10s} "
           f"{'ns/edge/step':>13s} {'Assumption 1':>13s} {'check [s]':>10s} "
           f"{'simulate() [s]':>15s} {'build [s]':>10s}")  # fmt: skip
    print(hdr)
    print("-" * len(hdr))
    for n, m, steps, per, tb, ok, tc, ts in rows:
        okc = "-" if ok is None else ("pass" if ok else "FAIL")
        tcs = "not run" if tc is None else f"{tc:.3f}"
        tss = "not run" if ts is None else f"{ts[0]:.2f} ({ts[1]:.2f})"
        print(f"{n:7d} {m:7d} {steps:6d} {per * 1e6:10.1f} {per / m * 1e9:13.1f} {okc:>13s} "
              f"{tcs:>10s} {tss:>15s} {tb:10.2f}")  # fmt: skip
    m = np.array([r[1] for r in rows], float)
    per = np.array([r[3] for r in rows])
    slope = np.polyfit(np.log(m), np.log(per), 1)[0]
    slope_hi = np.log(per[-1] / per[-2]) / np.log(m[-1] / m[-2])
    print(f"log-log slope of time/step vs edges: {slope:.3f} (fit over all 3 sizes), "
          f"{slope_hi:.3f} (10³ -> 10⁴); target ≤ 1.1")  # fmt: skip
    print("µs/step: best of 5 (10⁴: 3) runs of the compiled kernel (kernel.run_chunk: 4 RHS")
    print("  evaluations + event checks per step), inputs built as engine._prepare does, maneuver")
    print("  grid excluded.")
    print("simulate(): the same steps end to end, once (in parentheses: its runner part, maneuver")
    print("  grid + compiled loop); it includes the dense Assumption-1 check (check [s]: best of")
    print("  3 calls alone), which is")
    tc = rows[1][6]
    if tc is not None:
        print(f"  O(n³): {tc:.2f} s at n = 10³, so est. ~{tc * 1000 / 60:.0f} min and an 800 MB "
              "dense Ω at n = 10⁴ — not run there).")  # fmt: skip
    print()


# -------------------------------------------------------------------- c. batch throughput
def bench_throughput(quick: bool) -> None:
    B = 256
    t_end = 30.0 if quick else 170.0
    n_single = 16 if quick else B
    study = study_2d(t_end=t_end)
    ic = perturbed_initial_2d(B, std=2.0, seed=0)
    print(f"== c. throughput: {B} perturbed 2-D runs (positions + N(0, 2 m), seed 0), "
          f"t_end = {t_end:g} s, dt = {study.sim.dt}")  # fmt: skip
    _sim(study, InitialConditions(ic.positions[:2], ic.estimates[:2], ic.headings[:2]))  # warm
    t0 = time.perf_counter()
    ds = _sim(study, ic)
    t_batch = time.perf_counter() - t0
    loop_batch = float(ds.attrs["wall_time_s"])
    status = ds["status"].values
    t0 = time.perf_counter()
    loop_single = 0.0
    max_diff = 0.0
    for b in range(n_single):
        one = InitialConditions(ic.positions[b], ic.estimates[b], ic.headings[b])
        dsb = _sim(study, one)
        loop_single += float(dsb.attrs["wall_time_s"])
        if dsb.attrs["status"] == "ok" and status[b] == "ok":
            max_diff = max(
                max_diff, float(np.abs(dsb.position.values - ds.position.isel(run=b).values).max())
            )
    t_single = (time.perf_counter() - t0) * B / n_single
    loop_single *= B / n_single
    extra = "" if n_single == B else f" (timed {n_single}, extrapolated to {B})"
    print(f"{'mode':28s} {'wall [s]':>9s} {'runs/s':>8s} {'loop [s]':>9s} {'other [s]':>10s}")
    print(f"{'one batch of ' + str(B):28s} {t_batch:9.2f} {B / t_batch:8.1f} {loop_batch:9.2f} "
          f"{t_batch - loop_batch:10.2f}")  # fmt: skip
    print(f"{str(B) + ' single runs' + extra:28s} {t_single:9.2f} {B / t_single:8.1f} "
          f"{loop_single:9.2f} {t_single - loop_single:10.2f}")  # fmt: skip
    print(f"throughput ratio batch / single: {t_single / t_batch:.1f}x (target ≥ 10x); "
          f"loop-only ratio {loop_single / loop_batch:.1f}x")  # fmt: skip
    vals, counts = np.unique(status, return_counts=True)
    print("batch run status: " + ", ".join(f"{v} {c}" for v, c in zip(vals, counts, strict=True))
          + f"; max |Δp| batch vs single runs: {max_diff:.1e} m")  # fmt: skip
    print("loop = runner time (maneuver grid + compiled RK4, prange over runs on "
          f"{numba.get_num_threads()} threads); other = set-up + result Dataset (eig L_Bff per run"
          " and record).")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    hardware()
    bench_vs_naive(args.quick)
    bench_scaling(args.quick)
    bench_throughput(args.quick)
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(f"total benchmark time {time.perf_counter() - t0:.0f} s; load average at the end: "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; numba threading layer used: "
          f"{numba.threading_layer()}")  # fmt: skip


if __name__ == "__main__":
    main()
