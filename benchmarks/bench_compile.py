"""The first-run compile of each bundled scenario's combination of components.

``python benchmarks/bench_compile.py [--rounds N] [--ref PATH] [--scenarios a,b]``: for each
bundled scenario, a fresh process with an empty cache (``SLAFT_CACHE_DIR`` and
``NUMBA_CACHE_DIR`` set to a new temporary folder) loads the scenario, sets ``sim.t_end = 1``
and times its first ``simulate()`` (CPU and wall seconds: numba's compile of the loop and
its kernels, plus a 1-s run and the result Dataset), then the same call again in the same
process (warm: the run alone).  With ``--ref`` a checkout of another slaft (e.g.
``git worktree add /tmp/ref main``) runs the same, alternately, round by round, and the
table shows both and their ratio.  The screen of ``slaft run`` prints the measured compile
of the combination it compiles; this benchmark is the one place its figures are quoted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = """
import sys, time
from slaft.scenario import load_scenario
scn = load_scenario({name!r}, ["sim.t_end=1"])
c0, t0 = time.process_time(), time.perf_counter()
scn.simulate()
cold = (time.process_time() - c0, time.perf_counter() - t0)
c0, t0 = time.process_time(), time.perf_counter()
scn.simulate()
warm = (time.process_time() - c0, time.perf_counter() - t0)
print(*cold, *warm)
"""


def first_run(name: str, src: Path | None) -> tuple[float, float, float, float]:
    """(cold CPU, cold wall, warm CPU, warm wall) of ``name`` in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp, SLAFT_CACHE_DIR=tmp)
        if src is not None:
            env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(src), env.get("PYTHONPATH")]))
        res = subprocess.run([sys.executable, "-c", _CHILD.format(name=name)], env=env,
                             capture_output=True, text=True, timeout=1800)  # fmt: skip
    if res.returncode != 0:
        raise SystemExit(f"{name}: {res.stderr[-1500:]}")
    a, b, c, d = (float(x) for x in res.stdout.split()[-4:])
    return a, b, c, d


def main(argv: list[str] | None = None) -> int:
    from slaft.scenario import bundled_scenarios

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=1, help="fresh processes per scenario")
    ap.add_argument("--ref", type=Path, help="another checkout, timed alternately")
    ap.add_argument("--scenarios", default=None, help="comma-separated (default: all bundled)")
    args = ap.parse_args(argv)
    names = args.scenarios.split(",") if args.scenarios else sorted(bundled_scenarios())
    src = None if args.ref is None else args.ref / "src"
    load = os.getloadavg()
    print(f"first run of each bundled scenario (sim.t_end = 1) from an empty cache, "
          f"{args.rounds} round(s); load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")  # fmt: skip
    hdr = f"{'scenario':22s} {'CPU min':>8s} {'CPU med':>8s} {'wall min':>9s} {'warm':>6s}"
    if src is not None:
        hdr += f" {'ref CPU min':>11s} {'ref med':>8s} {'ref warm':>8s} {'this/ref':>9s}"
    print(hdr)
    print("-" * len(hdr))
    for name in names:
        mine, ref = [], []
        for k in range(args.rounds):
            order = (None, src) if k % 2 == 0 else (src, None)
            for where in order if src is not None else (None,):
                (mine if where is None else ref).append(first_run(name, where))
        line = (f"{name:22s} {min(m[0] for m in mine):8.1f} "
                f"{statistics.median(m[0] for m in mine):8.1f} {min(m[1] for m in mine):9.1f} "
                f"{min(m[3] for m in mine):6.2f}")  # fmt: skip
        if ref:
            ratio = min(m[0] for m in mine) / min(r[0] for r in ref)
            line += (f" {min(r[0] for r in ref):11.1f} {statistics.median(r[0] for r in ref):8.1f}"
                     f" {min(r[3] for r in ref):8.2f} {ratio:9.3f}")  # fmt: skip
        print(line, flush=True)
    print("CPU / wall [s]: the first simulate() (compile + 1-s run + Dataset); warm: the "
          "second call in the same process (wall)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
