"""The effect of a sampled-data controller (``sim.control_dt``) on a bundled study.

``python benchmarks/bench_control_rate.py [SCENARIO] [--set KEY=VALUE ...]`` (default
paper-3d) runs the scenario as it is (the controller at every RK4 stage) and with the
controller at 50 Hz and 10 Hz (``sim.control_dt`` = 0.02 s and 0.1 s), and prints, per run,
the status and the summary's tracking and localization errors [m] (docs/clarifications.md,
"A sampled-data controller", quotes them).
"""

from __future__ import annotations

import argparse
import time

KEYS = (
    ("final_tracking_error", "final ‖p̃‖"),
    ("max_tracking_error", "max ‖p̃‖"),
    ("steady_tracking_rms", "steady p̃ rms"),
    ("final_localization_error", "final ‖δ‖"),
    ("steady_localization_rms", "steady δ rms"),
)


def main() -> None:
    from slaft.analysis import summarize
    from slaft.scenario import load_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="paper-3d")
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    args = ap.parse_args()
    print(f"{'controller':<14} {'status':<8} " + " ".join(f"{h:>14}" for _, h in KEYS)
          + "   wall [s]")  # fmt: skip
    for label, extra in (("continuous", []), ("50 Hz", ["sim.control_dt=0.02"]),
                         ("10 Hz", ["sim.control_dt=0.1"])):  # fmt: skip
        scn = load_scenario(args.scenario, [*args.overrides, *extra])
        t0 = time.perf_counter()
        ds = scn.simulate()
        wall = time.perf_counter() - t0
        s = summarize(ds, steady_window=scn.config.analysis.steady_window)
        vals = " ".join(f"{s[k]:14.3e}" if s[k] is not None else f"{'-':>14}" for k, _ in KEYS)
        print(f"{label:<14} {s['status']:<8} {vals}   {wall:8.2f}")


if __name__ == "__main__":
    main()
