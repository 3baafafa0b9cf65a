"""Parameter and Monte-Carlo sweeps: a sweep file, Dask execution, a resumable Zarr store,
success-rate reports (``docs/sweeps.md``).

Layer: above ``scenario``, ``analysis`` and ``viz``, below ``cli``.
"""

from .report import write_report
from .run import DEFAULT_BLOCK_SIZE, SweepOutcome, default_out, run_block, run_sweep
from .spec import GridPoint, SweepSpec, bundled_sweeps, load_sweep, parse_sweep, perturbed_initial
from .store import STORE_NAME, SUMMARY_VARIABLES, open_store

__all__ = [
    "DEFAULT_BLOCK_SIZE",
    "STORE_NAME",
    "SUMMARY_VARIABLES",
    "GridPoint",
    "SweepOutcome",
    "SweepSpec",
    "bundled_sweeps",
    "default_out",
    "load_sweep",
    "open_store",
    "parse_sweep",
    "perturbed_initial",
    "run_block",
    "run_sweep",
    "write_report",
]
