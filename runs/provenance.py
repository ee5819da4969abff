"""What made a result: the code's commit and the stack's versions, which a run
records in versions.json and a benchmark beside its numbers."""

from __future__ import annotations

import pathlib
import subprocess

import dolfinx
from mpi4py import MPI


def code_version() -> str:
    """The checkout's commit, with "+changes" when its tracked files differ from it;
    "unknown" outside a git checkout."""
    here = pathlib.Path(__file__).resolve().parent.parent

    def git(*args) -> str:
        command = ["git", "-C", str(here), *args]
        return subprocess.run(
            command, capture_output=True, text=True, check=True, timeout=30
        ).stdout.strip()

    try:
        commit = git("rev-parse", "--short=12", "HEAD")
        changed = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+changes" if changed else "")


def versions() -> dict:
    """The versions of the code and the stack, and the number of ranks."""
    import basix
    import gmsh
    import petsc4py
    import ufl

    return {
        "code": code_version(),
        "dolfinx": dolfinx.__version__,
        "basix": basix.__version__,
        "ufl": ufl.__version__,
        "petsc4py": petsc4py.__version__,
        "gmsh": gmsh.__version__,
        "mpi_ranks": MPI.COMM_WORLD.size,
    }
