"""Where scenarios come from: the bundled ones, a name or a path, reading a file's text."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import ScenarioError

__all__ = ["bundled_scenarios", "description", "read_scenario_file", "resolve_scenario"]


def _scenario_dir() -> Path:
    return Path(str(resources.files("slaft").joinpath("scenarios")))


def description(text: str) -> str:
    """The first comment line of a scenario text (before any key), without the ``#``."""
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
            desc = description(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            desc = ""
        out[p.stem] = (p, desc)
    return out


def resolve_scenario(name_or_path: str | Path) -> Path:
    """The file of a scenario given as a path or as the name of a bundled scenario.

    A regular file that exists wins over a bundled name; a folder of the same name does not.

    Raises
    ------
    ScenarioError
        Neither an existing file nor a bundled scenario.
    """
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    bundled = bundled_scenarios()
    name = str(name_or_path)
    for cand in (name, name.removesuffix(".toml")):
        if cand in bundled:  # a folder (or other non-file) of that name does not shadow it
            return bundled[cand][0]
    if p.is_dir():
        raise ScenarioError(f"{name_or_path}: is a directory, not a scenario file")
    if p.exists():
        raise ScenarioError(f"{name_or_path}: is not a regular file (a FIFO, socket or device), "
                            "not a scenario file")  # fmt: skip
    raise ScenarioError(
        f"{name_or_path}: no such file, and not a bundled scenario "
        f"(bundled: {', '.join(bundled) or 'none'}; `slaft list` shows them)"
    )


def read_scenario_file(source: str | Path) -> tuple[str, Path, str]:
    """``(text, path, label)`` of a scenario given by name or path (UTF-8 text only)."""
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
