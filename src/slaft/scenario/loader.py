"""Scenario files (TOML) → the objects of the layers below: formation, maneuver, plant,
controller, initial conditions, run settings.

A scenario file is *data*: it is parsed with :mod:`tomllib` and validated with the pydantic
models of :mod:`slaft.scenario.schema`; nothing in it is ever executed.  Every problem with a
file is raised as one :class:`~slaft.errors.ScenarioError` whose one-line message names the
key and, where it can be found in the text, the line: ``"formation.edges[3]: [2, 2] is a self
edge (bad.toml, line 9)"``.

Examples
--------
>>> scn = load_scenario("paper-3d", overrides=["sim.t_end=5"])
>>> scn.name, scn.formation.n, scn.plant, scn.sim.t_end
('paper-3d', 9, 'matrix', 5.0)
>>> parse_scenario("dim = 2\\n[formation]\\nnominal = [[0, 0]]\\nleaders = [0]\\nedges = 1\\n")
Traceback (most recent call last):
...
slaft.errors.ScenarioError: formation.edges: Input should be a valid list (scenario, line 5)
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from ..analysis.theory import SAMPLING_LIMIT, pe_alpha, proposition1, sampling_number
from ..checks import Check, CheckReport
from ..control import ControllerSettings
from ..errors import ScenarioError, SlaftError
from ..formation.bearing import bearing_laplacian_ff, bearing_localizability
from ..formation.graph import Formation
from ..formation.stress import check_assumption1, stress_blocks
from ..maneuver.feasibility import FeasibilityReport, feasibility
from ..maneuver.plan import AffineManeuver
from ..maneuver.stages import Rotation, Scaling, Shear, Stage, Translation
from ..models.airframe import Airframe
from ..sim.engine import InitialConditions, SimConfig, default_v_min, simulate
from .schema import COMPONENT_TABLES, STAGE_KINDS, ScenarioConfig

if TYPE_CHECKING:
    import xarray as xr

    from ..formation.design import StressDesign

__all__ = [
    "ADVISORY_CHECKS",
    "Scenario",
    "apply_overrides",
    "bundled_scenarios",
    "key_lines",
    "load_scenario",
    "parse_scenario",
    "replace_stresses",
    "resolve_scenario",
]

#: Checks of :meth:`Scenario.check` that are reported but do not decide ``ok``:
#: Proposition 1 is the paper's conservative *sufficient* condition (DESIGN §3.8).
ADVISORY_CHECKS = frozenset({"proposition1", "sampling.period"})

#: Default cruise velocity when ``maneuver.cruise_velocity`` is not given [m/s, along +x].
DEFAULT_CRUISE_SPEED = 15.0

Loc = tuple[str | int, ...]


# =============================================================================== TOML text
def _split_key(raw: str) -> list[str]:
    """Split a (possibly dotted, possibly quoted) TOML key into its parts."""
    parts: list[str] = []
    cur = ""
    i = 0
    s = raw.strip()
    while i < len(s):
        c = s[i]
        if c in "\"'":
            j = s.find(c, i + 1)
            while c == '"' and j > 0 and s[j - 1] == "\\":
                j = s.find(c, j + 1)
            j = len(s) if j < 0 else j
            cur += s[i + 1 : j]
            i = j + 1
            continue
        if c == ".":
            parts.append(cur.strip())
            cur = ""
        else:
            cur += c
        i += 1
    parts.append(cur.strip())
    return parts


def _find_outside_strings(s: str, ch: str) -> int:
    """Index of the first ``ch`` in ``s`` outside quotes (-1 if none)."""
    quote = ""
    i = 0
    while i < len(s):
        c = s[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == ch:
            return i
        elif c == "#":
            return -1
        i += 1
    return -1


@dataclass
class _Array:
    path: Loc
    index: int = 0
    pending: bool = True


class _Scanner:
    """Maps key paths of a TOML text to line numbers (a light reader, not a parser).

    Records the line of every table header, every key and every element of an array value
    (nested arrays too), under paths like ``("maneuver", "stages", 1, "matrix", 0)``; and the
    line span of every key's value (for :func:`replace_stresses`).
    """

    def __init__(self, text: str) -> None:
        self.lines: dict[Loc, int] = {}
        self.spans: dict[Loc, tuple[int, int]] = {}
        self.headers: dict[Loc, int] = {}
        self._aot: dict[Loc, int] = {}
        self._stack: list[_Array | None] = []  # None = inline table
        self._ml = ""
        self._key: Loc | None = None
        self.current: Loc = ()
        for no, line in enumerate(text.splitlines(), 1):
            self._line(no, line)

    def _resolve(self, keys: list[str]) -> Loc:
        res: list[str | int] = []
        for k, key in enumerate(keys):
            res.append(key)
            t = tuple(res)
            if t in self._aot and k < len(keys) - 1:
                res.append(self._aot[t] - 1)
        return tuple(res)

    def _line(self, no: int, line: str) -> None:
        if self._ml or self._stack:
            self._value(no, line, 0)
            return
        s = line.strip()
        if not s or s.startswith("#"):
            return
        if s.startswith("[["):
            end = s.find("]]")
            path = self._resolve(_split_key(s[2:end]))
            idx = self._aot.get(path, 0)
            self._aot[path] = idx + 1
            self.current = (*path, idx)
            self.lines.setdefault(path, no)
            self.lines[self.current] = no
            self.headers[self.current] = no
            return
        if s.startswith("["):
            end = s.find("]")
            self.current = self._resolve(_split_key(s[1:end]))
            self.lines.setdefault(self.current, no)
            self.headers[self.current] = no
            return
        eq = _find_outside_strings(s, "=")
        if eq < 0:
            return
        keys = _split_key(s[:eq])
        base = self.current
        for k in range(1, len(keys)):
            self.lines.setdefault((*base, *keys[:k]), no)
        full = (*base, *keys)
        self.lines.setdefault(full, no)
        self._key = full
        self.spans[full] = (no, no)
        self._value(no, s, eq + 1)

    def _value(self, no: int, s: str, i: int) -> None:
        while i < len(s):
            if self._ml:
                j = s.find(self._ml, i)
                if j < 0:
                    break
                i = j + 3
                self._ml = ""
                continue
            c = s[i]
            if c in " \t\r":
                i += 1
                continue
            if c == "#":
                break
            top = self._stack[-1] if self._stack else None
            if c in "]}":
                if self._stack:
                    self._stack.pop()
                i += 1
                continue
            if top is not None and top.pending and c != ",":
                self.lines.setdefault((*top.path, top.index), no)
                top.pending = False
            if c == ",":
                if top is not None:
                    top.index += 1
                    top.pending = True
                i += 1
            elif c == "[":
                if top is not None:
                    path: Loc = (*top.path, top.index)
                elif not self._stack and self._key is not None:
                    path = self._key
                else:
                    path = ()
                self._stack.append(_Array(path))
                i += 1
            elif c == "{":
                self._stack.append(None)
                i += 1
            elif s.startswith('"""', i) or s.startswith("'''", i):
                self._ml = s[i : i + 3]
                i += 3
            elif c == '"':
                j = i + 1
                while j < len(s) and s[j] != '"':
                    j += 2 if s[j] == "\\" else 1
                i = j + 1
            elif c == "'":
                j = s.find("'", i + 1)
                i = len(s) if j < 0 else j + 1
            else:
                i += 1
        if self._key is not None and self._key in self.spans:
            self.spans[self._key] = (self.spans[self._key][0], no)
        if not self._stack and not self._ml:
            self._key = None


