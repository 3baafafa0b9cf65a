"""SLAFT inside a fixed-wing flight envelope: what the limits cost and where they break it.

Prints the tables of docs/robustness.md ("Flight envelope"):

1. paper-3d without and with the ``small-uav`` envelope (``paper-3d-envelope``): steady
   errors, time to localize and to track, saturation fractions;
2. the initial position offset (0-100 m, every follower displaced by that distance in its
   paper-3d direction) and
3. the length of the 60° rotation stage (20 s down to 0.1 s) that still converge, with the
   envelope and without;
4. the cost of the envelope per RK4 step (best of 7 interleaved runs, compiled), for the
   matrix and the 6-state plant.

    python benchmarks/bench_envelope.py
    python benchmarks/bench_envelope.py --only cost

"Converges" means: the run ends ``ok`` and its final tracking error is below the scenario's
``outputs.track_threshold`` (1 cm).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slaft.analysis import summarize
from slaft.errors import SlaftError
from slaft.scenario import Scenario, load_scenario, parse_scenario
from slaft.sim import InitialConditions, simulate

ON, OFF = "paper-3d-envelope", "paper-3d"
OFFSETS = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0)
ROLL_LENGTHS = (20.0, 10.0, 5.0, 2.0, 1.0, 0.5, 0.2, 0.1)
_STAGE = "t0 = 120.0\nt1 = 140.0"


def run(scn: Scenario, initial: InitialConditions | None = None) -> list[dict]:
    """Simulate ``scn`` (a batch if ``initial`` is batched); one summary per run, with
    ``stage_tracking_error``: the largest follower tracking error from t = 120 s on."""
    ds = simulate(
        scn.formation, scn.maneuver, initial or scn.initial, plant=scn.config.plant,
        controller=scn.controller, sim=scn.sim, sensor=scn.sensing,
        communication=scn.communication,
    )  # fmt: skip
    rows = summarize(ds, pe_condition=False)
    rows = rows if isinstance(rows, list) else [rows]
    late = ds["track_error"].sel(time=slice(120.0, None)).isel(agent=scn.formation.followers)
    late = late.max(("time", "agent")).values if late.sizes["time"] else np.full(len(rows), np.nan)
    for r, e in zip(rows, np.atleast_1d(late), strict=True):
        r["stage_tracking_error"] = float(e)
    return rows


def _fmt(v: float | None, spec: str = "9.3g") -> str:
    return f"{'never':>9}" if v is None else format(v, spec)


def _sat(row: dict) -> str:
    sat = row.get("saturation") or {}
    parts = [f"{k} {100 * v['fraction']:.2g}%" for k, v in sat.items() if v["fraction"] > 0]
    return ", ".join(parts) or "none"


def _st(row: dict) -> str:
    return row["status"] + (" tracked" if row["tracked"] else "")


def converged(row: dict) -> bool:
    return row["status"] == "ok" and bool(row["tracked"])


def compare() -> None:
    print("\n1. paper-3d without and with the small-uav envelope (full length, dt = 0.005 s)")
    print(f"  {'':10} {'track rms':>9} {'loc rms':>9} {'t_loc s':>9} {'t_track s':>9} "
          f"{'max trk m':>9}  saturated (fraction of follower-time)")  # fmt: skip
    for label, name in (("without", OFF), ("with", ON)):
        r = run(load_scenario(name))[0]
        print(f"  {label:10} {r['steady_tracking_rms']:9.3g} {r['steady_localization_rms']:9.3g} "
              f"{_fmt(r['t_localized'])} {_fmt(r['t_tracked'])} {r['max_tracking_error']:9.3g}"
              f"  {_sat(r)}", flush=True)  # fmt: skip


def offsets() -> None:
    print("\n2. initial position offset of every follower (paper-3d directions), 170 s")
    print(f"  {'offset m':>8}  {'without: status':>16} {'t_track s':>9}  "
          f"{'with: status':>13} {'t_track s':>9}  saturated (with)")  # fmt: skip
    rows = {}
    for name in (OFF, ON):
        scn = load_scenario(name)
        ini = scn.initial
        d0 = (
            ini.positions[0]
            - scn.maneuver.targets(scn.formation.nominal, [0.0])[0][0][scn.formation.followers]
        )
        unit = d0 / np.linalg.norm(d0, axis=1, keepdims=True)
        B = len(OFFSETS)
        p_star = ini.positions[0] - d0
        pos = np.stack([p_star + s * unit for s in OFFSETS])
        est = pos + (ini.estimates[0] - ini.positions[0])
        batch = InitialConditions(pos, est, np.repeat(ini.headings[:1], B, 0),
                                  np.repeat(ini.speeds[:1], B, 0))  # fmt: skip
        rows[name] = run(scn, batch)
    for k, s in enumerate(OFFSETS):
        a, b = rows[OFF][k], rows[ON][k]
        print(f"  {s:8g}  {_st(a):>16} {_fmt(a['t_tracked'])}  {_st(b):>13}"
              f" {_fmt(b['t_tracked'])}  {_sat(b)}", flush=True)  # fmt: skip
    largest = {}
    for name, rs in rows.items():
        ok = [converged(r) for r in rs]
        largest[name] = OFFSETS[ok.index(False) - 1] if False in ok else OFFSETS[-1]
        if not ok[0]:
            largest[name] = "none"
    print(
        f"  largest offset that converges (all smaller ones too): without "
        f"{largest[OFF]} m, with {largest[ON]} m"
    )


def rolls() -> None:
    print("\n3. length of the 60° rotation stage (starts at 120 s; 170 s runs); trk: the largest")
    print("   follower tracking error from 120 s on")
    print(f"  {'length s':>8}  {'without':>16} {'trk m':>9}  {'with':>16} {'trk m':>9}"
          "  saturated (with)")  # fmt: skip
    fastest: dict[str, float] = {}
    for length in ROLL_LENGTHS:
        out = {}
        for name in (OFF, ON):
            text = load_scenario(name).text
            assert _STAGE in text, "the rotation stage of paper-3d moved"
            text = text.replace(_STAGE, f"t0 = 120.0\nt1 = {120.0 + length}")
            try:
                r = run(parse_scenario(text, name=name))[0]
            except SlaftError as exc:  # e.g. a stage the maneuver checks refuse
                r = {"status": f"refused ({exc})"[:16], "tracked": False,
                     "stage_tracking_error": np.nan}  # fmt: skip
            out[name] = r
            if converged(r) and fastest.get(name, np.inf) > length:
                fastest[name] = length
        a, b = out[OFF], out[ON]
        print(f"  {length:8g}  {_st(a):>16} {a['stage_tracking_error']:9.3g}  {_st(b):>16}"
              f" {b['stage_tracking_error']:9.3g}  {_sat(b)}", flush=True)  # fmt: skip
    print(
        f"  shortest stage that converges: without {fastest.get(OFF, 'none')} s, "
        f"with {fastest.get(ON, 'none')} s"
    )


def cost() -> None:
    print("\n4. cost per RK4 step, 40 s of paper-3d (best of 7 interleaved runs, compiled)")
    common = ["sim.t_end=40", "sim.record_eigenvalues=false"]
    for plant in ("matrix", "sixstate"):
        scns = {label: load_scenario(name, [*common, f"plant.kind='{plant}'"])
                for label, name in (("without", OFF), ("with", ON))}  # fmt: skip
        best = {label: np.inf for label in scns}
        for scn in scns.values():
            run(scn)  # compile
        for _ in range(7):
            for label, scn in scns.items():
                t0 = time.perf_counter()
                simulate(scn.formation, scn.maneuver, scn.initial, plant=scn.config.plant,
                         controller=scn.controller, sim=scn.sim)  # fmt: skip
                best[label] = min(best[label], time.perf_counter() - t0)
        steps = scns["with"].sim.n_steps
        us = {k: 1e6 * v / steps for k, v in best.items()}
        print(
            f"  {plant:8}: without {us['without']:6.2f} µs/step, with {us['with']:6.2f} "
            f"µs/step ({best['with'] / best['without']:.2f}×)",
            flush=True,
        )


PARTS = {"compare": compare, "offsets": offsets, "rolls": rolls, "cost": cost}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(PARTS), help="comma-separated parts")
    args = ap.parse_args()
    print(f"bench_envelope: {ON} (small-uav envelope) against {OFF}")
    for part in args.only.split(","):
        PARTS[part]()


if __name__ == "__main__":
    main()
