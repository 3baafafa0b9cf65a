"""Formation benchmarks: the stress-design SDP and the bearing-Laplacian assembly.

Run as ``python benchmarks/bench_formation.py [--threads N] [--quick]``; prints tables.

Stress SDP: wall time and achieved objective of :func:`slaft.formation.design.design_stress`
on random generic configurations (fixed seeds): 2-D Delaunay triangulations plus about
``n`` random extra edges, 3-D Delaunay tetrahedralisations plus ``n / 2`` extra edges, and
the paper's two cases. ``λ_min`` is the smallest nonzero eigenvalue of Ω with
``trace Ω = n - d - 1`` (so it is at most 1); ``λ_ff`` the smallest eigenvalue of Ω_ff of
the ``objective="follower"`` design with the first ``d + 1`` agents as leaders. The
built-in IPM is compared with cvxpy + Clarabel on the same (stress) formulation and on the
null-space formulation of the design notes, where those take reasonable time. The whole
run takes about 1-2 minutes on a 2-core machine (``--quick`` skips n = 200).

``--threads N`` sets the BLAS thread count before numpy loads (default 1: the design is
single-threaded by itself when threadpoolctl is installed; ``--threads 0`` leaves the
environment alone).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

_parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
_parser.add_argument("--threads", type=int, default=1, help="BLAS threads (0: leave as is)")
_parser.add_argument("--quick", action="store_true", help="skip n = 200")
ARGS = _parser.parse_args()
if ARGS.threads > 0:
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[_var] = str(ARGS.threads)

import numpy as np  # noqa: E402
from scipy.spatial import Delaunay  # noqa: E402

from slaft.errors import FormationError  # noqa: E402
from slaft.formation.design import design_stress  # noqa: E402

TOO_SLOW_S = 60.0  # a solve slower than this is reported as too slow
NULLSPACE_MAX_N = 30  # the null-space formulation (cvxpy + Clarabel) only up to this n
CLARABEL_MAX_N = 100  # the stress formulation through cvxpy + Clarabel: 2-D, up to this n


def delaunay_graph(n: int, d: int, extra: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Generic random points in the unit cube, Delaunay edges plus ``extra`` random edges."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(-1.0, 1.0, (n, d))
    simp = Delaunay(r).simplices
    pairs = np.concatenate([simp[:, [a, b]] for a in range(d + 1) for b in range(a + 1, d + 1)])
    pairs.sort(axis=1)
    edges = np.unique(pairs, axis=0)
    have = set(map(tuple, edges.tolist()))
    iu = np.column_stack(np.triu_indices(n, 1))
    rest = np.array([pq for pq in iu.tolist() if tuple(pq) not in have], dtype=np.int64)
    pick = rng.choice(len(rest), size=min(extra, len(rest)), replace=False)
    return r, np.concatenate([edges, rest[np.sort(pick)]])


def paper_2d() -> tuple[np.ndarray, np.ndarray]:
    a = np.deg2rad([60, 0, -60, -120, 180, 120])
    e = [[0, 1], [1, 2], [3, 4], [4, 5], [2, 3], [0, 5], [0, 2], [3, 5], [1, 4]]
    return np.column_stack([np.cos(a), np.sin(a)]), np.array(e)


def paper_3d() -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (1, -1) for y in (1, -1) for z in (1, -1)], float)
    r = np.vstack([corners, np.zeros(3)])
    iu = np.column_stack(np.triu_indices(8, 1))
    dist = (corners[iu[:, 0]] != corners[iu[:, 1]]).sum(axis=1)
    spokes = np.column_stack([np.arange(8), np.full(8, 8)])
    # Leaders (1,1,1), (1,-1,-1), (-1,1,-1), (-1,-1,1) are agents 0, 3, 5, 6; put them first.
    order = np.array([0, 3, 5, 6, 1, 2, 4, 7, 8])
    inv = np.argsort(order)
    edges = inv[np.concatenate([iu[dist == 1], spokes, iu[dist == 3]])]
    return r[order], edges


def timed(fn, *args, **kwargs):  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    try:
        out = fn(*args, **kwargs)
    except FormationError as exc:
        return None, time.perf_counter() - t0, str(exc)
    return out, time.perf_counter() - t0, ""


def bench_stress_sdp(quick: bool) -> None:
    sizes = [9, 30, 100] if quick else [9, 30, 100, 200]
    cases: list[tuple[str, int, np.ndarray, np.ndarray]] = [
        ("paper 2-D hexagon", 2, *paper_2d()),
        ("paper 3-D cube", 3, *paper_3d()),
    ]
    for n in sizes:
        cases.append((f"2-D Delaunay+{n}", 2, *delaunay_graph(n, 2, n, seed=100 + n)))
    for n in sizes:
        cases.append((f"3-D Delaunay+{n // 2}", 3, *delaunay_graph(n, 3, n // 2, seed=300 + n)))

    head = (
        f"{'case':<20} {'n':>4} {'m':>5} {'k':>4} {'K':>4} | {'ipm s':>7} {'λ_min':>8} "
        f"{'by':>5} | {'follower s':>10} {'λ_ff':>9} | {'clarabel s':>10} "
        f"{'nullspace s':>11}"
    )
    # Warm-up: imports of cvxpy and the solvers are not part of any timing.
    design_stress(*paper_2d(), solver="clarabel")
    print("Stress-design SDP (objective 'rank' unless noted; trace Ω = n-d-1)")
    print(head)
    print("-" * len(head))
    total = time.perf_counter()
    for name, d, r, e in cases:
        n = r.shape[0]
        leaders = list(range(d + 1))
        des, t_rank, err = timed(design_stress, r, e, leaders)
        if des is None:
            print(f"{name:<20} {n:>4} {len(e):>5}  design failed: {err}")
            continue
        flag = des.solver
        ff, t_ff, err_ff = timed(design_stress, r, e, leaders, objective="follower")
        ff_txt = f"{t_ff:>10.3f} {ff.lambda_min:>9.2e}" if ff else f"{'failed':>20}"
        if ff is None:
            print(f"  follower design of {name} failed: {err_ff}")
        cl_txt, ns_txt = f"{'-':>10}", f"{'-':>11}"
        others = []
        if n <= NULLSPACE_MAX_N or (d == 2 and n <= CLARABEL_MAX_N):
            cl, t_cl, _ = timed(design_stress, r, e, leaders, solver="clarabel")
            cl_txt = f"{t_cl:>10.3f}" if cl else f"{'failed':>10}"
            others.append(cl)
        if n <= NULLSPACE_MAX_N:
            ns, t_ns, _ = timed(design_stress, r, e, leaders, formulation="nullspace")
            ns_txt = f"{t_ns:>11.3f}" if ns else f"{'failed':>11}"
            others.append(ns)
        for other in others:
            if other is not None and abs(other.lambda_min - des.lambda_min) > 1e-6:
                ns_txt += " (!)"  # solvers disagree: would be a bug
        slow = "  TOO SLOW (> 60 s)" if max(t_rank, t_ff) > TOO_SLOW_S else ""
        print(
            f"{name:<20} {n:>4} {len(e):>5} {des.stress_space_dim:>4} {n - d - 1:>4} | "
            f"{t_rank:>7.3f} {des.lambda_min:>8.5f} {flag:>5} | {ff_txt} | {cl_txt} {ns_txt}"
            f"{slow}",
            flush=True,
        )
    print(f"total stress-SDP benchmark time: {time.perf_counter() - total:.1f} s")
    print(
        "columns: m edges, k stress-space dimension, K = n-d-1; 'ipm s' wall time of the\n"
        "default design, 'by' the solver that made it; 'follower s' and 'λ_ff' the same for\n"
        "objective='follower'; 'clarabel s' the stress formulation through cvxpy+Clarabel\n"
        f"(n <= {NULLSPACE_MAX_N}, and 2-D n <= {CLARABEL_MAX_N}); 'nullspace s' the U M Uᵀ "
        "formulation with\nnon-edge constraints through cvxpy+Clarabel "
        f"(n <= {NULLSPACE_MAX_N}). All agree with the IPM to 1e-6 or are marked (!)."
    )


def bench_bearing_laplacian(quick: bool) -> None:
    """Sparse bearing-Laplacian assembly L_B = H̄ᵀ Π H̄ for n = 10², 10³, 10⁴ (3-D).

    Graphs: :func:`slaft.formation.circuit_formation` (about 14 edges per agent), generic
    positions.  Time: best of several assemblies of the sparse L_B (bearings, projections,
    triplets, CSR).  The log-log
    slope of assembly time against edges should be about 1 (linear in edges).
    """
    from slaft.formation import bearing_laplacian, circuit_formation

    sizes = [100, 1000] if quick else [100, 1000, 10000]
    print("Bearing Laplacian (3-D, sparse CSR):")
    print(f"{'n':>7} {'edges':>8} {'dn':>7} {'nnz':>9} | {'assembly s':>10} {'ns/edge':>8}")
    ms, ts = [], []
    for n in sizes:
        f = circuit_formation(n, 3, seed=1)
        p = f.nominal
        reps = max(3, int(2e5 // f.m))
        best = np.inf
        for _ in range(reps):
            t0 = time.perf_counter()
            lb = bearing_laplacian(p, f.sensing_edges, sparse=True)
            best = min(best, time.perf_counter() - t0)
        ms.append(f.m)
        ts.append(best)
        print(f"{n:7d} {f.m:8d} {3 * n:7d} {lb.nnz:9d} | {best:10.4f} {best / f.m * 1e9:8.0f}")
    slope = np.polyfit(np.log(ms), np.log(ts), 1)[0]
    print(f"log-log slope of assembly time vs edges: {slope:.2f} (target: linear, about 1)")


def main() -> None:
    import scipy

    print(
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"{os.cpu_count()} CPUs, BLAS threads: "
        f"{os.environ.get('OPENBLAS_NUM_THREADS', 'default')}"
    )
    bench_stress_sdp(ARGS.quick)
    print()
    bench_bearing_laplacian(ARGS.quick)


if __name__ == "__main__":
    sys.exit(main())
