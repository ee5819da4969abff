"""Checkpoints of a growing joint.

A checkpoint is the joint's current mesh as a Gmsh file (binary .msh 4.1: the
coordinates exactly) plus a small JSON state, and, where the poses start from
their last solves, those solves' states (solvers/warm_start.py) as one .npz
file. Every step of a run starts from the checkpoint of the previous one, read
back from disk, whether the run was interrupted or not: so a resumed run
computes exactly what an uninterrupted one does. Files are written atomically
(runs/atomic.py).
"""

from __future__ import annotations

import json
import pathlib

import gmsh
import numpy as np
from mpi4py import MPI

from models.mesh import JointMesh, add_gathered, distribute, gather_tagged_nodes, gmsh_session
from models.parallel import on_rank
from models.parameters import Joint
from runs.atomic import replace_atomically, write_on_rank, write_text_atomically


class CheckpointError(RuntimeError):
    """A checkpoint or state file that is missing or cannot be read; raised on every rank."""


def save(jm: JointMesh, path: pathlib.Path, rank: int = 0) -> None:
    """Write the mesh of `jm` with its tags as a Gmsh file, atomically (collective).

    Args:
        jm: the mesh and its tags.
        path: the .msh file.
        rank: where Gmsh writes it.
    """
    comm, tdim = jm.mesh.comm, jm.mesh.topology.dim
    gathered = (
        gather_tagged_nodes(jm.mesh, jm.cell_tags, rank),
        gather_tagged_nodes(jm.mesh, jm.facet_tags, rank),
    )
    path = pathlib.Path(path)

    def write(tmp: pathlib.Path):
        (cells, coords), (facets, _) = gathered
        ids = np.array(sorted(coords))
        add_gathered(cells, facets, ids, np.array([coords[i] for i in ids.tolist()]), tdim)
        gmsh.option.setNumber("Mesh.Binary", 1)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(str(tmp))

    with gmsh_session(comm, "checkpoint", rank):
        write_on_rank(comm, path, lambda: replace_atomically(write, path), rank)
    comm.barrier()


def load(
    joint: Joint, path: pathlib.Path, comm: MPI.Comm = MPI.COMM_WORLD, rank: int = 0
) -> JointMesh:
    """Read a checkpoint mesh and distribute it as models.create_mesh does.

    Raises:
        CheckpointError: on every rank, if the file is missing or Gmsh cannot read a mesh from it.
    """
    path = pathlib.Path(path)

    def read():
        if not path.is_file():
            raise FileNotFoundError("no such file")
        gmsh.merge(str(path))
        if not gmsh.model.getPhysicalGroups(joint.dim):
            raise ValueError(f"no {joint.dim}D mesh with body tags in it")

    with gmsh_session(comm, "checkpoint", rank):
        on_rank(comm, rank, read, CheckpointError, f"checkpoint {path}")
        return distribute(joint, comm, rank)


def save_arrays(path: pathlib.Path, arrays: dict[str, np.ndarray], comm: MPI.Comm) -> None:
    """Write named arrays, the same on every rank, as one .npz file from rank 0,
    atomically (collective)."""

    def write():
        def to(tmp: pathlib.Path):
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        replace_atomically(to, path)

    write_on_rank(comm, path, write)


def load_arrays(path: pathlib.Path) -> dict[str, np.ndarray]:
    """The arrays `save_arrays` wrote (every rank reads them).

    Raises:
        CheckpointError: if the file is missing or not such a file (on every rank alike).
    """
    try:
        with np.load(path) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError) as error:
        raise CheckpointError(f"{path} cannot be read: {error}") from error


def write_state(path: pathlib.Path, state: dict, comm: MPI.Comm) -> None:
    """Write the run's state (JSON) from rank 0, atomically (collective)."""
    text = json.dumps(state, indent=2, sort_keys=True) + "\n"
    write_on_rank(comm, path, lambda: write_text_atomically(path, text))
    comm.barrier()


def read_state(path: pathlib.Path) -> dict | None:
    """The run's state, or None if there is none.

    Raises:
        CheckpointError: if the file is not a state (every rank reads it alike).
    """
    path = pathlib.Path(path)
    if not path.is_file():
        return None
    try:
        state = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise CheckpointError(f"{path} cannot be read: {error}") from error
    if (
        not isinstance(state, dict)
        or not isinstance(state.get("mesh"), str)
        or not isinstance(state.get("completed_steps"), int)
    ):
        raise CheckpointError(f"{path} is not the state of a run (no completed_steps and mesh)")
    return state
