"""Safe outputs: every directory slaft writes (run directories, sweep folders and their
stores, reports, exports, videos) follows the rules of this module.

The rules, for all writers: plain names; no writing through a symbolic link anywhere inside
the target (:func:`check_tree`, :func:`run_subdir`, :func:`write_new_file`); atomic replacement
of what a reader sees (a file through a temporary sibling and a rename, a run directory by
one exchange); one documented lock per target, ``.<name>.lock`` next to it, removed at the
end (:func:`lock_directory` / :func:`unlock_directory`); scratch space inside the target.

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
  deletes the previous run, with SIGINT/SIGTERM held off meanwhile (:class:`SignalHold`).
  A reader sees the previous complete run or the new complete run, never a mix;
  ``summary.json`` is written last and marks a complete run;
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
from typing import Any

from .errors import OutputError

__all__ = [
    "RUN_EXTRAS",
    "RUN_FILES",
    "RunDirectory",
    "SignalHold",
    "check_tree",
    "lock_directory",
    "locked",
    "output_error",
    "run_subdir",
    "unlock_directory",
    "write_bytes",
    "write_new_file",
    "write_run_file",
]

#: Files that commands add to a finished run directory (``slaft view``, ``export --mcap``,
#: ``animate``, ``compare``; ``slaft plot`` writes into ``figures/``).
RUN_EXTRAS = frozenset({"view.html", "run.mcap", "formation.mp4", "formation.gif",
                        "compare.png"})  # fmt: skip

#: What a run directory may hold (anything else: not a run directory, not replaced).
RUN_FILES = frozenset({"result.nc", "summary.json", "trajectories.csv", "figures"}) | RUN_EXTRAS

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


class SignalHold:
    """Hold SIGINT and SIGTERM off around a step that must complete (docs/cli.md,
    "Interruptions").

    A Python-level handler records the signal instead of acting on it; leaving the block
    restores the previous handlers and hands them the recorded signal.  (A thread mask would
    not do: a process-directed signal goes to another thread that does not block it, e.g. a
    numba worker, and Python still runs its handler in the main thread at once.)  Outside the
    main thread signal handlers cannot be set: the block then holds nothing off.
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def _record(self, signum: int, frame: object) -> None:
        if self.received is None:
            self.received = signum

    def __enter__(self) -> SignalHold:
        try:
            for sig in self._SIGNALS:
                self._previous[sig] = signal.signal(sig, self._record)
        except ValueError:  # not the main thread
            pass
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        sig, self.received = self.received, None
        if sig is None:
            return
        handler = signal.getsignal(sig)
        if callable(handler):
            handler(sig, None)  # e.g. raises KeyboardInterrupt, now that the step is done
        elif handler == signal.SIG_DFL:  # pragma: no cover - no Python handler installed
            signal.raise_signal(sig)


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
        check_tree(t, "the run directory")
        extra = sorted(set(os.listdir(t)) - RUN_FILES)
        if extra:
            raise OutputError(f"{t}: exists and is not a slaft run directory (it holds "
                              f"{extra[0]!r}); choose another --out or remove it")  # fmt: skip

    def open(self) -> RunDirectory:
        """Check the target, take the lock, create the temporary directory (before simulating)."""
        self._check_target()
        self._lock_fd = lock_directory(self.target)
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
        except BaseException:  # Ctrl-C or SIGTERM while opening: leave nothing behind
            with SignalHold():
                _rmtree(self.tmp)
                self.close()
            raise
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
        with SignalHold():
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
        with SignalHold():
            _rmtree(self.tmp)

    def close(self) -> None:
        """Release the lock and remove its file."""
        if self._lock_fd is not None:
            unlock_directory(self._lock_fd, self.target)
            self._lock_fd = None

    def __enter__(self) -> RunDirectory:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        try:
            if self.tmp.exists():
                self.abort()
        finally:
            self.close()


def check_tree(root: Path, what: str) -> None:
    """Refuse a symbolic link, FIFO, socket or device anywhere inside the folder ``root``
    (``what`` names it in the message); ``root`` itself is checked by the caller."""

    def walk(folder: str) -> None:
        try:
            entries = list(os.scandir(folder))
        except OSError as exc:
            raise output_error(exc, f"cannot read {folder}") from None
        for entry in entries:
            if entry.is_symlink():
                raise OutputError(f"{entry.path}: is a symbolic link inside {what}; slaft does "
                                  "not write through symbolic links (remove it)")  # fmt: skip
            if entry.is_dir(follow_symlinks=False):
                walk(entry.path)
            elif not entry.is_file(follow_symlinks=False):
                raise OutputError(f"{entry.path}: is not a regular file ({what} holds only "
                                  "files and folders)")  # fmt: skip

    walk(os.fspath(root))


