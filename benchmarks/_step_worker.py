"""Timing worker of ``bench_sim.py --ref``: times the compiled loop of whichever slaft is on
``sys.path`` (this checkout, or a reference checkout's ``src`` put first on ``PYTHONPATH``).

It reads requests from stdin, one a line, and answers each with one line on stdout:

- ``scale N STEPS``: the engine's runner (maneuver grid + compiled RK4) of the 3-D
  ``circuit_formation(N)`` with the matrix plant and eq. SLAF_ori, STEPS steps; answers
  ``<seconds per step> <edges>``.  The set-up (formation, Assumption 1 check) is done once
  per N and kept.
- ``study NAME``: the runner of the 170-s paper study ``2d`` or ``3d``; answers
  ``<seconds per step> <steps>``.
- ``batch B T_END``: the runner of B perturbed 2-D runs (the paper's 2-D study, ``T_END``
  s) as one batch; answers ``<seconds per run-step> <runs>`` (batch throughput).

Only interfaces that every version since the batched kernel has are used (``engine._prepare``
changed its arguments with the component seam; both forms are handled), so the same
worker times the pre-seam kernel and this checkout in the same benchmark run.
"""

from __future__ import annotations

import inspect
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _prepare(f, man, plant, ctrl, ic, sim):
    from slaft.sim import engine

    if len(inspect.signature(engine._prepare).parameters) == 7:  # before the seam
        return engine._prepare(f, man, plant, None, ctrl, ic, sim)
    return engine._prepare(f, man, plant, None, ctrl, None, None, ic, sim, None, None)


def _ok(out) -> bool:
    status = out.status if hasattr(out, "status") else out[3]
    return bool((np.asarray(status) == 0).all())


_SETUPS: dict = {}


def _scale_setup(n: int, steps: int):
    key = ("scale", n, steps)
    if key not in _SETUPS:
        from slaft.control import ControllerConfig
        from slaft.formation import circuit_formation
        from slaft.maneuver import AffineManeuver
        from slaft.sim import InitialConditions, SimConfig

        dt = 0.005
        man = AffineManeuver(3, b0=(0.0, 0.0, 100.0), cruise_velocity=(15.0, 0.0, 0.0))
        f = circuit_formation(n, 3, seed=1)
        ic = InitialConditions.from_target(f, man, position_std=0.3, estimate_std=0.5, seed=1)
        sim = SimConfig(t_end=steps * dt, dt=dt, record_interval=steps * dt, chunk_steps=steps)
        _SETUPS[key] = (_prepare(f, man, "matrix", ControllerConfig(k_v=2.0), ic, sim), f.m)
    return _SETUPS[key]


def _study_setup(name: str):
    key = ("study", name)
    if key not in _SETUPS:
        from _studies import study_2d, study_3d

        s = (study_2d if name == "2d" else study_3d)(t_end=170.0)
        _SETUPS[key] = (
            _prepare(s.formation, s.maneuver, s.plant, s.controller, s.initial, s.sim),
            s.sim.n_steps,
        )
    return _SETUPS[key]


def _batch_setup(batch: int, t_end: float):
    key = ("batch", batch, t_end)
    if key not in _SETUPS:
        from _studies import perturbed_initial_2d, study_2d

        s = study_2d(t_end=t_end)
        ic = perturbed_initial_2d(batch)
        _SETUPS[key] = (_prepare(s.formation, s.maneuver, s.plant, s.controller, ic, s.sim),
                        s.sim.n_steps * batch)  # fmt: skip
    return _SETUPS[key]


def _time(setup, steps: int) -> float:
    from slaft.sim import engine

    # a single run computes its maneuver grid: the engine keeps a maneuver's grid from its
    # second request on (for a sweep's blocks), so drop it (checkouts without it: nothing)
    getattr(engine, "_CHUNK_GRIDS", {}).pop(setup.maneuver, None)
    t0 = time.perf_counter()
    out = engine._run_rk4(setup, None)
    wall = time.perf_counter() - t0
    if not _ok(out):
        raise RuntimeError("run did not end ok")
    return wall / steps


def main() -> None:
    for line in sys.stdin:
        words = line.split()
        if not words:
            continue
        if words[0] == "scale":
            n, steps = int(words[1]), int(words[2])
            setup, m = _scale_setup(n, steps)
            print(f"{_time(setup, steps)!r} {m}", flush=True)
        elif words[0] == "batch":
            setup, runsteps = _batch_setup(int(words[1]), float(words[2]))
            print(f"{_time(setup, runsteps)!r} {words[1]}", flush=True)
        elif words[0] == "study":
            setup, steps = _study_setup(words[1])
            print(f"{_time(setup, steps)!r} {steps}", flush=True)
        else:
            raise SystemExit(f"unknown request {line!r}")


if __name__ == "__main__":
    main()
