"""The ``slaft`` command line: ``run | check | design | plot | sweep | report | list | init |
schema``.

Every command that reads a scenario takes a path or the name of a bundled scenario and any
number of ``--set key.path=value`` overrides (the value is parsed as a TOML value; a bare word
is a string).  Exit codes: 0 success; 1 the run ended with an event (collision, stall, ...) or
a check failed; 2 bad input (any :class:`slaft.errors.SlaftError`, an unreadable or binary
file, an unusable output, a run above the cost limits) — reported as one line ``error: ...``
on stderr, without a traceback unless ``--debug`` is given; 3 a bug; 130 SIGINT; 143 SIGTERM.
``slaft run`` writes its run directory atomically under a lock (:mod:`slaft.rundir`).  See
``docs/cli.md``.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import hashlib
import json
import math
import os
import signal
import sys
import threading
import time
import uuid
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from . import __version__
from .errors import SlaftError

__all__ = ["app"]

app = typer.Typer(
    name="slaft",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,
    help="Bearing-based simultaneous localization and affine formation tracking (SLAFT) of "
    "fixed-wing UAV swarms: run, check and design scenarios.",
)

_STATE: dict[str, Any] = {"debug": False}

#: Keys of the summary printed by ``slaft run`` (label, unit).
_SUMMARY_ROWS = (
    ("status", "status", ""),
    ("verdict", "verdict (final errors)", ""),
    ("loc_threshold", "thresholds (localized / tracked)", "m"),
    ("final_localization_error", "final localization error", "m"),
    ("final_tracking_error", "final tracking error", "m"),
    ("max_tracking_error", "max tracking error", "m"),
    ("steady_tracking_rms", "steady tracking RMS (last steady_window)", "m"),
    ("steady_localization_rms", "steady localization RMS (last steady_window)", "m"),
    ("edge_availability", "bearing availability", ""),
    ("t_localized", "localized (error < loc_threshold) after", "s"),
    ("t_tracked", "on target (error < track_threshold) after", "s"),
    ("min_neighbor_distance", "min neighbour distance", "m"),
    ("pe_alpha", "PE α", ""),
    ("rate_bound", "Theorem 1 rate bound γ", "1/s"),
    ("measured_rate", "measured decay rate of ‖δ_f‖", "1/s"),
    ("wall_time_s", "simulation wall time", "s"),
    ("steps", "RK4 steps", ""),
)

#: Rows of the table a run without an estimator (``localization_skipped``) leaves out.
_LOCALIZATION_ROWS = ("final_localization_error", "steady_localization_rms", "t_localized",
                      "rate_bound", "measured_rate")  # fmt: skip

F = TypeVar("F", bound=Callable[..., Any])


# ------------------------------------------------------------------------------- plumbing
def _out() -> Console:
    return Console(highlight=False)


def _err() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _report_error(msg: object) -> None:
    _SIGNALS.reported = True
    _err().print(f"[bold red]error:[/] {escape(_one_line(msg))}")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread (a BaseException: no ``except Exception`` eats it)."""


class Interrupted(BaseException):
    """SIGINT, raised in the main thread instead of ``KeyboardInterrupt``: CPython marks a
    ``KeyboardInterrupt`` that ends a string ``exec``/``eval`` (dataclasses, namedtuples, ...
    made during a lazy import) as unhandled even when it is caught, and then ends a
    ``python -m`` process with -SIGINT whatever its exit code."""


class _Signals:
    """What SIGINT and SIGTERM do while a command runs (docs/cli.md, "Interruptions").

    Until the command's outcome is decided the first signal raises (:class:`Interrupted` or
    :class:`Terminated`) and the command reports it; from then on (``decided``: after that
    first signal, after an error, once ``slaft run`` starts to swap its results into place)
    a signal is only recorded, never raised, so no second exception can escape after the
    error line.  :func:`_settle` turns a recorded signal into the one line and the exit code.
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._hook: Callable[[Any], Any] = sys.unraisablehook
        self.decided = False
        self.received: int | None = None
        self.reported = False  # one line ``error: ...`` was printed
        self.completed: Path | None = None  # the run directory, once the new run is in place

    def handler(self, signum: int, frame: Any) -> None:
        if self.received is None:
            self.received = signum
        if not self.decided:
            self.decided = True
            raise Interrupted if signum == signal.SIGINT else Terminated

    def unraisable(self, info: Any) -> None:
        """``sys.unraisablehook``: the handler ran inside a weakref callback or ``__del__``,
        whose exceptions Python prints and drops.  The command goes on; the signal stays
        recorded (reported by :func:`_settle`) and the next signal raises again."""
        if isinstance(info.exc_value, Interrupted | Terminated):
            self.decided = False
            return
        if self.received is not None:
            # a finalizer of an object the signal's exception left half-built (e.g.
            # h5netcdf's File.__del__ before its __init__ set _closed): a consequence of the
            # interruption, which gets its one line; not a second report
            return
        self._hook(info)

    def install(self) -> dict[int, Any] | None:
        """Set the handlers (main thread only); the previous ones, or None if left alone."""
        previous: dict[int, Any] = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, self.handler)
        except ValueError:  # not the main thread
            for sig, h in previous.items():
                signal.signal(sig, h)
            return None
        self._hook, sys.unraisablehook = sys.unraisablehook, self.unraisable
        return previous

    def uninstall(self, previous: dict[int, Any] | None) -> None:
        """Restore what :meth:`install` replaced."""
        if previous is not None:
            for sig, h in previous.items():
                signal.signal(sig, h)
            sys.unraisablehook = self._hook


_SIGNALS = _Signals()


def _settle(code: int) -> int:
    """The exit code once the command is over: a signal observed and not yet reported is
    reported (one line) and gives 130 (SIGINT) or 143 (SIGTERM), also after the run completed
    (the message then says so); after an error line it changes nothing."""
    s = _SIGNALS
    s.decided = True
    if s.received is None or s.reported:
        return code
    what = "interrupted" if s.received == signal.SIGINT else "terminated (SIGTERM)"
    if s.completed is not None:
        what += f" after the run completed; its results are in {s.completed}"
    _report_error(what)
    return 130 if s.received == signal.SIGINT else 143


def _guard(fn: F) -> F:
    """Turn bad input into ``error: ...`` + exit 2 (``--debug`` re-raises); SIGINT -> 130,
    SIGTERM -> 143 (:class:`_Signals`); numpy's RuntimeWarnings (overflow in a diverging run,
    ...) are not shown: the run's status and the error messages say what happened."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        owned = signal.getsignal(signal.SIGINT) != _SIGNALS.handler  # not under main()
        if owned:
            _SIGNALS.reset()
        previous = _SIGNALS.install() if owned else None
        try:
            raise typer.Exit(_settle(_outcome(fn, args, kwargs)))
        finally:
            _SIGNALS.uninstall(previous)

    return wrapper  # type: ignore[return-value]


