"""What the compiled loop knows of a Python-stepped plant: its dimension and command kind.

A plant that steps itself (``STEPPING = True``; :mod:`slaft.models.plants.template`) has no
compiled kernels, but the sensing, communication and controller kernels it is flown with are
specialised by the plant's ``DIM`` and ``INPUT`` (``dim(par)``, ``controller_command``'s
``command_<INPUT>``; :mod:`slaft.sim.contract`).  For every pair (d, command kind) of
:data:`~slaft.models.plants.template.COMMANDS` this module defines one parameter class, a
``NamedTuple`` ``(dim,)`` whose class carries ``DIM``, ``INPUT`` and ``KIND``: it stands in
``Parameters.plant`` for the Python plant, so the loop dispatches on it as on a compiled
plant's ``Params``, and one compiled loop serves every Python plant of that dimension and
command kind (cached under ``loops/<KIND>-<controller>-<sensor>-<comm>-<stamp>``).
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

from .template import COMMANDS

__all__ = ["INTERFACES", "interface"]

#: (d, command kind) → the parameter class of a Python plant of that dimension and command
#: kind.  Each class is a module attribute of its own name, so numba's cache pickles it.
INTERFACES: dict[tuple[int, str], type] = {}

for _d in (2, 3):
    for _kind in COMMANDS:
        _name = f"Held{_d}D" + "".join(w.capitalize() for w in _kind.split("-"))
        _cls = namedtuple(_name, ["dim"], module=__name__)  # type: ignore[misc]
        _cls.KIND = f"python-{_d}d-{_kind}"  # the name of the loop in the cache
        _cls.DIM, _cls.INPUT, _cls.STATE, _cls.INPUTS = _d, _kind, (), ()
        globals()[_name] = INTERFACES[(_d, _kind)] = _cls
del _d, _kind, _name, _cls


def interface(dim: int, kind: str) -> Any:
    """The parameter record standing for a Python plant of dimension ``dim`` and command
    kind ``kind`` (a key of ``COMMANDS``) in the compiled loop."""
    return INTERFACES[(dim, kind)](dim)
