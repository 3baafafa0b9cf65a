"""Safe outputs: a run directory written atomically under a lock, and safe single files.

:class:`RunDirectory` (see ``docs/cli.md``, "Run directory"):

- the target is resolved without following symbolic links: a symlinked directory, or a
  symbolic link (or anything but a regular file or folder) inside it, is refused;
- an existing target is replaced only if it looks like a previous run (it holds nothing but
  the files a run writes), so that ``--out ~`` can never delete a home directory;
- ``open()`` checks the output is usable *before* the simulation: it takes an exclusive
  ``fcntl`` lock on ``.<name>.lock`` next to the target (a second run into the same
  directory fails at once) and creates the temporary sibling ``.<name>.tmp-<id>/``;
- every output is written into the temporary directory; ``commit()`` swaps it into place
  with one atomic ``renameat2(RENAME_EXCHANGE)`` (or two renames where that is missing) and
  deletes the previous run, with SIGINT/SIGTERM held off meanwhile.  A reader sees the
  previous complete run or the new complete run, never a mix; ``summary.json`` is written
  last and marks a complete run;
- ``abort()`` (any error, Ctrl-C, SIGTERM) removes the temporary directory; leftovers of a
  killed run (SIGKILL) are removed by the next run into the same directory.

:func:`write_new_file` writes one file (``slaft init``, ``design --write``,
``schema --out``) through a temporary sibling and a rename: it never follows a symbolic link
and refuses an existing file unless ``force``.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import signal
import uuid
from collections.abc import Iterator
from pathlib import Path

from .errors import OutputError

__all__ = ["RUN_FILES", "RunDirectory", "output_error", "write_bytes", "write_new_file"]

#: What a run directory may hold (anything else: not a run directory, not replaced).
RUN_FILES = frozenset({"result.nc", "summary.json", "trajectories.csv", "figures"})

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2); False if the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):  # pragma: no cover - old fs
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM off (delivered on exit) around a step that must complete."""
    sigs = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - non-POSIX
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _rmtree(p: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        shutil.rmtree(p)


def output_error(exc: OSError, what: str) -> OutputError:
    """A one-line :class:`OutputError` for an OSError while writing ``what``."""
    if exc.errno == errno.ENOSPC or exc.errno == errno.EDQUOT:
        return OutputError(f"{what}: no space left on the device")
    where = f"{exc.filename}: " if exc.filename else ""
    return OutputError(f"{what}: {where}{exc.strerror or exc}")


def write_bytes(path: Path, data: bytes | memoryview) -> None:
    """Create ``path`` (it must not exist, never through a link) and write ``data``."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        view = memoryview(data).cast("B")
        while view:
            n = os.write(fd, view[: 1 << 24])
            view = view[n:]
    finally:
        os.close(fd)


class RunDirectory:
    """A run directory (see the module docstring): ``open()``, write into ``tmp``,
    ``commit()``; ``close()`` always (or use it as a context manager).

    Parameters
    ----------
    target : Path
        ``runs/<name>`` or the ``--out`` folder.
    """

    def __init__(self, target: Path) -> None:
        self.target = Path(os.path.abspath(target))  # normalised, symbolic links NOT resolved
        if self.target.name in ("", ".", ".."):
            raise OutputError(f"{target}: not a usable run directory")
        self.parent = self.target.parent
        self.name = self.target.name
        self.tmp = self.parent / f".{self.name}.tmp-{uuid.uuid4().hex[:12]}"
        self.replaced = False
        self._lock_fd: int | None = None

    # ------------------------------------------------------------------ checks
    def _check_target(self) -> None:
        t = self.target
        if t.is_symlink():
            raise OutputError(f"{t}: is a symbolic link; slaft does not write through symbolic "
                              "links (remove it or choose another --out)")  # fmt: skip
        if not t.exists():
            return
        if not t.is_dir():
            raise OutputError(f"{t}: exists and is not a directory")
        for root, dirs, files in os.walk(t, followlinks=False):
            for entry in (*dirs, *files):
                p = Path(root, entry)
                if p.is_symlink():
                    raise OutputError(
                        f"{p}: is a symbolic link inside the run directory; slaft does not "
                        "write through symbolic links (remove it)"
                    )
                if not (p.is_dir() or p.is_file()):
                    raise OutputError(f"{p}: is not a regular file (a run directory holds "
                                      "only files and folders)")  # fmt: skip
        extra = sorted(set(os.listdir(t)) - RUN_FILES)
        if extra:
            raise OutputError(f"{t}: exists and is not a slaft run directory (it holds "
                              f"{extra[0]!r}); choose another --out or remove it")  # fmt: skip

    def open(self) -> RunDirectory:
        """Check the target, take the lock, create the temporary directory (before simulating)."""
        self._check_target()
        try:
            self.parent.mkdir(parents=True, exist_ok=True)
            lock = self.parent / f".{self.name}.lock"
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise output_error(exc, f"cannot write into {self.parent}") from None
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{self.target}: another slaft run is writing into it (lock "
                              f"{lock.name} is held); wait for it or choose another --out"
                              ) from None  # fmt: skip
        except ImportError:  # pragma: no cover - non-POSIX: no lock
            pass
        self._lock_fd = fd
        try:
            for stale in self.parent.glob(f".{self.name}.tmp-*"):  # left by a killed run
                if not stale.is_symlink():
                    _rmtree(stale)
            self._check_target()  # again, under the lock
            self.tmp.mkdir()
        except OutputError:
            self.close()
            raise
        except OSError as exc:
            self.close()
            raise output_error(exc, f"cannot write into {self.parent}") from None
        return self

    def check_space(self, nbytes: int) -> None:
        """Refuse (before simulating) if the file system has less than ``nbytes`` free."""
        try:
            st = os.statvfs(self.tmp)
        except (OSError, AttributeError):  # pragma: no cover
            return
        free = st.f_bavail * st.f_frsize
        if free < nbytes:
            from .sim.cost import format_bytes

            raise OutputError(
                f"{self.parent}: not enough free space for the run's outputs (about "
                f"{format_bytes(nbytes)} needed, {format_bytes(free)} free)"
            )

    # ------------------------------------------------------------------ end
    def commit(self) -> bool:
        """Swap the temporary directory into place; True if a previous run was replaced."""
        with _signals_held():
            try:
                if self.target.exists() or self.target.is_symlink():
                    self._check_target()
                    if not _exchange(self.tmp, self.target):  # pragma: no cover - old systems
                        old = self.parent / f".{self.name}.tmp-old-{uuid.uuid4().hex[:12]}"
                        os.rename(self.target, old)
                        os.rename(self.tmp, self.target)
                        os.rename(old, self.tmp)
                    self.replaced = True
                else:
                    os.rename(self.tmp, self.target)
            except OSError as exc:
                raise output_error(exc, f"cannot move the results into {self.target}") from None
            _rmtree(self.tmp)  # after an exchange it holds the previous run
        return self.replaced

    def abort(self) -> None:
        """Remove the temporary directory (the target is untouched)."""
        with _signals_held():
            _rmtree(self.tmp)

    def close(self) -> None:
        """Release the lock."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing releases the flock
            self._lock_fd = None

    def __enter__(self) -> RunDirectory:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        try:
            if self.tmp.exists():
                self.abort()
        finally:
            self.close()


def write_new_file(path: Path, text: str, *, force: bool = False, check_only: bool = False) -> None:
    """Write ``text`` to ``path`` via a temporary sibling and a rename.

    Refuses a symbolic link at ``path`` (dangling or not), anything but a regular file, and
    an existing file unless ``force``.  ``check_only``: only refuse, write nothing.
    """
    path = Path(path)
    if path.is_symlink():
        raise OutputError(f"{path}: is a symbolic link; slaft does not write through symbolic "
                          "links")  # fmt: skip
    if path.exists():
        if not path.is_file():
            raise OutputError(f"{path}: exists and is not a regular file")
        if not force:
            raise OutputError(f"{path} exists; use --force to overwrite it")
    if check_only:
        return
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:12]}"
    try:
        write_bytes(tmp, text.encode("utf-8"))
        os.replace(tmp, path)  # replaces a link-free path; never follows one
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise output_error(exc, f"cannot write {path}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