def _signal_in_chain(exc: BaseException) -> bool:
    """True if :class:`Interrupted` or :class:`Terminated` caused ``exc``: Python wraps an
    exception raised while it creates a class (``__set_name__`` of a descriptor, met in a
    lazy import) in a RuntimeError, so a signal arriving there surfaces as one."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, Interrupted | Terminated):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def _outcome(fn: Callable[..., Any], args: Any, kwargs: Any) -> int:
    """Run a command; its exit code, the error (if any) reported as one line."""
    try:
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                if not _STATE["debug"]:
                    warnings.simplefilter("ignore", RuntimeWarning)
                fn(*args, **kwargs)
                return 0
        finally:
            _SIGNALS.decided = True  # from here on a signal is recorded, never raised
    except typer.Exit as exc:
        return int(exc.exit_code)
    except typer.Abort:
        raise
    except (KeyboardInterrupt, Interrupted, Terminated) as exc:
        if _SIGNALS.received is None:  # raised by hand, not by a signal
            _SIGNALS.received = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        return 1  # _settle reports it: 130 / 143
    except (SlaftError, UnicodeDecodeError) as exc:
        if _STATE["debug"]:
            raise
        _report_error(exc)
        return 2
    except OSError as exc:
        if _STATE["debug"]:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        _report_error(f"{where}{exc.strerror or exc}")
        return 2
    except Exception as exc:
        if _SIGNALS.received is not None and _signal_in_chain(exc):
            return 1  # the signal, wrapped by Python (e.g. raised in a class's __set_name__)
        if _STATE["debug"]:
            raise
        _report_error(
            f"internal error ({type(exc).__name__}: {exc}); this is a bug in slaft - "
            "rerun with --debug for the traceback"
        )
        return 3


#: click's base exception as the typer in use has it (typer vendors click; its public
#: ``BadParameter`` is one): a command-line error, reported by :func:`main` as one line.
_CLICK_ERROR: type[Exception] = next(
    c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"
)


#: Thresholds of Python's cyclic garbage collector in the ``slaft`` process (:func:`entry`).
_GC_THRESHOLDS = (50_000, 20, 20)


def entry() -> None:
    """The ``slaft`` console script and ``python -m slaft``: :func:`main` in a process tuned
    for a command that allocates a million long-lived objects at start-up.

    A command's imports (numba's type system, xarray, pandas, matplotlib) create about 10⁶
    objects that live until the process ends; Python's cyclic collector traverses all of them
    again at each full collection while they are made, and once more at exit: about 0.4 s +
    0.3 s of a 2.9-s ``slaft run paper-2d`` (docs/performance.md, "Whole commands").  The
    young generation is collected every :data:`_GC_THRESHOLDS` [0] allocations instead of
    700 (cyclic garbage is still collected, later), and everything is frozen (``gc.freeze``)
    when the command has finished, so the interpreter's last collection skips it.  Called
    in-process, :func:`main` leaves the collector as it is.
    """
    gc.set_threshold(*_GC_THRESHOLDS)
    try:
        main()
    finally:
        gc.freeze()


def main(argv: list[str] | None = None) -> None:
    """The ``slaft`` program.  Its SIGINT/SIGTERM handlers are set before the command runs and
    are never removed: once the outcome is decided a late signal is recorded and reported
    (:func:`_settle`), then ignored while the interpreter exits (a Python handler is gone
    during finalisation, and a signal there would kill the process with -SIGINT)."""
    _SIGNALS.reset()
    _SIGNALS.install()
    code: Any = 0
    try:
        try:  # standalone_mode=False: a bad command line reaches here, for one line
            code = app(args=argv, prog_name="slaft", standalone_mode=False)
        except SystemExit as exc:
            code = exc.code
        except typer.Abort:
            _err().print("Aborted!")
            code = 1
        except _CLICK_ERROR as exc:  # a bad command line (a usage error), or click's own
            ctx = getattr(exc, "ctx", None)
            where = ctx.command_path if ctx is not None else "slaft"
            _report_error(f"{exc.format_message()} (see {where} --help)")
            code = exc.exit_code
        finally:
            _SIGNALS.decided = True
    except (Interrupted, Terminated):  # before a command started (parsing the command line)
        code = 1  # _settle reports it: 130 / 143
    if not isinstance(code, int | str | None):  # a command's return value: it succeeded
        code = 0
    if code is None:
        code = 0
    if isinstance(code, int):
        code = _settle(code)
    for sig in (signal.SIGINT, signal.SIGTERM):  # the outcome is decided
        signal.signal(sig, signal.SIG_IGN)
    sys.exit(code)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"slaft {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an error.")] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """slaft: bearing-based SLAFT of fixed-wing UAV swarms."""
    _STATE["debug"] = debug


def _json_ready(x: Any) -> Any:
    """Replace NaN/inf by None and numpy scalars by Python ones (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): _json_ready(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_ready(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    return x


def _dumps(obj: Any, indent: int = 0) -> str:
    """JSON, indented, with lists of numbers (and lists of such lists) on one line."""
    obj = _json_ready(obj) if indent == 0 else obj

    def flat(x: Any) -> bool:
        return not isinstance(x, dict | list) or (
            isinstance(x, list) and all(not isinstance(v, dict | list) for v in x)
        )

    pad, inner = "  " * indent, "  " * (indent + 1)
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(k)}: {_dumps(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(obj, list) and obj and not all(flat(v) for v in obj):
        items = [f"{inner}{_dumps(v, indent + 1)}" for v in obj]
        return "[\n" + ",\n".join(items) + f"\n{pad}]"
    return json.dumps(obj, ensure_ascii=False, allow_nan=False)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


Scenario_ = Annotated[
    str,
    typer.Argument(
        metavar="SCENARIO", help="Scenario file, or the name of a bundled scenario (slaft list)."
    ),
]
Sets = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        "-s",
        metavar="KEY=VALUE",
        help="Override a key before validation, e.g. --set sim.t_end=20 (VALUE is a TOML "
        "value; a bare word is a string). Repeatable.",
    ),
]


def _load(scenario: str, sets: list[str] | None, **kw: Any) -> Any:
    from .scenario import load_scenario

    return load_scenario(scenario, sets or (), **kw)


# ------------------------------------------------------------------------------- run
#: Seconds between two progress lines when stderr is not a terminal.
PROGRESS_EVERY_S = 5.0


def _plain_progress(name: str, t_end: float) -> Callable[[int, int], None]:
    """Progress as a plain line every PROGRESS_EVERY_S seconds (stderr is not a terminal).

    The rate is measured from the first report on, so the compile before it (the first
    chunk's call compiles the loop) does not inflate the ETA."""
    first: list[tuple[float, int]] = []
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if not first:
            first.append((now, done))
            last[0] = now
            return
        if now - last[0] < PROGRESS_EVERY_S or done >= total:
            return
        last[0] = now
        print(f"simulating {name}: {_progress_text(done, total, now, first[0], t_end)}",
              file=sys.stderr, flush=True)  # fmt: skip

    return progress


def _eta_text(done: int, total: int, now: float, ref: tuple[float, int]) -> str:
    """``ETA 3 s`` at the rate since ``ref`` (time, done): the work before the first report
    (a compile, a setup) does not count.

    >>> _eta_text(60, 100, 12.0, (10.0, 20))
    'ETA 2 s'
    >>> _eta_text(20, 100, 12.0, (10.0, 20))
    'ETA unknown'
    """
    rate = (done - ref[1]) / max(now - ref[0], 1e-9)
    eta = (total - done) / rate if rate > 0 else math.inf
    return f"ETA {eta:.0f} s" if math.isfinite(eta) else "ETA unknown"


def _progress_text(done: int, total: int, now: float, ref: tuple[float, int],
                   t_end: float) -> str:  # fmt: skip
    """``42% (t = 71.4 of 170 s), ETA 3 s``: the ETA at the rate since ``ref`` (time, done).

    >>> _progress_text(60, 100, 12.0, (10.0, 20), 170.0)
    '60% (t = 102 of 170 s), ETA 2 s'
    """
    frac = done / max(total, 1)
    eta = _eta_text(done, total, now, ref)
    return f"{100 * frac:.0f}% (t = {frac * t_end:.4g} of {t_end:g} s), {eta}"


def _count_progress(label: str, unit: str) -> Callable[[int, int], None]:
    """Progress of ``done`` of ``total`` ``unit`` on stderr, the ETA from the first report on:
    a terminal gets one transient line, rewritten (cleared at the end); otherwise a plain
    line every PROGRESS_EVERY_S seconds (``slaft animate``: frames)."""
    console = Console(stderr=True)
    first: list[tuple[float, int]] = []
    last = [-math.inf]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if not first:
            first.append((now, done))
        text = (f"{label}: {done} of {total} {unit} ({100 * done / max(total, 1):.0f}%), "
                f"{_eta_text(done, total, now, first[0])}")  # fmt: skip
        if console.is_terminal:
            console.file.write("\r\x1b[2K" + ("" if done >= total else text))
            console.file.flush()
        elif now - last[0] >= PROGRESS_EVERY_S and done < total:
            last[0] = now
            print(text, file=sys.stderr, flush=True)

    return progress


def _simulate(scn: Any, quiet: bool,
              runner: Callable[..., Any] | None = None) -> Any:  # fmt: skip
    """Run ``runner(progress=...)`` (default ``scn.simulate``) with a progress bar."""
    console = Console(stderr=True)
    runner = scn.simulate if runner is None else runner
    from .sim import compile as _compile

    # the compile notice and the compile's measured time, on stderr (none with --quiet)
    _compile.NOTICE[0] = None if quiet else (lambda text: console.print(text, soft_wrap=True,
                                                                        markup=False))  # fmt: skip
    if quiet:
        return runner()
    if not console.is_terminal:
        return runner(progress=_plain_progress(scn.name, scn.sim.t_end))
    from rich.progress import (
        BarColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=True) as prog:
        label = f"simulating {escape(scn.name)}"
        task = prog.add_task(label, total=scn.sim.n_steps)
        started = [False]

        def progress(done: int, total: int) -> None:
            if not started[0]:  # the rate (and the ETA) from here: the compile is over
                started[0] = True
                prog.reset(task, total=total, completed=done, description=label)
                return
            prog.update(task, completed=done, total=total)

        return runner(progress=progress)


@contextlib.contextmanager
def _working(label: str) -> Iterator[None]:
    """Say that ``label`` is still running: a spinner on a terminal, otherwise a plain line on
    stderr every PROGRESS_EVERY_S seconds (nothing for work shorter than that)."""
    console = Console(stderr=True)
    if console.is_terminal:
        with console.status(escape(label)):
            yield
        return
    done = threading.Event()
    start = time.monotonic()

    def tick() -> None:
        while not done.wait(PROGRESS_EVERY_S):
            print(f"{label}: {time.monotonic() - start:.0f} s", file=sys.stderr, flush=True)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _figure_progress(quiet: bool) -> Callable[[str | None, int, int], None] | None:
    """Progress of :func:`slaft.viz.save_figures` on stderr: the figure being drawn (a
    terminal: one transient line, rewritten; otherwise the first figure and then a plain line
    every PROGRESS_EVERY_S seconds)."""
    if quiet:
        return None
    console = Console(stderr=True)
    last = [-math.inf]
    start = time.monotonic()

    def progress(name: str | None, k: int, total: int) -> None:
        now = time.monotonic()
        if console.is_terminal:
            text = "" if name is None else f"writing figures: {name} ({k + 1} of {total})"
            console.file.write(f"\r\x1b[2K{text}")
            console.file.flush()
            return
        if name is None:
            if now - start >= PROGRESS_EVERY_S:
                print(f"wrote {total} figures in {now - start:.1f} s", file=sys.stderr,
                      flush=True)  # fmt: skip
            return
        if now - last[0] >= PROGRESS_EVERY_S:
            last[0] = now
            print(f"writing figures: {name} ({k + 1} of {total})", file=sys.stderr, flush=True)

    return progress


def _figures(
    ds: Any,
    folder: Path,
    formats: tuple[str, ...] = ("png",),
    progress: Callable[[str | None, int, int], None] | None = None,
) -> tuple[list[Path], str | None]:
    """Draw the figures with :func:`slaft.viz.save_figures`; (paths, reason if skipped)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        from .viz import save_figures  # type: ignore[attr-defined]
    except ImportError as exc:
        return [], f"slaft.viz.save_figures is not available ({exc})"
    from .errors import OutputError

    try:
        paths = save_figures(ds, folder, formats=formats, progress=progress)
    except (OSError, OutputError):
        raise  # disk full, permissions, a link: a failed output, not a drawing problem
    except Exception as exc:
        if _STATE["debug"]:
            raise
        return [], f"drawing failed ({type(exc).__name__}: {_one_line(exc)})"
    return [Path(p) for p in paths], None


#: Input / state variables copied into ``trajectories.csv`` (variable, column: unit in the name
#: where it is an angle; otherwise the NetCDF variable's SI unit).
CSV_INPUTS = (
    ("speed_command", "speed_command"), ("turn_rate", "turn_rate_rad_s"),
    ("heading", "heading_rad"), ("flight_path_angle", "flight_path_angle_rad"),
    ("heading_angle", "heading_angle_rad"), ("thrust", "thrust"), ("lift", "lift"),
    ("bank", "bank_rad"), ("load_factor", "load_factor"), ("tau", "tau"),
)  # fmt: skip


def write_trajectories_csv(ds: Any, path: Path) -> None:
    """Long-format CSV of a single-run result: one row per (time, agent).

    Columns: ``time, agent, leader, stage, x, y[, z], est_x, est_y[, est_z], target_x, ...,
    loc_error, track_error, speed`` (without ``est_*`` and ``loc_error`` for a controller
    without an estimator) and the inputs of the run (:data:`CSV_INPUTS`), in SI
    units like the NetCDF file; angle columns are in radians and say so (``bank_rad``,
    ``turn_rate_rad_s``).  ``stage`` indexes the result's ``stage_names``.
    """
    t = ds["time"].values
    n = ds.sizes["agent"]
    axes = [str(a) for a in ds["axis"].values]
    d = len(axes)
    T = t.size
    cols = [np.repeat(t, n), np.tile(np.arange(n), T), np.tile(ds["is_leader"].values, T)]
    names = ["time", "agent", "leader"]
    fmts = ["%.10g", "%d", "%d"]
    if "stage" in ds:
        cols.append(np.repeat(ds["stage"].values, n))
        names.append("stage")
        fmts.append("%d")
    for var, prefix in (("position", ""), ("estimate", "est_"), ("target", "target_")):
        if var not in ds:  # no estimate: a controller without an estimator
            continue
        vals = ds[var].values.reshape(T * n, d)
        for k, a in enumerate(axes):
            cols.append(vals[:, k])
            names.append(f"{prefix}{a}")
            fmts.append("%.12g")
    for var in ("loc_error", "track_error", "speed"):
        if var not in ds:
            continue
        cols.append(ds[var].values.reshape(-1))
        names.append(var)
        fmts.append("%.6e")
    for var, column in CSV_INPUTS:
        if var in ds:
            cols.append(ds[var].values.reshape(-1))
            names.append(column)
            fmts.append("%.9e")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="",
               fmt=fmts)  # fmt: skip


def _time_decimals(record_interval: float) -> int:
    """Decimals that print a record time exactly (0.1 s records: 1 decimal)."""
    for k in range(10):
        if abs(round(record_interval * 10**k) - record_interval * 10**k) < 1e-6:
            return k
    return 10


def _summary_table(name: str, summary: dict[str, Any], time_decimals: int | None = None) -> Table:
    table = Table(title=f"slaft run {name}", show_header=False, title_justify="left")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")

    def tfmt(v: Any) -> str:
        if time_decimals is None or not isinstance(v, float):
            return _fmt(v)
        return f"{v:.{time_decimals}f}"

    no_estimator = summary.get("localization_skipped") is not None
    for key, label, unit in _SUMMARY_ROWS:
        v = summary.get(key)
        if no_estimator and key in _LOCALIZATION_ROWS:
            continue
        if key == "verdict":
            text, failed = _verdict_text(summary)
            shown = f"[bold red]{escape(text)}[/]" if failed else escape(text)
            table.add_row(f"[bold red]{label}[/]" if failed else label, shown, unit)
            continue
        text = tfmt(v) if key in ("t_localized", "t_tracked") else _fmt(v)
        if key == "loc_threshold" and no_estimator:
            table.add_row("threshold (tracked)", _fmt(summary.get("track_threshold")), unit)
            continue
        if key == "loc_threshold":
            text = f"{_fmt(v)} / {_fmt(summary.get('track_threshold'))}"
            if summary.get("threshold_rule") == "noise floor":
                from .analysis.summary import NOISE_FLOOR_MULTIPLE as k

                text += f" ({k:g} × noise floor {_fmt(summary.get('noise_floor'))} m)"
        if key == "min_neighbor_distance" and v is not None:
            i, j = summary.get("min_neighbor_distance_pair", ("?", "?"))
            text += f" ({i}-{j}, t = {tfmt(summary.get('min_neighbor_distance_time'))} s)"
        if key == "pe_alpha" and v is not None:
            if summary.get("pe_graph") == "measured":
                text += f" measured, {_fmt(summary.get('pe_alpha_ideal'))} with every edge"
            text += f" (T = {_fmt(summary.get('pe_window'))} s)"
            if summary.get("pe_holds") is False:
                text += ": PE fails"
                table.add_row(f"[bold red]{label}[/]", f"[bold red]{escape(text)}[/]", unit)
                continue
        if key == "rate_bound" and v is not None and summary.get("pe_holds") is False:
            text += " (PE fails: Theorem 1 gives no rate)"
        if key == "measured_rate" and v is not None and v < 0:
            text += " (‖δ_f‖ grows: a log-linear fit over the run, no exponential decay)"
        table.add_row(label, escape(text), unit)
    for limit, row in (summary.get("saturation") or {}).items():
        n_ag = len(row.get("agents") or [])
        what = "guidance active " if limit in _FLOWN else ""
        text = f"{what}{100 * row['fraction']:.3g} % ({n_ag} agent{'s' if n_ag != 1 else ''})"
        if row.get("time_outside"):
            text += f", {_fmt(row['time_outside'])} s outside"
        if row.get("peak_demanded") is not None:
            text += f", {_FLOWN.get(limit, 'peak demanded')} {_fmt(row['peak_demanded'])}"
        table.add_row(f"saturated: {limit}", escape(text), _LIMIT_UNITS.get(limit, ""))
    return table


#: The guidance limits (docs/envelope.md): the extreme flown, not demanded, is reported.
_FLOWN = {"speed_min": "lowest speed flown", "speed_max": "highest speed flown",
          "flight_path_max_deg": "largest |flight-path angle| flown"}  # fmt: skip


def _verdict_text(summary: dict[str, Any]) -> tuple[str, bool]:
    """``localized: yes (0.46 m), tracked: NO (0.5 m)`` and whether a verdict is NO
    (``localized: no estimator`` for a controller without one)."""
    parts, failed = [], False
    for key, err in (("localized", "final_localization_error"),
                     ("tracked", "final_tracking_error")):  # fmt: skip
        v = summary.get(key)
        if key == "localized" and summary.get("localization_skipped") is not None:
            parts.append("localized: no estimator")
            continue
        word = "-" if v is None else ("yes" if v else "NO")
        failed |= v is False
        parts.append(f"{key}: {word} ({_fmt(summary.get(err))} m)")
    return ", ".join(parts), failed


#: Units of the peak demands of ``saturation.<limit>`` (docs/envelope.md).
_LIMIT_UNITS = {
    "thrust_min": "N", "thrust_max": "N", "bank_max_deg": "deg", "speed_min": "m/s",
    "speed_max": "m/s", "flight_path_max_deg": "deg",
}  # fmt: skip


def _verdict_failures(summary: dict[str, Any]) -> list[str]:
    """Sentences for the verdicts of a run that ended ``ok`` but did not localize / track."""
    out = []
    if summary.get("localized") is False:
        out.append(f"not localized: final localization error "
                   f"{_fmt(summary.get('final_localization_error'))} m ≥ loc_threshold "
                   f"{_fmt(summary.get('loc_threshold'))} m")  # fmt: skip
    if summary.get("tracked") is False:
        out.append(f"not tracked: final tracking error {_fmt(summary.get('final_tracking_error'))}"
                   f" m ≥ track_threshold {_fmt(summary.get('track_threshold'))} m")  # fmt: skip
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _run_cost(scn: Any) -> Any:
    from .sim.cost import estimate_cost

    f, sim = scn.formation, scn.sim
    return estimate_cost(f.n, f.d, f.n_f, scn.plant, sim.t_end, sim.dt, sim.record_interval,
                         scn.initial.batch, record_eigenvalues=sim.record_eigenvalues)  # fmt: skip


def _write_outputs(
    scn: Any, ds: Any, folder: Path, run_id: str, quiet: bool = True
) -> tuple[dict[str, Any], list[str], list[Path], str | None]:
    """Write result.nc, trajectories.csv, figures/ and (last) summary.json into ``folder``."""
    from .analysis import summarize
    from .rundir import write_bytes
    from .sim.results import result_bytes, tag_run

    tag_run(ds, run_id)
    # serialise in memory, then write with plain os.write: a full disk is an OSError here
    # (HDF5 writing straight to a full disk can crash the process)
    write_bytes(folder / "result.nc", result_bytes(ds))
    opts = scn.config.outputs
    summary: dict[str, Any] = {
        "run_id": run_id,
        "scenario": scn.name,
        "overrides": list(scn.overrides),
        **summarize(
            ds,
            loc_threshold=opts.loc_threshold,
            track_threshold=opts.track_threshold,
            steady_window=scn.config.analysis.steady_window,
        ),
    }
    written = ["result.nc", "summary.json"]
    if opts.csv:
        write_trajectories_csv(ds, folder / "trajectories.csv")
        written.append("trajectories.csv")
    skipped: str | None = "disabled in the scenario (outputs.figures = false)"
    figures: list[Path] = []
    if opts.figures:
        figures, skipped = _figures(ds, folder / "figures", progress=_figure_progress(quiet))
    summary["figures"] = [str(p.relative_to(folder)) if p.is_relative_to(folder) else str(p)
                          for p in figures]  # fmt: skip
    summary["figures_skipped"] = skipped
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    summary["files"] = {
        str(p.relative_to(folder)): {"bytes": p.stat().st_size, "sha256": _sha256(p)} for p in files
    }
    write_bytes(folder / "summary.json", (_dumps(summary) + "\n").encode("utf-8"))
    return summary, written, figures, skipped


@app.command()
@_guard
def run(
    scenario: Scenario_,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder. Default: runs/<scenario name>."),
    ] = None,
    sets: Sets = None,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar and no summary table.")
    ] = False,
    strict: Annotated[
        bool,
        typer.Option("--strict", help="Exit 1 also when the run does not localize or track."),
    ] = False,
    force: Annotated[
        bool,
        typer.Option("--force", help="Run even above the cost limits of the [limits] table."),
    ] = False,
) -> None:
    """Simulate a scenario; write result.nc, summary.json, trajectories.csv, figures/.

    The outputs are written into a temporary folder and swapped into place at the end (a
    previous run there is replaced as a whole); a lock keeps a second run out.  Exit code 0
    if the run reached t_end (status ok), 1 if it ended with an event (collision, stall,
    singular, diverged) or, with --strict, did not localize or track; 2 on bad input or an
    unusable output, 130/143 on SIGINT/SIGTERM.
    """
    from ._validate import check_run_name
    from .errors import OutputError
    from .rundir import RunDirectory

    scn = _load_designed(scenario, sets, ignore_limits=force)  # the [limits] guards, too
    if out is None:
        name = check_run_name(scn.name, "the run name", error=OutputError)
        outdir = Path("runs") / name
    else:
        outdir = out
    cost = _run_cost(scn)
    with RunDirectory(outdir) as rd:
        csv_bytes = cost.records * scn.formation.n * 25 * (3 + 3 * scn.dim) // 2
        rd.check_space(cost.record_bytes + (csv_bytes if scn.config.outputs.csv else 0))
        ds = _simulate(scn, quiet)
        summary, written, figures, skipped, replaced, run_id = _commit_run(scn, ds, rd, outdir,
                                                                           quiet)  # fmt: skip
    status = summary["status"]
    if not quiet:
        con = _out()
        con.print(_summary_table(scn.name, summary, _time_decimals(scn.sim.record_interval)))
        if status != "ok":
            con.print(f"[bold red]{escape(summary.get('status_message', status))}[/]")
        for line in _verdict_failures(summary):
            con.print(f"[bold red]{escape(line)}[/]", soft_wrap=True)
        files = ", ".join(written)
        if figures:
            files += f", figures/ ({len(figures)} files)"
        verb = "replaced previous run in" if replaced else "wrote"
        con.print(f"{verb} {escape(str(outdir))}/: {files} (run id {run_id})", soft_wrap=True)
    if skipped is not None and scn.config.outputs.figures:
        _err().print(f"figures skipped: {escape(skipped)}")
    raise typer.Exit(0 if status == "ok" and not (strict and _verdict_failures(summary)) else 1)


def _commit_run(
    scn: Any, ds: Any, rd: Any, outdir: Path, quiet: bool
) -> tuple[dict[str, Any], list[str], list[Any], str | None, bool, str]:
    """Write a run's files into the staging folder of ``rd`` and swap it in (``slaft run``
    and ``slaft fly``): (summary, files written, figures, why figures were skipped, whether
    a previous run was replaced, run id)."""
    from .errors import OutputError

    run_id = uuid.uuid4().hex
    try:
        summary, written, figures, skipped = _write_outputs(scn, ds, rd.tmp, run_id, quiet)
    except OutputError as exc:  # named by where the file was going, not the staging folder
        raise OutputError(str(exc).replace(str(rd.tmp), str(outdir))) from None
    except OSError as exc:
        from .rundir import output_error

        raise output_error(exc, f"cannot write the results into {outdir}") from None
    # from the swap on a signal no longer stops the run: it is reported after it
    _SIGNALS.decided = True
    replaced = rd.commit()
    _SIGNALS.completed = outdir
    return summary, written, figures, skipped, replaced, run_id


# ------------------------------------------------------------------------------- fly
def _runtime_text(stats: dict[str, Any]) -> str:
    """One line of the runtime's measurements (the result's ``runtime`` attribute)."""

    def ms(key: str) -> str:
        v = stats.get(key)
        return "-" if v is None else f"{v:.3g} ms"

    cpu = stats.get("agent_cpu_s") or {}
    cpu_txt = f", CPU per agent {max(cpu.values()):.3g} s max" if cpu else ""
    text = (f"{stats['mode']}: {stats['agents']} agents, {stats['ticks']} ticks of "
            f"{stats['tick_s']:g} s; message latency p50 {ms('latency_ms_p50')}, p99 "
            f"{ms('latency_ms_p99')}; command loss {100 * stats['cmd_loss']:.3g} %, "
            f"neighbour-state loss {100 * stats.get('state_loss', 0.0):.3g} %"
            f"{cpu_txt}")  # fmt: skip
    if stats.get("tick_jitter_ms_p50") is not None:
        text += f"; tick jitter p50 {ms('tick_jitter_ms_p50')}, p99 {ms('tick_jitter_ms_p99')}"
    if stats.get("restarts"):
        text += f"; {len(stats['restarts'])} agent restart(s)"
    return text


@app.command()
@_guard
def fly(
    scenario: Scenario_,
    agents: Annotated[
        str,
        typer.Option(
            "--agents",
            help="processes: start one agent process per follower here; external: the "
            "agents are started elsewhere (python -m slaft.runtime.agent, docs/runtime.md).",
        ),
    ] = "processes",
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output folder. Default: runs/<scenario name>-fly."),
    ] = None,
    sets: Sets = None,
    realtime: Annotated[
        bool,
        typer.Option(
            "--realtime",
            help="Wall-clock ticks (one per sim.control_dt): latency, "
            "loss and restarts measured; default lock-step.",
        ),
    ] = False,
    zenoh_config: Annotated[
        Path | None,
        typer.Option(
            "--zenoh-config",
            help="A Zenoh JSON5 configuration (several machines; "
            "default: loopback, tcp/127.0.0.1, multicast scouting off).",
        ),
    ] = None,
    run_name: Annotated[
        str | None,
        typer.Option(
            "--run",
            help="The run's name in the key expressions slaft/<run>/... "
            "(default: a fresh one; give it with --agents external).",
        ),
    ] = None,
    restart: Annotated[
        str,
        typer.Option(
            "--restart",
            help="Real time: a restarted agent's estimate starts from "
            "its last published state (last) or the scenario's guess (guess).",
        ),
    ] = "last",
    topology: Annotated[
        str,
        typer.Option(
            "--topology",
            help="peer: every process a Zenoh peer (a mesh); routed: the world is a Zenoh "
            "router in its process, the agents its clients (many agents on one machine).",
        ),
    ] = "peer",
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar and no summary table.")
    ] = False,
) -> None:
    """Fly a scenario with one process per follower over Eclipse Zenoh (docs/runtime.md).

    A world process (this one: plants, simulated sensors, leaders, the clock) and one agent
    process per follower running the simulator's compiled estimator and controller; the
    tick is sim.control_dt, which the scenario must set.  Lock-step (the default) writes
    the result.nc that slaft run writes with the same seed; --realtime runs on the wall
    clock.  Outputs and exit codes as slaft run.
    """
    from ._validate import check_run_name
    from .errors import OutputError, SimulationError
    from .rundir import RunDirectory

    if agents not in ("processes", "external"):
        raise SimulationError(f"--agents must be processes or external, got {agents!r}",
                              key="agents")  # fmt: skip
    if restart not in ("last", "guess"):
        raise SimulationError(f"--restart must be last or guess, got {restart!r}",
                              key="restart")  # fmt: skip
    if topology not in ("peer", "routed"):
        raise SimulationError(f"--topology must be peer or routed, got {topology!r}",
                              key="topology")  # fmt: skip
    scn = _load_designed(scenario, sets)
    from .runtime.world import World

    world = World(scn, scenario, list(sets or ()), spawn=agents == "processes",
                  realtime=realtime, zenoh_config=zenoh_config, run=run_name,
                  restart=restart, topology=topology)  # fmt: skip
    if out is None:
        name = check_run_name(scn.name, "the run name", error=OutputError)
        outdir = Path("runs") / f"{name}-fly"
    else:
        outdir = out
    with RunDirectory(outdir) as rd:
        ds = _simulate(scn, quiet, runner=world.fly)
        summary, written, _, _, replaced, run_id = _commit_run(scn, ds, rd, outdir, quiet)
    status = summary["status"]
    if not quiet:
        con = _out()
        con.print(_summary_table(scn.name, summary, _time_decimals(scn.sim.record_interval)))
        con.print(escape(_runtime_text(json.loads(ds.attrs["runtime"]))), soft_wrap=True)
        if status != "ok":
            con.print(f"[bold red]{escape(summary.get('status_message', status))}[/]")
        verb = "replaced previous run in" if replaced else "wrote"
        con.print(f"{verb} {escape(str(outdir))}/: {', '.join(written)} (run id {run_id})",
                  soft_wrap=True)  # fmt: skip
    raise typer.Exit(0 if status == "ok" else 1)


# ------------------------------------------------------------------------------- check
@app.command()
@_guard
def check(
    scenario: Scenario_,
    sets: Sets = None,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print one JSON object {ok, checks: [...]}.")
    ] = False,
) -> None:
    """Check the assumptions, localizability, PE, feasibility and Proposition 1.

    Exit code 0 if every required check holds, 1 if one fails, 2 on bad input.
    Advisory checks are reported, not counted: Proposition 1 (a conservative sufficient
    condition), the sampling period, and the bearing checks of a controller that measures no
    bearings.
    """
    scn = _load_designed(scenario, sets)
    with _working(f"checking {scn.name}"):
        rep = scn.check()
    required = rep.required
    ok = all(c.passed for c in required)
    if as_json:
        checks = [c.to_dict() for c in rep]
        typer.echo(_dumps({"ok": ok, "scenario": scn.name, "checks": checks}))
        raise typer.Exit(0 if ok else 1)
    con = _out()
    f = scn.formation
    con.print(
        f"slaft check {escape(scn.name)}: {f.d}-D, {f.n} agents ({f.n_l} leaders), {f.m} edges, "
        f"plant {scn.plant}, t_end = {scn.sim.t_end:g} s",
        soft_wrap=True,
    )
    width = max(len(c.name) for c in rep)
    for c in rep:
        advisory = c.advisory
        if c.passed:
            mark = "[green]PASS[/]"
        elif advisory:
            mark = "[yellow]WARN[/]"
        else:
            mark = "[bold red]FAIL[/]"
        value = _fmt(c.value)
        con.print(f"{mark}  {c.name:<{width}}  {value:>10}  {escape(c.detail)}", soft_wrap=True)
    failed = [c.name for c in required if not c.passed]
    adv = [c.name for c in rep if c.advisory and not c.passed]
    note = (
        f"; advisory {', '.join(adv)} {'does' if len(adv) == 1 else 'do'} not hold (not "
        "counted: see each line)"
        if adv
        else ""
    )
    if ok:
        con.print(f"[green]ok[/]: all {len(required)} required checks pass{note}", soft_wrap=True)
    else:
        con.print(
            f"[bold red]failed[/]: {len(failed)} of {len(required)} required checks fail "
            f"({', '.join(failed)}){note}",
            soft_wrap=True,
        )
    raise typer.Exit(0 if ok else 1)


# ------------------------------------------------------------------------------- design
#: At most this many edges are added by the proposal of a failed ``slaft design``.
_MAX_PROPOSED_EDGES = 40


def _load_designed(scenario: str, sets: list[str] | None, **kw: Any) -> Any:
    """:func:`_load`; a failed stress design says which edges make it succeed (the remedy
    ``slaft design`` prints, for ``run`` and ``check`` as well)."""
    try:
        return _load(scenario, sets, **kw)
    except SlaftError as exc:
        if "stress design failed" not in str(exc):
            raise
        raise SlaftError(f"{_one_line(exc)}; {_propose_edges(scenario, sets)}",
                         key=exc.key) from None  # fmt: skip


def _propose_edges(scenario: str, sets: list[str] | None) -> str:
    """After a failed design: add the shortest non-edges (of the nominal configuration) one
    at a time until the stress SDP succeeds; the sentence to print, with a ready
    ``edges = [...]`` line."""
    import tomllib

    from .formation.design import design_stress
    from .scenario import ScenarioConfig, apply_overrides, resolve_scenario

    data = tomllib.loads(resolve_scenario(scenario).read_text(encoding="utf-8"))
    apply_overrides(data, sets or ())
    cfg = ScenarioConfig.model_validate(data)
    r = np.asarray(cfg.formation.nominal, dtype=float)
    edges = [tuple(sorted(map(int, e))) for e in cfg.formation.edges]
    have = set(edges)
    n = r.shape[0]
    cand = sorted((float(np.linalg.norm(r[i] - r[j])), (i, j)) for i in range(n)
                   for j in range(i + 1, n) if (i, j) not in have)  # fmt: skip
    opt = cfg.design
    added: list[tuple[int, int]] = []
    for _, e in cand[:_MAX_PROPOSED_EDGES]:
        added.append(e)
        try:
            design_stress(r, edges + added, cfg.formation.leaders, objective=opt.objective,
                          normalization=opt.normalization, value=opt.value, solver=opt.solver,
                          formulation=opt.formulation)  # fmt: skip
        except SlaftError:
            continue
        new = ", ".join(f"[{i}, {j}]" for i, j in edges + added)
        return (f"the design succeeds after adding {len(added)} edge(s) "
                f"{', '.join(f'{i}-{j}' for i, j in added)} (the shortest non-edges, greedily); "
                f"in [formation]: edges = [{new}]")  # fmt: skip
    return (
        f"no design found after adding the {len(added)} shortest non-edges: the nominal "
        "configuration may be degenerate (check assumption1.nominal.affine_span)"
    )


@app.command()
@_guard
def design(
    scenario: Scenario_,
    write: Annotated[
        Path | None,
        typer.Option(
            "--write", "-w", help="Write a copy of the scenario with the designed stresses."
        ),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", "-f", help="Overwrite the --write file if it exists.")
    ] = False,
    sets: Sets = None,
    as_json: Annotated[
        bool,
        typer.Option(
            "--json", help="Print one JSON object {edges, stresses, eig_omega, eig_omega_ff, ...}."
        ),
    ] = False,
) -> None:
    """Design the stresses by the SDP and print them with the spectra of Ω and Ω_ff.

    The [design] table of the scenario sets the objective, normalisation and solver.
    """
    from .formation import stress_blocks, stress_matrix
    from .rundir import write_new_file
    from .scenario import replace_stresses

    if write is not None:
        write_new_file(write, "", force=force, check_only=True)  # refuse before the SDP
    scn = _load_designed(scenario, sets, force_design=True)
    f, des, opt = scn.formation, scn.design, scn.config.design
    m = len(scn.config.formation.edges)
    edges = f.edges[:m].tolist()
    stresses = f.stresses[:m].tolist()
    eig = np.linalg.eigvalsh(stress_matrix(f))
    eig_ff = np.linalg.eigvalsh(stress_blocks(f)[3])
    result = {
        "scenario": scn.name,
        "edges": edges,
        "stresses": stresses,
        "eig_omega": eig.tolist(),
        "eig_omega_ff": eig_ff.tolist(),
        "lambda_min": des.lambda_min,
        "stress_space_dim": des.stress_space_dim,
        "objective": opt.objective,
        "normalization": opt.normalization,
        "value": opt.value,
        "solver": des.solver,
        "solve_time_s": des.solve_time_s,
    }
    if write is not None:
        text = replace_stresses(
            scn.text,
            stresses,
            comment=f"designed by `slaft design` (objective {opt.objective}, "
            f"normalization {opt.normalization})",
        )
        write_new_file(write, text, force=force)
        result["written"] = str(write)
    if as_json:
        typer.echo(_dumps(result))
        return
    con = _out()
    con.print(
        f"slaft design {escape(scn.name)}: {len(edges)} stress edges, stress space of dimension "
        f"{des.stress_space_dim}, objective {opt.objective}, normalization "
        f"{opt.normalization}, solver {des.solver} ({des.solve_time_s:.3g} s)",
        soft_wrap=True,
    )
    table = Table(show_header=True, box=None)
    table.add_column("edge", justify="right")
    table.add_column("i-j")
    table.add_column("stress ϖ_ij", justify="right")
    for k, ((i, j), w) in enumerate(zip(edges, stresses, strict=True)):
        table.add_row(str(k), f"{i}-{j}", f"{w:.10g}")
    con.print(table)
    con.print("eig Ω    = " + ", ".join(f"{v:.6g}" for v in np.where(np.abs(eig) < 1e-12, 0, eig)),
              soft_wrap=True)  # fmt: skip
    con.print("eig Ω_ff = " + ", ".join(f"{v:.6g}" for v in eig_ff), soft_wrap=True)
    if write is not None:
        con.print(f"wrote {escape(str(write))}", soft_wrap=True)


# ------------------------------------------------------------------------------- plot
@app.command()
@_guard
def plot(
    directory: Annotated[
        Path,
        typer.Argument(metavar="DIR", help="A folder written by `slaft run` (or its result.nc)."),
    ],
    formats: Annotated[
        list[str] | None,
        typer.Option(
            "--format",
            "-f",
            metavar="FMT",
            help="Also write this format: svg or pdf (repeatable); PNG always.",
        ),
    ] = None,
) -> None:
    """(Re)draw the figures of a saved result into DIR/figures."""
    from .rundir import locked, run_subdir

    ds, run_dir = _open_run(directory)
    fmts = ("png", *(f.lower() for f in formats or ()))
    folder = run_subdir(run_dir, "figures")  # never through a symbolic link
    with locked(run_dir):
        figures, skipped = _figures(ds, folder, tuple(dict.fromkeys(fmts)))
    if skipped is not None:
        raise SlaftError(f"cannot draw the figures: {skipped}")
    con = _out()
    for p in figures:
        con.print(escape(str(p)), soft_wrap=True)


def _open_run(directory: Path) -> tuple[Any, Path]:
    """The result Dataset of a run folder (or of its ``result.nc``) and the folder, which is
    where ``plot``, ``view``, ``export`` and ``animate`` write."""
    from .sim.results import open_result

    nc = directory if directory.suffix == ".nc" else directory / "result.nc"
    if nc.exists() and not nc.is_file():
        raise SlaftError(f"{nc}: is not a regular file (a result is a NetCDF file)")
    if not nc.is_file():
        raise SlaftError(f"{nc}: no such file (write it with `slaft run SCENARIO --out DIR`)")
    try:
        ds = open_result(nc)
    except SlaftError:
        raise
    except Exception as exc:
        if _STATE["debug"]:
            raise
        raise SlaftError(f"{nc}: cannot read the result ({_one_line(exc)})") from None
    return ds, nc.parent


RunDir = Annotated[
    Path,
    typer.Argument(metavar="RUN_DIR", help="A folder written by `slaft run` (or its result.nc)."),
]


def _size(path: Path) -> str:
    return f"{path.stat().st_size / 1e6:.3g} MB"


# ------------------------------------------------------------------------------- view
#: Most frames of ``slaft view`` without ``--force`` (a 10-agent frame is about 27 kB).
MAX_VIEW_FRAMES = 3000


@app.command()
@_guard
def view(
    directory: RunDir,
    frame: Annotated[
        str,
        typer.Option(
            "--frame",
            help="centred: positions relative to the target centroid "
            "(a camera that follows the formation); world: the inertial frame.",
        ),
    ] = "centred",
    max_frames: Annotated[
        int, typer.Option("--max-frames", help="At most this many animation frames.")
    ] = 300,
    force: Annotated[
        bool, typer.Option("--force", help=f"Allow more than {MAX_VIEW_FRAMES} frames.")
    ] = False,
) -> None:
    """Write RUN_DIR/view.html: an interactive, self-contained viewer of the run."""
    from .errors import ResourceError
    from .rundir import locked, write_run_file
    from .viz import view_html

    ds, run_dir = _open_run(directory)
    frames = min(max_frames, ds.sizes["time"])
    if frames > MAX_VIEW_FRAMES and not force:
        raise ResourceError(f"--max-frames {max_frames}: a viewer of {frames} frames of "
                            f"{ds.sizes['agent']} agents, above {MAX_VIEW_FRAMES} (about "
                            f"{27 * frames * ds.sizes['agent'] // 10_000} MB of HTML): lower "
                            "--max-frames or pass --force")  # fmt: skip
    with _working("writing view.html"):
        html = view_html(ds, frame=frame, max_frames=max_frames)  # type: ignore[arg-type]
    with locked(run_dir):
        path = write_run_file(run_dir, "view.html", html.encode("utf-8"))
    _out().print(f"wrote {escape(str(path))} ({_size(path)})", soft_wrap=True)


# ------------------------------------------------------------------------------- export
@app.command()
@_guard
def export(
    directory: RunDir,
    mcap: Annotated[
        bool, typer.Option("--mcap", help="Write RUN_DIR/run.mcap (Foxglove recording).")
    ] = False,
    every: Annotated[int, typer.Option("--every", help="Keep every N-th record.")] = 1,
) -> None:
    """Export the run for other tools: --mcap writes RUN_DIR/run.mcap for Foxglove."""
    from .rundir import locked, write_run_file
    from .viz import mcap_bytes

    if not mcap:
        raise SlaftError("choose an export format: --mcap")
    ds, run_dir = _open_run(directory)
    start = last = time.monotonic()

    def progress(done: int, total: int) -> None:  # a line every few seconds on stderr
        nonlocal last
        now = time.monotonic()
        if now - last >= PROGRESS_EVERY_S and done < total:
            last = now
            eta = (now - start) * (total - done) / done
            print(f"exporting run.mcap: {100 * done / total:.0f}% ({done} of {total} records), "
                  f"ETA {eta:.0f} s", file=sys.stderr, flush=True)  # fmt: skip

    data = mcap_bytes(ds, every=every, progress=progress)
    with locked(run_dir):
        path = write_run_file(run_dir, "run.mcap", data)
    _out().print(f"wrote {escape(str(path))} ({_size(path)})", soft_wrap=True)


# ------------------------------------------------------------------------------- animate
@app.command()
@_guard
def animate(
    directory: RunDir,
    fps: Annotated[float, typer.Option("--fps", help="Video frames per second.")] = 20.0,
    speed: Annotated[
        float, typer.Option("--speed", help="Simulated seconds per video second.")
    ] = 10.0,
    gif: Annotated[bool, typer.Option("--gif", help="Write an animated GIF, not an MP4.")] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Allow more than 3000 frames (as memory allows).")
    ] = False,
) -> None:
    """Write RUN_DIR/formation.mp4 (or .gif): the formation in its centred frame."""
    from .rundir import locked, run_subdir
    from .viz import write_animation
    from .viz.animate import MAX_VIDEO_FRAMES

    ds, run_dir = _open_run(directory)
    target = run_subdir(run_dir) / ("formation.gif" if gif else "formation.mp4")
    with locked(run_dir):
        path, count = write_animation(ds, target, fps=fps, speed=speed,
                                      max_frames=None if force else MAX_VIDEO_FRAMES,
                                      progress=_count_progress(f"writing {target.name}",
                                                               "frames"))  # fmt: skip
    note = "" if path.suffix == target.suffix else " (no ffmpeg: GIF instead)"
    _out().print(f"wrote {escape(str(path))}: {count} frames, {count / fps:.3g} s at "
                 f"{fps:g} fps{note} ({_size(path)})", soft_wrap=True)  # fmt: skip


# ------------------------------------------------------------------------------- compare
#: Summary keys compared side by side by ``slaft compare`` (label, unit).
_COMPARE_ROWS = (
    ("scenario", "scenario", ""),
    ("overrides", "overrides", ""),
    ("scheme", "scheme", ""),
    *_SUMMARY_ROWS,
)


@app.command()
@_guard
def compare(
    directories: Annotated[
        list[Path], typer.Argument(metavar="RUN_DIR...", help="Two or more run folders.")
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", "-o", help="The overlay PNG. Default: compare.png in the first RUN_DIR."
        ),
    ] = None,
) -> None:
    """Compare runs: their summaries side by side and an overlay of the error curves."""
    from .analysis import summarize
    from .rundir import locked, write_new_file, write_run_file
    from .sim.results import attr_json
    from .viz import figure_bytes, plot_compare

    if len(directories) < 2:
        raise SlaftError("compare needs at least two run folders")
    runs = [_open_run(d) for d in directories]
    labels = [str(d) for d in directories]
    summaries = []
    for (ds, run_dir), _label in zip(runs, labels, strict=True):
        path = run_dir / "summary.json"
        if path.exists():
            summary = _read_summary(path)
        else:
            summary = {"scenario": ds.attrs.get("scenario_name", "?"),
                       "overrides": attr_json(ds.attrs, "scenario_overrides", []),
                       **summarize(ds)}  # fmt: skip
        summary.setdefault("localized", summary.get("t_localized") is not None)
        summary.setdefault("tracked", summary.get("t_tracked") is not None)
        summary["scheme"] = attr_json(ds.attrs, "controller", {}).get("scheme")
        summaries.append(summary)
    con = _out()
    if not con.is_terminal:  # a file or a pipe: full rows, no wrapping at 80 columns
        con = Console(highlight=False, width=60 + 16 * len(labels))
    for k, label in enumerate(labels, start=1):
        con.print(f"run {k} = {escape(label)}", soft_wrap=True)
    table = Table(show_header=True, title="slaft compare", title_justify="left")
    table.add_column("quantity")
    for k in range(1, len(labels) + 1):
        table.add_column(f"run {k}", justify="right")
    table.add_column("unit")
    for key, label, unit in _COMPARE_ROWS:
        vals = [sm.get(key) for sm in summaries]
        cells = []
        for v in vals:
            if isinstance(v, list):
                text = escape(" ".join(map(str, v)) or "-")
            elif key in ("localized", "tracked") and v is False:
                text = "[bold red]NO[/]"
            else:
                text = escape(_fmt(v))
            cells.append(text)
        table.add_row(label, *cells, unit)
    con.print(table)
    fig = plot_compare([ds for ds, _ in runs], labels)
    if out is None:
        with locked(runs[0][1]):
            path = write_run_file(runs[0][1], "compare.png", figure_bytes(fig, "png"))
    else:
        write_new_file(out, figure_bytes(fig, "png"), force=True)
        path = out
    con.print(f"wrote {escape(str(path))}", soft_wrap=True)


def _read_summary(path: Path) -> dict[str, Any]:
    """A run's summary.json, checked: a JSON object with a ``status`` (one line naming the
    file otherwise)."""
    if not path.is_file():
        raise SlaftError(f"{path}: is not a regular file")
    try:
        summary = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise SlaftError(f"{path}: not a text file (a summary is JSON)") from None
    except ValueError as exc:  # json.JSONDecodeError, or a number too long to convert
        raise SlaftError(f"{path}: not valid JSON ({_one_line(exc)})") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("status"), str):
        raise SlaftError(f"{path}: not a slaft summary (a JSON object with a 'status')")
    return summary


# ------------------------------------------------------------------------------- sweep, report
class _SweepProgress:
    """A rich bar on a terminal (runs, runs/s, ETA, failures); else a line every few seconds."""

    EVERY_S = 5.0

    def __init__(self, name: str, quiet: bool) -> None:
        import time

        self.name, self.quiet, self.clock = name, quiet, time.perf_counter
        self.console = Console(stderr=True)
        self.bar: Any = None
        self.t0 = self.last = self.clock()
        self.start: int | None = None

    def __enter__(self) -> _SweepProgress:
        if not self.quiet and self.console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("runs · {task.fields[rate]} runs/s · ETA"), TimeRemainingColumn(),
                TextColumn("· {task.fields[fails]} failed"), console=self.console,
            )  # fmt: skip
            self.bar.__enter__()
            self.task = self.bar.add_task(f"sweep {self.name}", total=None, rate="-", fails=0)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)

    def __call__(self, done: int, total: int, fails: int) -> None:
        now = self.clock()
        if self.start is None:
            self.start, self.t0 = done, now
        rate = (done - self.start) / (now - self.t0) if now > self.t0 else 0.0
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total, rate=f"{rate:.3g}",
                            fails=fails)  # fmt: skip
        elif not self.quiet and (now - self.last >= self.EVERY_S or done == total):
            self.last = now
            eta = f", ETA {(total - done) / rate:.0f} s" if 0 < rate and done < total else ""
            line = f"sweep {self.name}: {done}/{total} runs, {rate:.3g} runs/s{eta}, {fails} failed"
            self.console.print(escape(line), soft_wrap=True)


@app.command()
@_guard
def sweep(
    file: Annotated[
        Path,
        typer.Argument(
            metavar="FILE",
            help="A sweep file (docs/sweeps.md), or the name of a bundled one "
            "(robustness-noise-latency, robustness-dropout-messages).",
        ),
    ],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder. Default: runs/<name>.")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", "-w", help="Start a local Dask cluster of N worker processes."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Address of a running Dask scheduler, tcp://host:port (default: "
            "$DASK_SCHEDULER_ADDRESS; without either the sweep runs in this process).",
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the sweep in DIR (skip finished blocks).")
    ] = False,
    block_size: Annotated[
        int | None,
        typer.Option("--block-size", "-b", help="Runs per block, one compiled batch (64)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress.")] = False,
    force: Annotated[
        bool,
        typer.Option(
            "--force",
            help="Allow more --workers than the machine holds, and more than 10^4 grid points "
            "or 10^7 runs.",
        ),
    ] = False,
    connect_timeout: Annotated[
        float,
        typer.Option("--connect-timeout", help="Seconds to wait for the --scheduler (10)."),
    ] = 10.0,
) -> None:
    """Run every (grid point, seed) of a sweep file into DIR/results.zarr, then the report.

    Ctrl-C stops cleanly (exit 130): the finished blocks stay, --resume continues.
    """
    from .sweep import default_out, load_sweep, run_sweep, write_report

    if workers is None and scheduler is None:
        scheduler = os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    spec = load_sweep(file, force=force)
    outdir = out if out is not None else default_out(spec)
    con = _out()
    where = (
        f"a local cluster of {workers} workers" if workers is not None
        else f"the scheduler {scheduler}" if scheduler is not None else "this process"
    )  # fmt: skip
    if not quiet:
        con.print(f"sweep {escape(spec.name)}: {spec.n_points} grid points × {spec.seeds} seeds "
                  f"= {spec.n_runs} runs of {escape(spec.scenario_label)} in {escape(where)}",
                  soft_wrap=True)  # fmt: skip

    prog = _SweepProgress(spec.name, quiet)

    def on_cluster(address: str, dashboard: str | None) -> None:
        if not quiet:
            con.print(f"dask scheduler {escape(address)}, dashboard {escape(str(dashboard))}",
                      soft_wrap=True)  # fmt: skip

    from .sim import compile as _compile

    notice = _compile.NOTICE[0]
    if quiet:  # no compile notice either
        _compile.NOTICE[0] = None
    try:
        with prog:
            res = run_sweep(
                spec, outdir, workers=workers, scheduler=scheduler, resume=resume,
                block_size=block_size, progress=prog, on_cluster=on_cluster, force=force,
                connect_timeout=connect_timeout,
            )  # fmt: skip
    except (KeyboardInterrupt, Interrupted, Terminated) as exc:
        from .sweep.store import STORE_NAME

        term = isinstance(exc, Terminated)
        how = "terminated (SIGTERM)" if term else "interrupted"
        if (outdir / STORE_NAME).is_dir():
            _report_error(f"{how}: the finished blocks are in {outdir}; continue with `slaft "
                          f"sweep {file} --out {outdir} --resume`")  # fmt: skip
        else:
            _report_error(f"{how} before the sweep's store was created: nothing to resume")
        raise typer.Exit(143 if term else 130) from None
    finally:
        _compile.NOTICE[0] = notice
    files = write_report(outdir)
    if not quiet:
        con.print(f"{res.runs_now} runs in {res.wall_time_s:.3g} s, {res.runs_done}/"
                  f"{res.runs_total} done, {res.failures} not ok; wrote {escape(str(outdir))}/: "
                  f"results.zarr, sweep.toml, report.json, report.md, figures/ "
                  f"({len(files) - 2} files)", soft_wrap=True)  # fmt: skip


@app.command()
@_guard
def report(
    directory: Annotated[
        Path, typer.Argument(metavar="DIR", help="A folder written by `slaft sweep`.")
    ],
) -> None:
    """(Re)write the report of a sweep: DIR/report.json, DIR/report.md, DIR/figures/."""
    from .sweep import write_report

    con = _out()
    for p in write_report(directory):
        con.print(escape(str(p)), soft_wrap=True)


# ------------------------------------------------------------------------------- list, init
@app.command("list")
@_guard
def list_scenarios() -> None:
    """List the bundled scenarios with their one-line descriptions."""
    from .scenario import bundled_scenarios

    con = _out()
    bundled = bundled_scenarios()
    width = max((len(n) for n in bundled), default=0)
    for name, (_, desc) in bundled.items():
        con.print(f"{escape(name):<{width}}  {escape(desc)}", soft_wrap=True)


@app.command()
@_guard
def init(
    name: Annotated[
        str, typer.Argument(metavar="NAME", help="A bundled scenario (see slaft list).")
    ],
    dest: Annotated[
        Path | None,
        typer.Argument(metavar="DEST", help="File or folder to write. Default: ./NAME.toml."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", "-f", help="Overwrite DEST.")] = False,
) -> None:
    """Copy a bundled scenario to DEST to edit it (its `name` becomes DEST's file name)."""
    from ._validate import check_run_name
    from .errors import OutputError
    from .rundir import write_new_file
    from .scenario import bundled_scenarios

    bundled = bundled_scenarios()
    if name not in bundled:
        raise SlaftError(
            f"{name}: not a bundled scenario (bundled: {', '.join(bundled) or 'none'})"
        )
    src = bundled[name][0]
    target = dest if dest is not None else Path(f"{name}.toml")
    if target.is_dir() and not target.is_symlink():
        target = target / f"{name}.toml"
    # the copy's name is its file name, which must be a usable run name
    check_run_name(target.stem, f"{target.name}: the scenario name", error=OutputError)
    text = src.read_text(encoding="utf-8")
    if target.stem != name:  # the copy gets its own name (and so its own runs/<name>)
        line = f'name = "{name}"'
        text = "\n".join(f'name = "{target.stem}"' if ln == line else ln
                         for ln in text.split("\n"))  # fmt: skip
    write_new_file(target, text, force=force)
    _out().print(f"wrote {escape(str(target))}", soft_wrap=True)


@app.command()
@_guard
def schema(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write to this file instead of stdout.")
    ] = None,
    force: Annotated[bool, typer.Option("--force", "-f", help="Overwrite the --out file.")] = False,
) -> None:
    """Print the JSON Schema of scenario files (docs/scenario-schema.json)."""
    from .rundir import write_new_file
    from .scenario import scenario_json_schema

    text = json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"
    if out is None:
        sys.stdout.write(text)
    else:
        write_new_file(out, text, force=force)


