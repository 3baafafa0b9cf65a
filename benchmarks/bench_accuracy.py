"""Accuracy figures quoted in docs/clarifications.md, measured with slaft itself.

Run: ``python benchmarks/bench_accuracy.py`` (about a minute).  Prints, for the paper-like
studies of docs/clarifications.md §9: the tracking error of each feedforward option (3-D)
and each heading feedforward (2-D), the perturbation scheme's convergence with and without
the extra estimator term, and Theorem 1's rate bound against the measured decay rate.
"""

from __future__ import annotations

import numpy as np

from slaft.analysis import summarize
from slaft.control import ControllerConfig
from slaft.formation import paper_2d_formation, paper_3d_formation
from slaft.maneuver.plan import paper_2d_maneuver, paper_3d_maneuver
from slaft.sim import InitialConditions, SimConfig, simulate

POS_OFFSET_3D = np.array([[5, -3, 2], [-4, 4, -2], [3, 3, 3], [-3, -5, 1], [2, -2, -4]], float)
EST_OFFSET_3D = np.array([[6, -3, 2], [-4, 5, -2], [3, 3, -5], [-3, -5, 4], [5, -2, -4]], float)


def worst(ds) -> tuple[float, float]:
    te = ds.track_error.max("agent").values
    k = int(np.argmax(te))
    return float(te[k]), float(ds.time.values[k])


def main() -> None:
    f3, m3 = paper_3d_formation(), paper_3d_maneuver()
    f2, m2 = paper_2d_formation(), paper_2d_maneuver()
    sim3 = SimConfig(t_end=170, dt=0.005, record_interval=0.1)
    sim2 = SimConfig(t_end=170, dt=0.01, record_interval=0.1)
    print("3-D study, started on target with exact estimates (docs/clarifications.md §2)")
    ic3 = InitialConditions.from_target(f3, m3)
    for ff in ("full", "paper", "none"):
        e, t = worst(simulate(f3, m3, ic3, controller=ControllerConfig(feedforward=ff), sim=sim3))
        print(f"  feedforward={ff:6s} max tracking error {e:.3e} m at t = {t:.1f} s")
    print("2-D study, started on target (docs/clarifications.md §5)")
    ic2 = InitialConditions.from_target(f2, m2)
    for hff in ("desired", "paper"):
        ds = simulate(f2, m2, ic2, controller=ControllerConfig(heading_feedforward=hff), sim=sim2)
        e, t = worst(ds)
        print(f"  heading_feedforward={hff:8s} max tracking error {e:.3e} m at t = {t:.1f} s")
    print("3-D study from offsets (docs/clarifications.md §6, §7): time until max ‖δ_i‖ < 1e-3 m")
    ic = InitialConditions.from_target(
        f3, m3, position_offset=POS_OFFSET_3D, estimate_offset=EST_OFFSET_3D
    )
    for label, ctrl in [
        ("slaft", ControllerConfig()),
        ("perturbed, extra term", ControllerConfig(scheme="perturbed")),
        (
            "perturbed, no extra term",
            ControllerConfig(scheme="perturbed", extra_estimator_term=False),
        ),
        ("perturbed, tanh(x/0.05)", ControllerConfig(scheme="perturbed", sign_epsilon=0.05)),
    ]:
        s = summarize(simulate(f3, m3, ic, controller=ctrl, sim=sim3))
        print(
            f"  {label:26s} t_localized {s['t_localized']:6.1f} s  t_tracked(1e-2) "
            f"{s['t_tracked']:6.1f} s  final ‖p̃‖ {s['final_tracking_error']:.1e} m"
        )
        if label == "slaft":
            print(
                f"  {'':26s} PE α({s['pe_window']:g} s) = {s['pe_alpha']:.3f}, "
                f"L_BM = {s['l_bm']:.3f}: Theorem 1 bound γ ≥ {s['rate_bound']:.2e} 1/s, "
                f"measured {s['measured_rate']:.2f} 1/s"
            )


if __name__ == "__main__":
    main()