def _lock_path(target: Path) -> Path:
    target = Path(os.path.abspath(target))
    return target.parent / f".{target.name}.lock"


def lock_directory(target: Path) -> int:
    """Take the exclusive lock ``.<name>.lock`` next to ``target`` (creating its parent).

    Returns the lock's file descriptor; :func:`unlock_directory` releases the lock and
    removes the file.  A second writer into the same directory fails at once with an
    :class:`OutputError`.  A lock whose file was removed (or replaced) between opening and
    locking it is taken again on the file now in place, so that removing the file at the
    end never lets two writers in.
    """
    lock = _lock_path(target)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - non-POSIX: no lock
        fcntl = None  # type: ignore[assignment]
    for _ in range(100):
        try:
            lock.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise output_error(exc, f"cannot write into {lock.parent}") from None
        if fcntl is None:  # pragma: no cover
            return fd
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{target}: another slaft run is writing into it (lock "
                              f"{lock.name} is held); wait for it or choose another --out"
                              ) from None  # fmt: skip
        try:
            same = os.stat(lock, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the holder before us removed the file: lock the one now in place
    raise OutputError(f"{lock}: cannot take the lock (its file keeps changing)")  # pragma: no cover


def unlock_directory(fd: int, target: Path) -> None:
    """Remove the lock file of :func:`lock_directory` and release the lock (in that order,
    so that a writer waiting on the old file takes a new one)."""
    with contextlib.suppress(OSError):
        os.unlink(_lock_path(target))
    os.close(fd)


@contextlib.contextmanager
def locked(target: Path) -> Iterator[None]:
    """Hold the lock of the existing directory ``target`` (:func:`lock_directory`) for the
    block, its file removed at the end; ``target`` must be a real directory with no symbolic
    link inside (:func:`check_tree`), checked before and again under the lock."""

    def check() -> None:
        if Path(target).is_symlink():
            raise OutputError(f"{target}: is a symbolic link; slaft does not write through "
                              "symbolic links")  # fmt: skip
        if not Path(target).is_dir():
            raise OutputError(f"{target}: is not a directory")
        check_tree(Path(target), str(target))

    check()
    fd = lock_directory(target)
    try:
        check()
    except BaseException:
        unlock_directory(fd, target)
        raise
    try:
        yield
    finally:
        unlock_directory(fd, target)


def write_new_file(
    path: Path, text: str | bytes, *, force: bool = False, check_only: bool = False
) -> None:
    """Write ``text`` (str: as UTF-8; or bytes) to ``path`` via a temporary sibling and a
    rename.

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
        write_bytes(tmp, text.encode("utf-8") if isinstance(text, str) else text)
        os.replace(tmp, path)  # replaces a link-free path; never follows one
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise output_error(exc, f"cannot write {path}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def run_subdir(run_dir: Path, *parts: str) -> Path:
    """``run_dir/parts...``, created if missing, where the run directory and every folder on
    the way are real directories (never a symbolic link): where ``slaft plot``, ``view``,
    ``export``, ``animate`` and ``compare`` write into an existing run."""
    folder = Path(run_dir)
    for k, part in enumerate(("", *parts)):
        if k:
            folder = folder / part
        if folder.is_symlink():
            raise OutputError(f"{folder}: is a symbolic link; slaft does not write through "
                              "symbolic links")  # fmt: skip
        if k and not folder.exists():
            try:
                folder.mkdir()
            except OSError as exc:
                raise output_error(exc, f"cannot create {folder}") from None
        if not folder.is_dir():
            raise OutputError(f"{folder}: is not a directory")
    return folder


def write_run_file(run_dir: Path, name: str, data: bytes, *, subdir: str | None = None) -> Path:
    """Write (or replace) the file ``name`` of an existing run directory atomically
    (:func:`write_new_file` with ``force``), never through a symbolic link, never outside
    ``run_dir`` (``name`` is a plain file name)."""
    if not name or Path(name).name != name or name in (".", ".."):
        raise OutputError(f"{name!r}: not a plain file name")
    path = run_subdir(run_dir, *((subdir,) if subdir else ())) / name
    write_new_file(path, data, force=True)
    return path
