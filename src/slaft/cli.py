"""The ``slaft`` command line: ``run | check | design | plot | list | init | schema``.

Every command that reads a scenario takes a path or the name of a bundled scenario and any
number of ``--set key.path=value`` overrides (the value is parsed as a TOML value; a bare word
is a string).  Exit codes: 0 success; 1 the run ended with an event (collision, stall, ...) or
a check failed; 2 bad input (any :class:`slaft.errors.SlaftError`, an unreadable or binary
file) — reported as one line ``error: ...`` on stderr, without a traceback unless
``--debug`` is given.  See ``docs/cli.md``.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import sys
from collections.abc import Callable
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

_STATE: dict[str, bool] = {"debug": False}

#: Keys of the summary printed by ``slaft run`` (label, unit).
_SUMMARY_ROWS = (
    ("status", "status", ""),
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

F = TypeVar("F", bound=Callable[..., Any])


# ------------------------------------------------------------------------------- plumbing
def _out() -> Console:
    return Console(highlight=False)


def _err() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _report_error(msg: object) -> None:
    _err().print(f"[bold red]error:[/] {escape(_one_line(msg))}")


def _guard(fn: F) -> F:
    """Turn bad input into ``error: ...`` + exit 2 (``--debug`` re-raises)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except (SlaftError, UnicodeDecodeError) as exc:
            if _STATE["debug"]:
                raise
            _report_error(exc)
            raise typer.Exit(2) from None
        except OSError as exc:
            if _STATE["debug"]:
                raise
            where = f"{exc.filename}: " if exc.filename else ""
            _report_error(f"{where}{exc.strerror or exc}")
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            _report_error("interrupted")
            raise typer.Exit(130) from None
        except Exception as exc:
            if _STATE["debug"]:
                raise
            _report_error(
                f"internal error ({type(exc).__name__}: {exc}); this is a bug in slaft - "
                "rerun with --debug for the traceback"
            )
            raise typer.Exit(3) from None

    return wrapper  # type: ignore[return-value]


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
def _simulate(scn: Any, quiet: bool) -> Any:
    console = Console(stderr=True)
    if quiet or not console.is_terminal:
        return scn.simulate()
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
        task = prog.add_task(f"simulating {scn.name}", total=scn.sim.n_steps)

        def progress(done: int, total: int) -> None:
            prog.update(task, completed=done, total=total)

        return scn.simulate(progress=progress)


