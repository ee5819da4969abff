"""Atomic writes: a file or a folder is written under a temporary name and renamed
into place, so a run stopped at any moment leaves either the old one or the new
one, never half of one.

A write that fails says so in one line on every rank (WriteError): the file, the
system's reason and the space left where it goes, `cannot write
out/run/metrics.csv: No space left on device (0 B free)`. A parallel file
(HDF5 through XDMF) fails on the ranks whose part did not fit, and its library
prints its diagnostics to the terminal: those go to a log file instead, and the
ranks agree on the failure after every collective call, so that none is left
waiting in the next one.
"""

from __future__ import annotations

import contextlib
import errno
import os
import pathlib
import shutil
import sys
import tempfile
from typing import Callable, TypeVar

from mpi4py import MPI

from models.parallel import on_rank

T = TypeVar("T")

# The reasons a write fails for that a library may print but not raise.
_REASONS = tuple(os.strerror(e) for e in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES))


class WriteError(RuntimeError):
    """A file of a run could not be written; raised on every rank."""


def _free(path: pathlib.Path) -> int | None:
    """The bytes free on the file system of `path` (its nearest existing folder)."""
    folder = pathlib.Path(path).absolute()
    while not folder.is_dir() and folder != folder.parent:
        folder = folder.parent
    try:
        return shutil.disk_usage(folder).free
    except OSError:
        return None


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError


def reason(error: BaseException, path: pathlib.Path, diagnostics: str = "") -> str:
    """Why `path` could not be written, in one line: the system's reason (the
    error's own, else one that a library printed in `diagnostics`, else the
    error's message) and the space left where it goes."""
    free = _free(path)
    if isinstance(error, OSError) and error.strerror:
        why = error.strerror
    else:
        printed = [r for r in _REASONS if r in diagnostics]
        text = str(error).strip().splitlines()
        why = printed[0] if printed else (text[0] if text else type(error).__name__)
        if not printed and free == 0:
            why = f"{os.strerror(errno.ENOSPC)} ({why})"
    return why if free is None else f"{why} ({_size(free)} free)"


# Parallel files whose close failed. HDF5 keeps such a file open, and dolfinx's
# destructor of it closes it again and aborts the process when that fails too: they
# are kept here, never destroyed, and a process that has any ends by `end_process`.
_unclosed: list = []


def left_open(file) -> None:
    """Keep `file`, whose close failed, from its destructor."""
    _unclosed.append(file)


def end_process(code: int, comm: MPI.Comm) -> int:
    """`code`, or, where a parallel file could not be closed (left_open), end the
    process with it now, MPI finalised but no destructor run (collective). What
    MPI-IO and HDF5 print as they give the file up at MPI_Finalize is dropped: the
    run has said what failed."""
    if not comm.allreduce(len(_unclosed), op=MPI.SUM):
        return code
    sys.stdout.flush()
    sys.stderr.flush()
    quiet = os.open(os.devnull, os.O_WRONLY)
    os.dup2(quiet, 1)
    os.dup2(quiet, 2)
    MPI.Finalize()
    os._exit(code)


class _Failed(Exception):
    """A write's failure, its message already the one line to say."""


def write_on_rank(comm: MPI.Comm, path: pathlib.Path, work: Callable[[], T], rank: int = 0) -> T:
    """Call work(), which writes `path`, on `rank` only (collective).

    Raises:
        WriteError: on every rank, `cannot write PATH: REASON (N free)`.
    """

    def guarded():
        try:
            return work()
        except Exception as error:
            raise _Failed(reason(error, path)) from error

    return on_rank(comm, rank, guarded, WriteError, f"cannot write {path}")


@contextlib.contextmanager
def _stderr_to(log):
    """This process's standard error, C libraries' included, into the file `log`."""
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(log.fileno(), 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


class CollectiveWrite:
    """Collective calls that write one parallel file `path`, each agreed on by all
    ranks: `call(f)` calls f() on every rank, then raises WriteError on every rank
    if it failed on any. What the libraries print meanwhile goes to `log` (appended
    to where a call failed; None: dropped).
    """

    def __init__(self, comm: MPI.Comm, path: pathlib.Path, log: pathlib.Path | None):
        self.comm, self.path, self.log = comm, pathlib.Path(path), log

    def __enter__(self):
        self._printed = tempfile.TemporaryFile(mode="w+")
        return self

    def __exit__(self, *exc):
        self._printed.close()

    def call(self, f: Callable[[], T]) -> T | None:
        result, failure = None, None
        with _stderr_to(self._printed):
            try:
                result = f()
            except Exception as error:
                failure = error
        why = None
        if failure is not None:
            self._printed.seek(0)
            printed = self._printed.read()
            why = reason(failure, self.path, printed)
            self._keep(printed, failure)
        whys = self.comm.allgather(why)
        failed = [(rank, w) for rank, w in enumerate(whys) if w is not None]
        if failed:
            rank, why = failed[0]
            where = "" if self.comm.size == 1 else f" (rank {rank})"
            raise WriteError(f"cannot write {self.path}: {why}{where}") from failure
        return result

    def _keep(self, printed: str, failure: Exception) -> None:
        if self.log is None:
            return
        with contextlib.suppress(OSError):  # a full disk may refuse the log too
            with open(self.log, "a") as f:
                f.write(f"rank {self.comm.rank}: {self.path}: {failure!r}\n{printed}\n")


def partial_name(path: pathlib.Path) -> pathlib.Path:
    """The temporary name of `path`: hidden, and with the same suffix (Gmsh and
    matplotlib take the format from it)."""
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def _clear(path: pathlib.Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)


def _remove(path: pathlib.Path) -> None:
    with contextlib.suppress(OSError):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _full(written: pathlib.Path) -> None:
    """Raise ENOSPC if the disk is full once `written` is: some writers (Gmsh) do
    not check that what they wrote fitted, and their file may be cut short."""
    if _free(written) == 0:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(written))


def replace_atomically(
    write: Callable[[pathlib.Path], None], path: pathlib.Path, comm: MPI.Comm | None = None
) -> None:
    """Call write(temporary path), then rename the result (a file or a folder) onto `path`.

    Args:
        write: writes the file or folder it is given.
        path: where the result goes.
        comm: None: this rank alone writes. A communicator: collective, every
            rank calls write (say, a parallel XDMF file into a folder that
            write creates on rank 0); rank 0 clears and renames, and a failure
            there raises WriteError on every rank.
    """
    path = pathlib.Path(path)
    tmp = partial_name(path)
    if comm is None:
        _clear(tmp)
        try:
            write(tmp)
            _full(tmp)
        except BaseException:
            _remove(tmp)  # frees what it took: a full disk is the likeliest cause
            raise
        _clear(path)
        os.replace(tmp, path)
        return
    on_rank(comm, 0, lambda: _clear(tmp), WriteError, f"cannot clear {tmp}")
    try:
        write(tmp)
        comm.barrier()
        on_rank(comm, 0, lambda: _full(tmp), WriteError, f"cannot write {path}")
    except BaseException:
        if comm.rank == 0:
            _remove(tmp)
        raise

    def rename():
        _clear(path)
        os.replace(tmp, path)

    on_rank(comm, 0, rename, WriteError, f"cannot write {path}")


def write_text_atomically(path: pathlib.Path, text: str) -> None:
    """Write `text` to the file `path`, atomically (this rank alone)."""
    replace_atomically(lambda tmp: tmp.write_text(text), path)
