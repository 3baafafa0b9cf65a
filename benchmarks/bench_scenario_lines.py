"""Cost of finding key lines in pathological scenario texts (slaft.scenario.toml_lines).

Prints, for texts of growing size, the scanner's wall time and its Python-level work count
(``TomlScanner.work``), and tomllib's own time on the same text for scale.  A linear scanner
shows time and work growing like the size (x16 size -> about x16 time, never x256).

    python benchmarks/bench_scenario_lines.py
"""

from __future__ import annotations

import time
import tomllib
from collections.abc import Callable

from slaft.scenario.toml_lines import TomlScanner

SHAPES: dict[str, Callable[[int], str]] = {
    "bare key": lambda n: "[sim]\n" + "k" * n + " = 1\n",
    "quoted key": lambda n: '[sim]\n"' + "k" * n + '" = 1\n',
    "escaped quotes in a key": lambda n: '"' + '\\"' * (n // 2) + '" = 1\n',
    "long string value": lambda n: 'x = "' + "a" * n + '"\n',
    "array of numbers": lambda n: "x = [" + "1," * (n // 2) + "]\n",
    "one element per line": lambda n: "x = [\n" + "  [1, 2],\n" * (n // 10) + "]\n",
}


def _best(f: Callable[[], object], repeat: int = 3) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    sizes = (100_000, 400_000, 1_600_000)
    print(f"{'text':26s} {'chars':>10s} {'scan [s]':>9s} {'work':>9s} {'tomllib [s]':>11s}")
    for name, make in SHAPES.items():
        for n in sizes:
            text = make(n)
            scan = _best(lambda: TomlScanner(text))  # noqa: B023
            work = TomlScanner(text).work
            toml = _best(lambda: tomllib.loads(text), repeat=1)  # noqa: B023
            print(f"{name:26s} {len(text):>10,} {scan:9.3f} {work:>9,} {toml:11.3f}")


if __name__ == "__main__":
    main()