def _figures(ds: Any, folder: Path) -> tuple[list[Path], str | None]:
    """Draw the figures with :func:`slaft.viz.save_figures`; (paths, reason if skipped)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        from .viz import save_figures  # type: ignore[attr-defined]
    except ImportError as exc:
        return [], f"slaft.viz.save_figures is not available ({exc})"
    try:
        paths = save_figures(ds, folder)
    except Exception as exc:
        if _STATE["debug"]:
            raise
        return [], f"drawing failed ({type(exc).__name__}: {_one_line(exc)})"
    return [Path(p) for p in paths], None


def write_trajectories_csv(ds: Any, path: Path) -> None:
    """Long-format CSV of a single-run result: one row per (time, agent).

    Columns: ``time, agent, leader, x, y[, z], est_x, est_y[, est_z], target_x, ...,
    loc_error, track_error, speed`` (SI units: s, m, m/s).
    """
    t = ds["time"].values
    n = ds.sizes["agent"]
    axes = [str(a) for a in ds["axis"].values]
    d = len(axes)
    T = t.size
    cols = [np.repeat(t, n), np.tile(np.arange(n), T), np.tile(ds["is_leader"].values, T)]
    names = ["time", "agent", "leader"]
    fmts = ["%.10g", "%d", "%d"]
    for var, prefix in (("position", ""), ("estimate", "est_"), ("target", "target_")):
        vals = ds[var].values.reshape(T * n, d)
        for k, a in enumerate(axes):
            cols.append(vals[:, k])
            names.append(f"{prefix}{a}")
            fmts.append("%.12g")
    for var in ("loc_error", "track_error", "speed"):
        cols.append(ds[var].values.reshape(-1))
        names.append(var)
        fmts.append("%.6e")
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="",
               fmt=fmts)  # fmt: skip


def _summary_table(name: str, summary: dict[str, Any]) -> Table:
    table = Table(title=f"slaft run {name}", show_header=False, title_justify="left")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for key, label, unit in _SUMMARY_ROWS:
        v = summary.get(key)
        text = _fmt(v)
        if key == "min_neighbor_distance" and v is not None:
            i, j = summary.get("min_neighbor_distance_pair", ("?", "?"))
            text += f" ({i}-{j}, t = {_fmt(summary.get('min_neighbor_distance_time'))} s)"
        if key == "pe_alpha" and v is not None:
            text += f" (T = {_fmt(summary.get('pe_window'))} s)"
        table.add_row(label, escape(text), unit)
    return table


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
) -> None:
    """Simulate a scenario; write result.nc, summary.json, trajectories.csv, figures/.

    Exit code 0 if the run reached t_end (status ok), 1 if it ended with an event
    (collision, stall, singular, diverged), 2 on bad input.
    """
    from .analysis import summarize

    scn = _load(scenario, sets)
    outdir = out if out is not None else Path("runs") / scn.name
    ds = _simulate(scn, quiet)
    outdir.mkdir(parents=True, exist_ok=True)
    ds.to_netcdf(outdir / "result.nc", engine="h5netcdf")
    opts = scn.config.outputs
    summary: dict[str, Any] = {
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
        write_trajectories_csv(ds, outdir / "trajectories.csv")
        written.append("trajectories.csv")
    skipped: str | None = "disabled in the scenario (outputs.figures = false)"
    figures: list[Path] = []
    if opts.figures:
        figures, skipped = _figures(ds, outdir / "figures")
    summary["figures"] = [str(p.relative_to(outdir)) if p.is_relative_to(outdir) else str(p)
                          for p in figures]  # fmt: skip
    summary["figures_skipped"] = skipped
    (outdir / "summary.json").write_text(_dumps(summary) + "\n", encoding="utf-8")
    status = summary["status"]
    if not quiet:
        con = _out()
        con.print(_summary_table(scn.name, summary))
        if status != "ok":
            con.print(f"[bold red]{escape(summary.get('status_message', status))}[/]")
        files = ", ".join(written)
        if figures:
            files += f", figures/ ({len(figures)} files)"
        con.print(f"wrote {escape(str(outdir))}/: {files}", soft_wrap=True)
    if skipped is not None and opts.figures:
        _err().print(f"figures skipped: {escape(skipped)}")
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
    Proposition 1 is advisory (a conservative sufficient condition): reported, not counted.
    """
    from .scenario import ADVISORY_CHECKS

    scn = _load(scenario, sets)
    rep = scn.check()
    required = [c for c in rep if c.name not in ADVISORY_CHECKS]
    ok = all(c.passed for c in required)
    if as_json:
        checks = [{**c.to_dict(), "advisory": c.name in ADVISORY_CHECKS} for c in rep]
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
        advisory = c.name in ADVISORY_CHECKS
        if c.passed:
            mark = "[green]PASS[/]"
        elif advisory:
            mark = "[yellow]WARN[/]"
        else:
            mark = "[bold red]FAIL[/]"
        value = _fmt(c.value)
        con.print(f"{mark}  {c.name:<{width}}  {value:>10}  {escape(c.detail)}", soft_wrap=True)
    failed = [c.name for c in required if not c.passed]
    adv = [c.name for c in rep if c.name in ADVISORY_CHECKS and not c.passed]
    note = (
        f"; advisory {', '.join(adv)} does not hold (a conservative sufficient condition, "
        "not counted)"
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
    from .scenario import replace_stresses

    if write is not None and write.exists() and not force:
        raise SlaftError(f"{write} exists; use --force to overwrite it")
    scn = _load(scenario, sets, force_design=True)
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
        write.write_text(text, encoding="utf-8")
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
) -> None:
    """(Re)draw the figures of a saved result into DIR/figures."""
    import xarray as xr

    nc = directory if directory.suffix == ".nc" else directory / "result.nc"
    folder = nc.parent / "figures"
    if not nc.is_file():
        raise SlaftError(f"{nc}: no such file (write it with `slaft run SCENARIO --out DIR`)")
    try:
        with xr.open_dataset(nc, engine="h5netcdf") as handle:
            ds = handle.load()
    except Exception as exc:
        if _STATE["debug"]:
            raise
        raise SlaftError(f"{nc}: cannot read the result ({_one_line(exc)})") from None
    figures, skipped = _figures(ds, folder)
    if skipped is not None:
        raise SlaftError(f"cannot draw the figures: {skipped}")
    con = _out()
    for p in figures:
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
    from .scenario import bundled_scenarios

    bundled = bundled_scenarios()
    if name not in bundled:
        raise SlaftError(
            f"{name}: not a bundled scenario (bundled: {', '.join(bundled) or 'none'})"
        )
    src = bundled[name][0]
    target = dest if dest is not None else Path(f"{name}.toml")
    if target.is_dir():
        target = target / f"{name}.toml"
    if target.exists() and not force:
        raise SlaftError(f"{target} exists; use --force to overwrite it")
    text = src.read_text(encoding="utf-8")
    if target.stem != name:  # the copy gets its own name (and so its own runs/<name>)
        text = re.sub(rf'^name = "{re.escape(name)}"$', f'name = "{target.stem}"', text,
                      count=1, flags=re.M)  # fmt: skip
    target.write_text(text, encoding="utf-8")
    _out().print(f"wrote {escape(str(target))}", soft_wrap=True)


@app.command()
@_guard
def schema(
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Write to this file instead of stdout.")
    ] = None,
) -> None:
    """Print the JSON Schema of scenario files (docs/scenario-schema.json)."""
    from .scenario import scenario_json_schema

    text = json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text, encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    app()