def key_lines(text: str) -> dict[Loc, int]:
    """Line number (1-based) of every table, key and array element of a TOML text.

    Examples
    --------
    >>> lines = key_lines('dim = 2\\n[formation]\\nedges = [\\n  [0, 1],\\n  [1, 2],\\n]\\n')
    >>> lines[("formation", "edges")], lines[("formation", "edges", 1)]
    (3, 5)
    """
    return _Scanner(text).lines


# =============================================================================== errors
def _key_str(loc: Loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out


@dataclass(frozen=True)
class _Source:
    """Where a scenario came from, to put a key's line into an error message."""

    label: str
    text: str
    overridden: frozenset[Loc] = frozenset()
    lines: dict[Loc, int] = field(default_factory=dict)

    def where(self, loc: Loc) -> str:
        for k in range(len(loc), 0, -1):
            if loc[:k] in self.overridden:
                return f"{self.label}, set by --set {_key_str(loc[:k])}"
        for k in range(len(loc), 0, -1):
            if loc[:k] in self.lines:
                return f"{self.label}, line {self.lines[loc[:k]]}"
        return self.label

    def error(self, loc: Loc, msg: str) -> ScenarioError:
        """A one-line :class:`ScenarioError` ``"<key>: <msg> (<file>, line N)"``."""
        key = _key_str(loc)
        msg = " ".join(str(msg).split())
        if key and msg.startswith(key):
            text = msg
        elif key:
            text = f"{key}: {msg}"
        else:
            text = msg
        return ScenarioError(f"{text} ({self.where(loc)})")


_PYDANTIC_MESSAGES = {
    "missing": "required key is missing",
    "extra_forbidden": "unknown key (not part of the scenario format; see docs/scenarios.md)",
}


def _from_validation_error(src: _Source, exc: ValidationError) -> ScenarioError:
    errors = exc.errors(include_url=False)
    err = errors[0]
    loc: list[str | int] = []
    raw = list(err["loc"])
    for k, part in enumerate(raw):
        # discriminated unions insert the tag ("shear") after the list index
        if isinstance(part, str) and part in STAGE_KINDS and k > 0 and isinstance(raw[k - 1], int):
            continue
        # ... and the component's kind after its table ([plant], [controller])
        if k == 1 and raw[0] in COMPONENT_TABLES and part in COMPONENT_TABLES[raw[0]]:
            continue
        loc.append(part)
    msg = _PYDANTIC_MESSAGES.get(err["type"], err["msg"])
    if err["type"] == "union_tag_invalid" and tuple(loc) in {(t,) for t in COMPONENT_TABLES}:
        tag = "scheme" if loc[0] == "controller" else "kind"
        loc.append(tag)
        ctx = err.get("ctx", {})
        msg = f"must be one of {ctx.get('expected_tags', '?')}, got {ctx.get('tag', '?')!r}"
    if err["type"] == "extra_forbidden":
        msg = f"unknown key {loc[-1]!r} (not part of the scenario format; see docs/scenarios.md)"
    more = len(errors) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return src.error(tuple(loc), msg)


# =============================================================================== sources
def _scenario_dir() -> Path:
    return Path(str(resources.files("slaft").joinpath("scenarios")))


def _description(text: str) -> str:
    for line in text.splitlines():
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            return s.lstrip("#").strip()
        break
    return ""


def bundled_scenarios() -> dict[str, tuple[Path, str]]:
    """The scenarios shipped with slaft: ``{name: (path, one-line description)}``.

    The description is the first comment line of the file.

    Examples
    --------
    >>> sorted(bundled_scenarios())[:2]
    ['gap-2d', 'paper-2d']
    """
    out: dict[str, tuple[Path, str]] = {}
    folder = _scenario_dir()
    if not folder.is_dir():
        return out
    for p in sorted(folder.glob("*.toml"), key=lambda q: q.stem):
        try:
            desc = _description(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            desc = ""
        out[p.stem] = (p, desc)
    return out


def resolve_scenario(name_or_path: str | Path) -> Path:
    """The file of a scenario given as a path or as the name of a bundled scenario.

    A path that exists wins over a bundled name.

    Raises
    ------
    ScenarioError
        Neither an existing file nor a bundled scenario.
    """
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    if p.exists():
        raise ScenarioError(f"{name_or_path}: is a directory, not a scenario file")
    bundled = bundled_scenarios()
    name = str(name_or_path)
    for cand in (name, name.removesuffix(".toml")):
        if cand in bundled:
            return bundled[cand][0]
    raise ScenarioError(
        f"{name_or_path}: no such file, and not a bundled scenario "
        f"(bundled: {', '.join(bundled) or 'none'}; `slaft list` shows them)"
    )


def _parse_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word: take it as a string (--set controller.scheme=perturbed)


def _override_path(key: str) -> Loc:
    parts: list[str | int] = []
    for p in key.split("."):
        p = p.strip()
        if not p:
            raise ScenarioError(f"--set {key}: empty part in the key path")
        parts.append(int(p) if p.isdigit() else p)
    return tuple(parts)


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> set[Loc]:
    """Apply ``key.path=value`` overrides (value parsed as a TOML value) to parsed TOML data.

    Missing tables are created; an integer part indexes an array (``maneuver.stages.0.t1``).
    A value that is not valid TOML is taken as a string.  Returns the overridden paths.

    Examples
    --------
    >>> d = {"sim": {"t_end": 170}}
    >>> sorted(apply_overrides(d, ["sim.t_end=20", "controller.scheme=perturbed"]))
    [('controller', 'scheme'), ('sim', 't_end')]
    >>> d
    {'sim': {'t_end': 20}, 'controller': {'scheme': 'perturbed'}}
    """
    done: set[Loc] = set()
    for item in overrides:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item}: expected KEY=VALUE, e.g. sim.t_end=20")
        path = _override_path(key)
        value = _parse_value(raw.strip())
        node: Any = data
        for k, part in enumerate(path[:-1]):
            here = _key_str(path[: k + 1])
            if isinstance(node, dict):
                if isinstance(part, int):
                    raise ScenarioError(
                        f"--set {key}: {_key_str(path[:k])} is a table, not an array"
                    )
                node = node.setdefault(part, {})
            elif isinstance(node, list):
                if not isinstance(part, int) or not 0 <= part < len(node):
                    raise ScenarioError(f"--set {key}: {here} does not exist")
                node = node[part]
            if not isinstance(node, dict | list):
                raise ScenarioError(f"--set {key}: {here} is not a table")
        last = path[-1]
        if isinstance(node, dict) and isinstance(last, str):
            node[last] = value
        elif isinstance(node, list) and isinstance(last, int) and 0 <= last < len(node):
            node[last] = value
        else:
            raise ScenarioError(f"--set {key}: cannot set {_key_str(path)} here")
        done.add(path)
    return done


# =============================================================================== Scenario
@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: the parts :func:`slaft.sim.simulate` takes, and their source.

    Attributes
    ----------
    name : str
        ``name`` from the file, else the file's stem.
    text : str
        The scenario file as read (before ``overrides``).
    path : Path or None
        The file, if it came from one.
    config : ScenarioConfig
        The validated file content (with overrides and defaults).
    formation : Formation
        With stresses (designed if the file says ``stresses = "design"``).
    maneuver : AffineManeuver
    plant : str
        ``"unicycle"``, ``"matrix"`` or ``"sixstate"``.
    airframe : Airframe
    controller : controller config
        The ``[controller]`` table (``slaft.control.ControllerConfig``).
    sim : SimConfig
    initial : InitialConditions
    design : StressDesign or None
        The SDP result when the stresses were designed.
    overrides : tuple of str
        The ``key=value`` overrides applied.
    sensing, communication : component config or None
        The sampled sensor and communication (``[sensing]``, ``[communication]``,
        docs/sensing.md); None: ideal.
    """

    name: str
    text: str
    path: Path | None
    config: ScenarioConfig
    formation: Formation
    maneuver: AffineManeuver
    plant: str
    airframe: Airframe
    controller: ControllerSettings
    sim: SimConfig
    initial: InitialConditions
    design: StressDesign | None = None
    overrides: tuple[str, ...] = ()
    sensing: Any = None
    communication: Any = None

    @property
    def dim(self) -> int:
        """Space dimension."""
        return self.formation.d

    @property
    def description(self) -> str:
        """``description`` from the file, else its first comment line."""
        return self.config.description or _description(self.text)

    @property
    def v_min(self) -> float:
        """Effective stall speed [m/s] (``sim.v_min``, or the plant's default)."""
        if self.sim.v_min is not None:
            return float(self.sim.v_min)
        return default_v_min(self.plant)

    def simulate(self, progress: Any = None) -> xr.Dataset:
        """Run :func:`slaft.sim.simulate` on this scenario.

        The result's attributes also hold the scenario text (``scenario``), its name
        (``scenario_name``) and the overrides (``scenario_overrides``, JSON).
        """
        ds = simulate(
            self.formation,
            self.maneuver,
            self.initial,
            plant=self.config.plant,
            controller=self.controller,
            sim=self.sim,
            sensor=self.sensing,
            communication=self.communication,
            progress=progress,
        )
        ds.attrs["scenario"] = self.text
        ds.attrs["scenario_name"] = self.name
        ds.attrs["scenario_overrides"] = json.dumps(list(self.overrides))
        return ds

    # ------------------------------------------------------------------ checks
    def target_times(self) -> NDArray[np.float64]:
        """The grid on which the target is checked: 0..t_end every ``sim.record_interval``."""
        step = min(self.sim.record_interval, self.sim.t_end / 2)
        k = max(2, math.ceil(self.sim.t_end / step - 1e-9) + 1)
        return np.linspace(0.0, self.sim.t_end, k)

    def feasibility(self) -> FeasibilityReport:
        """:func:`slaft.maneuver.feasibility` over [0, t_end] with the stall speed v_min."""
        vmin = self.v_min
        return feasibility(
            self.maneuver,
            self.formation.nominal,
            self.formation.edges,
            self.sim.t_end,
            stall_speed=vmin if vmin > 0 else None,
        )

    def _lbff_min(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray]:
        """λ_min(L_Bff(p*(t))) on the grid, and the stack L_Bff(p*(t)) itself."""
        f = self.formation
        p, _, _ = self.maneuver.targets(f.nominal, t)
        size = (f.d * f.n) ** 2
        block = max(1, 4_000_000 // size)
        parts = [bearing_laplacian_ff(f, p[k : k + block]) for k in range(0, t.size, block)]
        lff = np.concatenate(parts, axis=0)
        return np.linalg.eigvalsh(lff)[:, 0], lff

    def check(self) -> CheckReport:
        """Every a-priori check of the scenario, each with its number.

        Assumption 1 (``assumption1.*``, :func:`slaft.formation.check_assumption1`: affine
        span of r and of the leaders, equilibrium, Ω ⪰ 0, rank, Ω_ff ≻ 0 = affine
        localizability, which is invariant under the affine target), the neighbours'
        separation at t = 0 (``assumption2.initial_separation``) and along the target
        (``assumption3.target_separation``, inf ‖e_ij*(t)‖ > 0), bearing localizability at
        the nominal (``bearing.nominal``) and along the target p*(t) sampled every
        ``sim.record_interval`` (``bearing.target``: min λ_min L_Bff), the PE condition on the
        target trajectory (``pe.target``, window ``sim.pe_window``), the fixed-wing
        feasibility of the maneuver with stall speed v_min (``maneuver.feasibility``) and
        Proposition 1 (``proposition1``, advisory: see :data:`ADVISORY_CHECKS`).
        """
        f = self.formation
        d, fol = f.d, f.followers
        checks: list[Check] = [
            Check(f"assumption1.{c.name}", c.passed, c.value, c.detail)
            for c in check_assumption1(f)
        ]
        # separation at t = 0 (bearings must be defined: neighbours never coincide)
        p0, v0, _ = self.maneuver.targets(f.nominal, [0.0])
        pos0 = p0[0].copy()
        pos0[fol] = self.initial.positions[0]
        e = f.edges
        dist = np.linalg.norm(pos0[e[:, 1]] - pos0[e[:, 0]], axis=1)
        k = int(np.argmin(dist))
        iota = self.sim.safety_distance
        ok = bool(dist[k] > iota)
        checks.append(
            Check(
                "assumption2.initial_separation",
                ok,
                float(dist[k]),
                f"the closest neighbours at t = 0 are agents {e[k, 0]} and {e[k, 1]}, "
                f"{dist[k]:.4g} m apart {'>' if ok else '<='} the safety distance {iota:g} m",
            )
        )
        rep = self.feasibility()
        i, j = rep.min_distance_pair
        ok = rep.min_distance > 0 and not rep.degenerate_edge
        checks.append(
            Check(
                "assumption3.target_separation",
                ok,
                rep.min_distance,
                f"inf_t ‖e_ij*(t)‖ = {rep.min_distance:.4g} m (agents {i} and {j} at "
                f"t = {rep.min_distance_time:.4g} s): the desired bearings are "
                f"{'defined' if ok else 'undefined'} along the target",
            )
        )
        b = bearing_localizability(f)
        checks.append(Check("bearing.nominal", b.passed, b.value, b.detail))
        t = self.target_times()
        lam, lff = self._lbff_min(t)
        kk = int(np.argmin(lam))
        ok = bool(lam[kk] > 1e-9)
        checks.append(
            Check(
                "bearing.target",
                ok,
                float(lam[kk]),
                f"min over t in [0, {t[-1]:g}] s of λ_min(L_Bff(p*(t))) = {lam[kk]:.4g} at "
                f"t = {t[kk]:.4g} s: "
                + (
                    "bearing localizable along the whole target"
                    if ok
                    else "L_Bff is singular on the target there (bearing localizability fails)"
                ),
            )
        )
        periods = [
            1.0 / p.rate_hz if p.rate_hz is not None else self.sim.dt
            for p in (self.sensing, self.communication)
            if p is not None
        ]
        if periods:
            lam_max = float(np.linalg.eigvalsh(lff)[:, -1].max())
            period = max(periods)
            k_delta = self.controller.k_delta
            num = sampling_number(period, k_delta, lam_max)
            ok = num < SAMPLING_LIMIT
            checks.append(
                Check(
                    "sampling.period",
                    ok,
                    num,
                    f"T·k_δ·λ_max(L_Bff) = {period:g} s × {k_delta:g} × {lam_max:.4g} = "
                    f"{num:.3g} "
                    + (
                        f"< {SAMPLING_LIMIT:g}: the sampling period is short against the "
                        "estimator's fastest mode"
                        if ok
                        else f"≥ {SAMPLING_LIMIT:g}: the sampling period is long against the "
                        "estimator's fastest mode; held messages bias the estimate in "
                        "proportion (docs/robustness.md) [advisory]"
                    ),
                )
            )
        window = self.sim.pe_window
        if t[-1] - t[0] >= window:
            pe = pe_alpha(t, lff, window)
            from ..analysis.theory import rate_bound

            gamma = rate_bound(pe.alpha, window, pe.l_bm, self.controller.k_delta)
            checks.append(
                Check(
                    "pe.target",
                    pe.holds,
                    pe.alpha,
                    f"PE along the target: min_t λ_min(∫_t^(t+T) L_Bff(p*) dτ) = {pe.alpha:.4g} "
                    f"(T = {window:g} s, worst window at t = {pe.t_worst:.4g} s)"
                    + (
                        f"; Theorem 1 rate bound γ ≥ {gamma:.3g} 1/s"
                        if pe.holds
                        else ": the PE condition fails, the estimator need not converge"
                    ),
                )
            )
        else:
            checks.append(
                Check(
                    "pe.target",
                    False,
                    None,
                    f"not evaluated: sim.t_end = {t[-1]:g} s is shorter than the PE window "
                    f"sim.pe_window = {window:g} s",
                )
            )
        lines = rep.lines()
        checks.append(
            Check(
                "maneuver.feasibility",
                rep.ok(),
                rep.min_speed,
                " ".join(lines[:2]).rstrip("."),
            )
        )
        # Proposition 1 with δ(0), p̃(0), e_v(0) from the initial conditions
        _, _, om_fl, om_ff = stress_blocks(f)
        del om_fl
        lam_ff = float(np.linalg.eigvalsh(om_ff)[0])
        delta0 = self.initial.estimates[0] - self.initial.positions[0]
        ptilde0 = self.initial.positions[0] - p0[0][fol]
        if d == 3:
            h = self.initial.headings[0]
            al, be = h[:, 0], h[:, 1]
            hv = np.stack([np.cos(al) * np.cos(be), np.cos(al) * np.sin(be), np.sin(al)], -1)
            ev0 = self.initial.speeds[0][:, None] * hv - v0[0][fol]  # type: ignore[index]
        else:
            ev0 = np.zeros_like(ptilde0)  # the unicycle's velocity is an input, not a state
        c = proposition1(
            self.controller.k_p,
            lam_ff,
            f.n_f,
            delta0,
            ptilde0,
            ev0,
            om_ff,
            rep.min_distance,
            iota,
        )
        checks.append(Check("proposition1", c.passed, c.value, c.detail + " [advisory]"))
        return CheckReport(checks)


# =============================================================================== reading
def _read(source: str | Path) -> tuple[str, Path, str]:
    path = resolve_scenario(source)
    label = path.name
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read the file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{label}: not a text file (not UTF-8: byte {raw[exc.start]:#04x} at offset "
            f"{exc.start}); a scenario is a TOML text file"
        ) from None
    return text, path, label


def load_scenario(
    source: str | Path, overrides: Sequence[str] = (), *, force_design: bool = False
) -> Scenario:
    """Read, validate and build a scenario.

    Parameters
    ----------
    source : str or Path
        A path to a TOML file, or the name of a bundled scenario (see
        :func:`bundled_scenarios`).
    overrides : sequence of str
        ``"key.path=value"`` items applied to the parsed file before validation
        (:func:`apply_overrides`), e.g. ``"sim.t_end=20"``.
    force_design : bool
        Design the stresses with the SDP even if the file gives them (``slaft design``).

    Raises
    ------
    ScenarioError
        Anything wrong with the file, with the key and line in the message.
    """
    text, path, label = _read(source)
    return parse_scenario(
        text, name=path.stem, path=path, label=label, overrides=overrides,
        force_design=force_design,
    )  # fmt: skip


def parse_scenario(
    text: str,
    *,
    name: str = "scenario",
    path: Path | None = None,
    label: str | None = None,
    overrides: Sequence[str] = (),
    force_design: bool = False,
) -> Scenario:
    """Validate and build a scenario from its TOML text (see :func:`load_scenario`)."""
    label = label or name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: not valid TOML: {exc}") from None
    try:
        lines = _Scanner(text).lines
    except Exception:  # pragma: no cover - line numbers are a courtesy, never an obstacle
        lines = {}
    overridden = apply_overrides(data, overrides)
    src = _Source(label, text, frozenset(overridden), lines)
    try:
        cfg = ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        raise _from_validation_error(src, exc) from None
    return _Builder(src, cfg, force_design).build(
        name=cfg.name or name, text=text, path=path, overrides=tuple(overrides)
    )


# =============================================================================== building
_KEY_IN_MESSAGE = re.compile(r"^(sim|controller|initial|sensing|communication)\.(\w+)")


def _loc_from_message(msg: str, default: Loc) -> Loc:
    m = _KEY_IN_MESSAGE.match(msg)
    return (m.group(1), m.group(2)) if m else default


class _Builder:
    def __init__(self, src: _Source, cfg: ScenarioConfig, force_design: bool) -> None:
        self.src = src
        self.cfg = cfg
        self.force_design = force_design

    def fail(self, loc: Loc, msg: str) -> ScenarioError:
        return self.src.error(loc, msg)

    # ------------------------------------------------------------------ helpers
    def rows(self, loc: Loc, value: list[list[float]], nrows: int, ncols: int,
             what: str) -> NDArray:  # fmt: skip
        if len(value) != nrows:
            raise self.fail(loc, f"needs {nrows} rows ({what}), got {len(value)}")
        for k, row in enumerate(value):
            if len(row) != ncols:
                raise self.fail((*loc, k), f"needs {ncols} numbers, got {len(row)}")
        return np.array(value, dtype=float).reshape(nrows, ncols)

    def vector(self, loc: Loc, value: list[float], n: int, what: str) -> NDArray:
        if len(value) != n:
            raise self.fail(loc, f"needs {n} numbers ({what}), got {len(value)}")
        return np.array(value, dtype=float)

    def edges(self, loc: Loc, value: list[list[int]], n: int,
              seen: dict[tuple[int, int], str]) -> NDArray:  # fmt: skip
        for k, (i, j) in enumerate(value):
            here = (*loc, k)
            for v in (i, j):
                if not 0 <= v < n:
                    raise self.fail(here, f"[{i}, {j}]: agent index {v} out of range 0..{n - 1}")
            if i == j:
                raise self.fail(here, f"[{i}, {j}] is a self edge")
            key = (min(i, j), max(i, j))
            if key in seen:
                raise self.fail(here, f"[{i}, {j}] repeats {seen[key]}")
            seen[key] = _key_str(here)
        return np.array(value, dtype=np.int64).reshape(-1, 2)

    # ------------------------------------------------------------------ parts
    def formation(self) -> tuple[Formation, StressDesign | None]:
        spec = self.cfg.formation
        F: Loc = ("formation",)
        nom = spec.nominal
        d = self.cfg.dim if self.cfg.dim is not None else len(nom[0])
        if d not in (2, 3):
            raise self.fail((*F, "nominal", 0), f"has {d} coordinates; dim must be 2 or 3")
        for k, row in enumerate(nom):
            if len(row) != d:
                raise self.fail(
                    (*F, "nominal", k), f"has {len(row)} coordinates, expected dim = {d}"
                )
        r = np.array(nom, dtype=float)
        n = r.shape[0]
        if n < d + 2:
            raise self.fail(
                (*F, "nominal"), f"needs at least dim+2 = {d + 2} agents (d+1 leaders and a "
                f"follower), got {n}",
            )  # fmt: skip
        scale = max(float(np.abs(r).max()), 1.0)
        diff = np.linalg.norm(r[:, None] - r[None], axis=-1)
        iu = np.triu_indices(n, 1)
        close = np.flatnonzero(diff[iu] <= 1e-9 * scale)
        if close.size:
            i, j = int(iu[0][close[0]]), int(iu[1][close[0]])
            raise self.fail(
                (*F, "nominal", j), f"agents {i} and {j} coincide (both at {r[i].tolist()})"
            )
        lead = spec.leaders
        for k, v in enumerate(lead):
            if not 0 <= v < n:
                raise self.fail((*F, "leaders", k), f"agent {v} out of range 0..{n - 1}")
            if v in lead[:k]:
                raise self.fail((*F, "leaders", k), f"agent {v} is listed twice")
        if len(lead) < d + 1:
            raise self.fail(
                (*F, "leaders"), f"at least dim+1 = {d + 1} leaders are needed to affinely "
                f"span R^{d}, got {len(lead)}",
            )  # fmt: skip
        if len(lead) >= n:
            raise self.fail((*F, "leaders"), "every agent is a leader: at least one follower is "
                            "needed")  # fmt: skip
        seen: dict[tuple[int, int], str] = {}
        e = self.edges((*F, "edges"), spec.edges, n, seen)
        es = self.edges((*F, "sensing_edges"), spec.sensing_edges, n, seen)
        given = spec.stresses != "design" and not self.force_design
        if given and isinstance(spec.stresses, list) and len(spec.stresses) != len(e):
            raise self.fail(
                (*F, "stresses"), f"{len(spec.stresses)} values for {len(e)} edges (one stress "
                "per entry of formation.edges, in order)",
            )  # fmt: skip
        w = np.array(spec.stresses, dtype=float) if given else None
        try:
            bare = Formation.from_parts(r, e, lead, None, es if es.size else None)
        except SlaftError as exc:
            key = (*F, "edges") if "disconnected" in str(exc) else F
            raise self.fail(key, str(exc)) from None
        pre = check_assumption1(bare)
        for name, key in (("nominal.affine_span", "nominal"), ("leaders.affine_span", "leaders")):
            c = pre[name]
            if not c.passed:
                raise self.fail((*F, key), c.detail)
        design = None
        if w is None:
            design, w = self.design(r, e, lead)
        f = Formation.from_parts(r, e, lead, w, es if es.size else None)
        rep = check_assumption1(f)
        if not rep.ok:
            bad = rep.failed[0]
            what = "the designed stress" if design is not None else "the given stresses"
            raise self.fail((*F, "stresses"), f"{what} violate Assumption 1 ({bad.name}): "
                            f"{bad.detail}")  # fmt: skip
        return f, design

    def design(self, r: NDArray, e: NDArray, lead: list[int]) -> tuple[StressDesign, NDArray]:
        loc: Loc = ("formation", "stresses")
        try:
            from ..formation.design import design_stress, equilibrium_stress_basis
        except ImportError:  # pragma: no cover - design.py is part of slaft
            raise self.fail(loc, '"design" needs slaft.formation.design_stress, which is not '
                            "available in this installation") from None  # fmt: skip
        opt = self.cfg.design
        try:
            des = design_stress(
                r, e, lead, objective=opt.objective, normalization=opt.normalization,
                value=opt.value, solver=opt.solver, formulation=opt.formulation,
            )  # fmt: skip
        except SlaftError as exc:
            raise self.fail(loc, f"stress design failed: {exc}") from None
        index = {(min(i, j), max(i, j)): k for k, (i, j) in enumerate(des.edges.tolist())}
        w = np.array([des.stresses[index[(min(i, j), max(i, j))]] for i, j in e.tolist()])
        # remove the solver's residual: project onto the equilibrium stresses exactly
        basis = equilibrium_stress_basis(r, e)
        w = basis @ (basis.T @ w)
        wmax = float(np.abs(w).max())
        w[np.abs(w) < 1e-9 * wmax] = 0.0
        return des, w

    def maneuver(self, d: int) -> AffineManeuver:
        spec = self.cfg.maneuver
        M: Loc = ("maneuver",)
        if isinstance(spec.A0, float):
            A0 = spec.A0 * np.eye(d)
        else:
            A0 = self.rows((*M, "A0"), spec.A0, d, d, f"A0 is {d} x {d}")
        b0 = np.zeros(d) if spec.b0 is None else self.vector((*M, "b0"), spec.b0, d, "one per axis")
        cv = (
            DEFAULT_CRUISE_SPEED * np.eye(d)[0]
            if spec.cruise_velocity is None
            else self.vector((*M, "cruise_velocity"), spec.cruise_velocity, d, "one per axis")
        )
        stages: list[Stage] = []
        for k, st in enumerate(spec.stages):
            loc = (*M, "stages", k)
            try:
                if st.kind == "rotation":
                    if d == 2 and st.axis is not None:
                        raise self.fail((*loc, "axis"), "a 2-D rotation has no axis; remove it")
                    if d == 3 and st.axis is None:
                        raise self.fail(loc, "a 3-D rotation needs an axis, e.g. axis = [1, 0, 0]")
                    axis = None if st.axis is None else self.vector(
                        (*loc, "axis"), st.axis, 3, "x, y, z")  # fmt: skip
                    stages.append(Rotation(st.t0, st.t1, math.radians(st.angle_deg), axis=axis))
                elif st.kind == "scaling":
                    fac: Any = st.factor
                    if isinstance(fac, list):
                        fac = self.vector((*loc, "factor"), fac, d, "one factor per axis")
                    stages.append(Scaling(st.t0, st.t1, fac))
                elif st.kind == "shear":
                    S = self.rows((*loc, "matrix"), st.matrix, d, d, f"a {d} x {d} matrix")
                    stages.append(Shear(st.t0, st.t1, S))
                else:
                    off = self.vector((*loc, "offset"), st.offset, d, "one per axis")
                    stages.append(Translation(st.t0, st.t1, off))
            except ScenarioError:
                raise
            except SlaftError as exc:
                raise self.fail(loc, str(exc)) from None
        try:
            return AffineManeuver(d, A0=A0, b0=b0, cruise_velocity=cv, stages=stages)
        except SlaftError as exc:
            msg = str(exc)
            key = next((k for k in ("A0", "b0", "cruise_velocity") if msg.startswith(k)), None)
            raise self.fail((*M, key) if key else M, msg) from None

    def plant(self, d: int) -> tuple[str, Airframe]:
        spec = self.cfg.plant
        kind = spec.kind or ("unicycle" if d == 2 else "matrix")
        if d == 2 and kind != "unicycle":
            raise self.fail(("plant", "kind"), f'"{kind}" is a 3-D plant; a 2-D scenario uses '
                            '"unicycle"')  # fmt: skip
        if d == 3 and kind == "unicycle":
            raise self.fail(("plant", "kind"), '"unicycle" is a 2-D plant; a 3-D scenario uses '
                            '"matrix" or "sixstate"')  # fmt: skip
        try:
            af = Airframe(mass=spec.mass, wing_area=spec.wing_area, cd0=spec.cd0, rho=spec.rho,
                          g=spec.g)  # fmt: skip
        except SlaftError as exc:
            m = re.match(r"Airframe\.(\w+)", str(exc))
            raise self.fail(("plant", m.group(1)) if m else ("plant",), str(exc)) from None
        return kind, af

    def controller(self) -> ControllerSettings:
        return self.cfg.controller

    def sim(self) -> SimConfig:
        try:
            return SimConfig(**self.cfg.sim.model_dump())
        except SlaftError as exc:
            raise self.fail(_loc_from_message(str(exc), ("sim",)), str(exc)) from None

    def sampled(self, sim: SimConfig) -> tuple[Any, Any]:
        """The [sensing] / [communication] tables, their timing checked against sim.dt."""
        out: list[Any] = []
        for table in ("sensing", "communication"):
            part = getattr(self.cfg, table)
            if part is not None:
                try:
                    part.timing(sim.dt)
                except SlaftError as exc:
                    raise self.fail(_loc_from_message(str(exc), (table,)), str(exc)) from None
                if sim.method != "rk4":
                    raise self.fail(
                        (table,), "sampled sensing and messages need sim.method = 'rk4'"
                    )
            out.append(part)
        return out[0], out[1]

    def check_speed(self, f: Formation, man: AffineManeuver, sim: SimConfig, plant: str) -> None:
        if sim.v_min is not None:
            vmin, origin = float(sim.v_min), f"sim.v_min = {sim.v_min:g} m/s"
        else:
            vmin = default_v_min(plant)
            origin = f"sim.v_min = {vmin:g} m/s (the default of plant {plant!r})"
        if vmin <= 0:
            return
        try:
            rep = feasibility(man, f.nominal, f.edges, sim.t_end, stall_speed=vmin)
        except SlaftError as exc:
            raise self.fail(("maneuver",), str(exc)) from None
        t = rep.min_speed_time
        loc: Loc = ("maneuver",)
        for k, st in enumerate(self.cfg.maneuver.stages):
            if st.t0 <= t <= st.t1:
                loc = ("maneuver", "stages", k)
        if rep.stalled:
            raise self.fail(
                loc, f"desired speed of agent {rep.min_speed_agent} falls to "
                f"{rep.min_speed:.3g} m/s < {origin} at t = {t:.3g} s",
            )  # fmt: skip
        if rep.degenerate_edge:
            i, j = rep.min_distance_pair
            raise self.fail(("maneuver",), f"the desired positions of neighbours {i} and {j} "
                            f"coincide at t = {rep.min_distance_time:.3g} s")  # fmt: skip

    def initial(self, f: Formation, man: AffineManeuver, plant: str, v_min: float
                ) -> InitialConditions:  # fmt: skip
        spec = self.cfg.initial
        I: Loc = ("initial",)
        d, nf, fol = f.d, f.n_f, f.followers
        what = f"one row of {d} per follower {fol.tolist()}"
        p0, v0, _ = man.targets(f.nominal[fol], [0.0])
        p0, v0 = p0[0], v0[0]
        if spec.positions is not None and spec.position_offsets is not None:
            raise self.fail((*I, "position_offsets"), "give initial.positions or "
                            "initial.position_offsets, not both")  # fmt: skip
        if spec.estimates is not None and (
            spec.estimate_offsets is not None or spec.estimate_offset_std > 0
        ):
            key = "estimate_offsets" if spec.estimate_offsets is not None else "estimate_offset_std"
            raise self.fail((*I, key), f"give initial.estimates or initial.{key}, not both")
        rng = np.random.default_rng(spec.seed)
        if spec.positions is not None:
            pos = self.rows((*I, "positions"), spec.positions, nf, d, what)
        else:
            pos = p0.copy()
            if spec.position_offsets is not None:
                pos = pos + self.rows((*I, "position_offsets"), spec.position_offsets, nf, d, what)
        if spec.position_offset_std > 0:
            pos = pos + spec.position_offset_std * rng.standard_normal(pos.shape)
        if spec.estimates is not None:
            est = self.rows((*I, "estimates"), spec.estimates, nf, d, what)
        else:
            est = pos.copy()
            if spec.estimate_offsets is not None:
                est = est + self.rows((*I, "estimate_offsets"), spec.estimate_offsets, nf, d, what)
            if spec.estimate_offset_std > 0:
                est = est + spec.estimate_offset_std * rng.standard_normal(est.shape)
        speed0 = np.linalg.norm(v0, axis=-1)
        at_rest = speed0 <= 1e-9
        if spec.headings_deg is not None:
            beta = np.radians(self.vector((*I, "headings_deg"), spec.headings_deg, nf,
                                          f"one per follower {fol.tolist()}"))  # fmt: skip
        elif at_rest.any():
            k = int(fol[np.flatnonzero(at_rest)[0]])
            raise self.fail((*I, "headings_deg"), f"the target of follower {k} is at rest at "
                            "t = 0: give initial.headings_deg")  # fmt: skip
        else:
            beta = np.arctan2(v0[:, 1], v0[:, 0])
        speeds = None
        if d == 2:
            for key in ("flight_path_deg", "speeds"):
                if getattr(spec, key) is not None:
                    raise self.fail((*I, key), "only for 3-D plants (the unicycle's speed is "
                                    "an input)")  # fmt: skip
            heads = beta
        else:
            if spec.flight_path_deg is not None:
                alpha = np.radians(self.vector((*I, "flight_path_deg"), spec.flight_path_deg,
                                               nf, "one per follower"))  # fmt: skip
            elif at_rest.any():
                raise self.fail((*I, "flight_path_deg"), "the target is at rest at t = 0: give "
                                "initial.flight_path_deg")  # fmt: skip
            else:
                alpha = np.arcsin(np.clip(v0[:, 2] / np.maximum(speed0, 1e-300), -1, 1))
            if spec.speeds is not None:
                speeds = self.vector((*I, "speeds"), spec.speeds, nf, "one per follower")
                if np.any(speeds <= 0):
                    raise self.fail((*I, "speeds"), "speeds must be positive")
            elif at_rest.any():
                raise self.fail((*I, "speeds"), "the target is at rest at t = 0: give "
                                "initial.speeds")  # fmt: skip
            else:
                speeds = speed0
            slow = np.flatnonzero(speeds <= v_min)
            if slow.size:
                k = int(slow[0])
                raise self.fail(
                    (*I, "speeds"), f"follower {int(fol[k])} starts at {speeds[k]:.3g} m/s, at or "
                    f"below the stall speed sim.v_min = {v_min:g} m/s",
                )  # fmt: skip
            amax = self.cfg.sim.alpha_max_deg
            if np.any(np.abs(np.degrees(alpha)) >= amax):
                raise self.fail((*I, "flight_path_deg"), f"an initial flight-path angle is beyond "
                                f"±{amax:g}° (sim.alpha_max_deg)")  # fmt: skip
            heads = np.stack([alpha, beta], -1)
        try:
            return InitialConditions(pos, est, heads, speeds)
        except SlaftError as exc:
            raise self.fail(_loc_from_message(str(exc), I), str(exc)) from None

    def build(self, *, name: str, text: str, path: Path | None,
              overrides: tuple[str, ...]) -> Scenario:  # fmt: skip
        f, design = self.formation()
        man = self.maneuver(f.d)
        plant, af = self.plant(f.d)
        ctrl = self.controller()
        sim = self.sim()
        sensing, communication = self.sampled(sim)
        self.check_speed(f, man, sim, plant)
        vmin = float(sim.v_min) if sim.v_min is not None else default_v_min(plant)
        init = self.initial(f, man, plant, vmin)
        return Scenario(
            name=name, text=text, path=path, config=self.cfg, formation=f, maneuver=man,
            plant=plant, airframe=af, controller=ctrl, sim=sim, initial=init, design=design,
            overrides=overrides, sensing=sensing, communication=communication,
        )  # fmt: skip


# =============================================================================== writing
def _format_stresses(stresses: Sequence[float], comment: str | None) -> list[str]:
    vals = [repr(float(v)) for v in stresses]
    tail = f"  # {comment}" if comment else ""
    one = f"stresses = [{', '.join(vals)}]"
    if len(one) <= 96:
        return [one + tail]
    out = ["stresses = [" + tail]
    for k in range(0, len(vals), 4):
        out.append("    " + ", ".join(vals[k : k + 4]) + ",")
    out.append("]")
    return out


def replace_stresses(text: str, stresses: Sequence[float], *, comment: str | None = None) -> str:
    """The scenario text with ``stresses = [...]`` in ``[formation]`` replaced (or inserted).

    Everything else (comments, layout) is kept.  The result is re-parsed to make sure it is
    valid TOML with exactly these stresses.

    Examples
    --------
    >>> t = '[formation]\\nedges = [[0, 1]]\\nstresses = "design"  # todo\\n[sim]\\n'
    >>> print(replace_stresses(t, [0.5]))
    [formation]
    edges = [[0, 1]]
    stresses = [0.5]
    [sim]
    <BLANKLINE>
    """
    sc = _Scanner(text)
    lines = text.splitlines()
    new = _format_stresses(stresses, comment)
    key = ("formation", "stresses")
    if key in sc.spans:
        a, b = sc.spans[key]
        lines[a - 1 : b] = new
    elif ("formation",) in sc.headers:
        ends = [s[1] for k, s in sc.spans.items() if len(k) >= 2 and k[0] == "formation"
                and not isinstance(k[1], int)]  # fmt: skip
        at = max(ends) if ends else sc.headers[("formation",)]
        lines[at:at] = new
    else:
        raise ScenarioError("cannot place the stresses: the file has no [formation] table")
    out = "\n".join(lines) + ("\n" if text.endswith("\n") or not text else "")
    try:
        got = tomllib.loads(out)["formation"]["stresses"]
    except (tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        raise ScenarioError(f"could not write the stresses into the file: {exc}") from None
    if not np.array_equal(np.array(got, dtype=float), np.array(stresses, dtype=float)):
        raise ScenarioError("could not write the stresses into the file (re-read mismatch)")
    return out