# ------------------------------------------------------------------------------------- cache
cache_app = typer.Typer(
    no_args_is_help=True,
    help="slaft's compile cache: the compiled loop of each combination of components and "
    "the components' kernels (docs/performance.md).",
)
app.add_typer(cache_app, name="cache")


@cache_app.command("info")
@_guard
def cache_info(
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Where the cache is, how big, and which combinations are compiled."""
    from .sim.compile import cache_dir
    from .sim.compile import cache_info as info

    entries = info()
    total = sum(e.size for e in entries)
    if as_json:
        out = {"directory": str(cache_dir()), "size_bytes": total,
               "entries": [e.as_dict() for e in entries]}  # fmt: skip
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
        return
    con = _out()
    con.print(f"{escape(str(cache_dir()))}: {total / 1e6:.1f} MB in {len(entries)} folders",
              soft_wrap=True)  # fmt: skip
    for e in entries:
        if e.group == "loops":
            con.print(f"  loop {escape(e.name)} ({e.stamp}): {e.size / 1e6:.1f} MB",
                      soft_wrap=True)  # fmt: skip
    n_k = sum(e.group == "kernels" for e in entries)
    k_size = sum(e.size for e in entries if e.group == "kernels")
    con.print(f"  kernels of {n_k} module versions: {k_size / 1e6:.1f} MB", soft_wrap=True)


@cache_app.command("clear")
@_guard
def cache_clear() -> None:
    """Empty the cache (the next run of each combination compiles again)."""
    from .sim.compile import cache_clear as clear
    from .sim.compile import cache_dir

    freed = clear()
    _out().print(f"cleared {escape(str(cache_dir()))} ({freed / 1e6:.1f} MB)", soft_wrap=True)


if __name__ == "__main__":  # pragma: no cover
    entry()
