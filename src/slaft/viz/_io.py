"""Writing the files of :mod:`slaft.viz` into a run directory: atomically, never through a
symbolic link.  Private to :mod:`slaft.viz`."""

from __future__ import annotations

import os
import pathlib
import tempfile

from ..errors import SlaftError


def write_bytes_atomic(path: str | pathlib.Path, data: bytes) -> pathlib.Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename
    it over ``path`` (a reader never sees half a file).  Refuses a ``path`` that is a
    symbolic link."""
    path = pathlib.Path(path)
    if path.is_symlink():
        raise SlaftError(f"{path}: is a symbolic link; refusing to write through it")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise
    return path
