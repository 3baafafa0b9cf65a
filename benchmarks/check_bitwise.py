"""Bit-for-bit check of the ideal results against another checkout of slaft.

``python benchmarks/check_bitwise.py write DIR`` (run with the *reference* checkout's
interpreter, e.g. main's) stores every result variable of the cases below as ``DIR/<case>.npz``;
``python benchmarks/check_bitwise.py compare DIR`` runs the same cases with this checkout and
prints, per case and variable, whether the arrays are identical (``np.array_equal``, NaN equal
to NaN).  It exits 1 if any differs.  The cases: every bundled scenario at full length, the
3-D study with the 6-state plant, and a batch of perturbed 2-D runs (the batched, threaded
path).  Only the public API is used, so any version of slaft runs it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def cases() -> dict[str, object]:
    from slaft.scenario import bundled_scenarios, load_scenario

    out: dict[str, object] = {}
    for name in sorted(bundled_scenarios()):
        out[name] = lambda name=name: load_scenario(name).simulate()
    out["paper-3d-sixstate"] = lambda: load_scenario("paper-3d", ["plant.kind=sixstate"]).simulate()
    out["paper-2d-perturbed-t40"] = lambda: load_scenario(
        "paper-2d", ["controller.scheme=perturbed", "sim.t_end=40"]
    ).simulate()

    def batch():
        from slaft.control import ControllerConfig
        from slaft.formation import paper_2d_formation
        from slaft.maneuver.plan import paper_2d_maneuver
        from slaft.sim import InitialConditions, SimConfig, simulate

        f, m = paper_2d_formation(), paper_2d_maneuver()
        ic = InitialConditions.from_target(
            f, m, position_std=3.0, estimate_std=5.0, seed=1, batch=19
        )
        return simulate(
            f, m, ic, controller=ControllerConfig(scheme="perturbed"),
            sim=SimConfig(t_end=30.0, dt=0.01),
        )  # fmt: skip

    out["batch-2d-perturbed"] = batch
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("write", "compare"):
        print(__doc__)
        return 2
    mode, where = argv[0], Path(argv[1])
    where.mkdir(parents=True, exist_ok=True)
    bad = 0
    for name, run in cases().items():
        if mode == "compare" and not (where / f"{name}.npz").is_file():
            print(f"{name}: no reference (not a case of the reference checkout)")
            continue
        ds = run()
        arrays = {k: np.asarray(v.values) for k, v in ds.data_vars.items()}
        arrays["time"] = ds["time"].values
        if mode == "write":
            np.savez(where / f"{name}.npz", **arrays)
            print(f"{name}: wrote {len(arrays)} arrays")
            continue
        ref = np.load(where / f"{name}.npz")
        diff = []
        for k in sorted(set(ref.files) | set(arrays)):
            if k not in arrays or k not in ref.files:
                diff.append(f"{k} (missing)")
                continue
            a, b = arrays[k], ref[k]
            same = a.shape == b.shape and (
                np.array_equal(a, b, equal_nan=True)
                if a.dtype.kind in "fc"
                else np.array_equal(a, b)
            )
            if not same:
                err = (
                    np.nanmax(np.abs(a - b))
                    if a.shape == b.shape and a.dtype.kind in "fc"
                    else "shape"
                )
                diff.append(f"{k} (max |Δ| {err})")
        bad += bool(diff)
        print(f"{name}: {'identical' if not diff else 'DIFFERS: ' + ', '.join(diff)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
