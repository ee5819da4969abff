"""Atomic writes: a file or a folder is written under a temporary name and renamed
into place, so a run stopped at any moment leaves either the old one or the new
one, never half of one.
"""

from __future__ import annotations

import os
import pathlib
import shutil
from typing import Callable

from mpi4py import MPI

from models.parallel import on_rank


class WriteError(RuntimeError):
    """A file of a run could not be written; raised on every rank."""


def partial_name(path: pathlib.Path) -> pathlib.Path:
    """The temporary name of `path`: hidden, and with the same suffix (Gmsh and
    matplotlib take the format from it)."""
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def _clear(path: pathlib.Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)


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
        write(tmp)
        _clear(path)
        os.replace(tmp, path)
        return
    on_rank(comm, 0, lambda: _clear(tmp), WriteError, f"cannot clear {tmp}")
    write(tmp)
    comm.barrier()

    def rename():
        _clear(path)
        os.replace(tmp, path)

    on_rank(comm, 0, rename, WriteError, f"cannot write {path}")


def write_text_atomically(path: pathlib.Path, text: str) -> None:
    """Write `text` to the file `path`, atomically (this rank alone)."""
    replace_atomically(lambda tmp: tmp.write_text(text), path)
