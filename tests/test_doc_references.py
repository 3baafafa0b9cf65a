"""Cross-references stay true: every ``docs/<page>.md`` named in the sources and docs exists,
every section it names (``docs/x.md, "Title"``, ``docs/x.md ("Title")``, ``docs/x.md
"Title"``) is a heading of that page, and every ``slaft.…`` name in backticks in the docs and
docstrings imports."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SOURCES = [*sorted((ROOT / "src").rglob("*.py")), *sorted((ROOT / "src").rglob("*.toml")),
           *sorted(DOCS.glob("*.md")), ROOT / "README.md"]  # fmt: skip
REF = re.compile(r"""docs/([\w-]+\.md)(?:(?:,\s*|\s*\(\s*|\s+)["“]([^"”\n]+)["”])?""")
NAME = re.compile(r"`~?(slaft\.[a-z_]\w*(?:\.\w+)*)(?:\(\))?`")


def _headings(page: Path) -> set[str]:
    return {
        re.sub(r"[`*]", "", line.lstrip("#").strip()).lower()
        for line in page.read_text(encoding="utf-8").splitlines()
        if line.startswith("#")
    }


def _refs() -> list[tuple[str, str, str | None]]:
    out = []
    for src in SOURCES:
        text = src.read_text(encoding="utf-8")
        if src.suffix == ".py":  # a string literal continued on the next line
            text = re.sub(r"""["']\n\s*["']""", "", text)
        text = re.sub(r"\s*\n\s*(?:#\s*)?", " ", text)
        for m in REF.finditer(text):
            out.append((src.relative_to(ROOT).as_posix(), m.group(1), m.group(2)))
    return out


def _broken_ref(where: str, page: str, section: str | None) -> str | None:
    path = DOCS / page
    if not path.is_file():
        return f"{where} cites docs/{page}, which does not exist"
    if section is not None and not any(section.lower() in h for h in _headings(path)):
        return f'{where} cites docs/{page} "{section}", which is not a heading of it'
    return None


def test_every_docs_reference_names_a_page_and_a_section_that_exist() -> None:
    refs = _refs()
    assert len(refs) > 50 and sum(r[2] is not None for r in refs) > 20  # the patterns match
    broken = [b for r in refs if (b := _broken_ref(*r)) is not None]
    assert not broken, "\n".join(broken)


def _names() -> list[tuple[str, str]]:
    return sorted({(p.relative_to(ROOT).as_posix(), m.group(1)) for p in SOURCES
                   for m in NAME.finditer(p.read_text(encoding="utf-8"))})  # fmt: skip


def _is_argument(cls: object, attr: str) -> bool:
    """An attribute an instance gets from its constructor (e.g. ``SlaftError.key``)."""
    return isinstance(cls, type) and attr in inspect.signature(cls).parameters


def _missing(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            if not (hasattr(obj, attr) or _is_argument(obj, attr)):
                return True
            obj = getattr(obj, attr, None)
        return False
    return True


def test_every_slaft_name_in_the_docs_and_docstrings_exists() -> None:
    names = _names()
    assert len(names) > 50  # the pattern matches
    broken = [f"{page} names `{name}`, which does not exist" for page, name in names
              if _missing(name)]  # fmt: skip
    assert not broken, "\n".join(broken)
