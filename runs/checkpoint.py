"""Checkpoints of a growing joint, and atomic writes.

A checkpoint is the joint's current mesh as a Gmsh file (binary .msh 4.1: the
coordinates exactly) plus a small JSON state. Every step of a run starts from
the checkpoint of the previous one, read back from disk, whether the run was
interrupted or not: so a resumed run computes exactly what an uninterrupted
one does. Files are written under a temporary name and renamed into place,
so a run stopped at any moment leaves either the old file or the new one,
never half of one.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil

import dolfinx
import gmsh
import numpy as np
from mpi4py import MPI

from models.mesh import JointMesh, distribute, entity_nodes, gmsh_session
from models.parameters import Joint


def replace_atomically(write, path: pathlib.Path) -> None:
    """Call write(temporary_path), then rename the result onto `path`
    (a file or a folder)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    if tmp.is_dir():
        shutil.rmtree(tmp)
    write(tmp)
    if path.is_dir():
        shutil.rmtree(path)
    os.replace(tmp, path)


def write_text_atomically(path: pathlib.Path, text: str) -> None:
    replace_atomically(lambda tmp: tmp.write_text(text), path)


def _gather_mesh(jm: JointMesh, rank: int):
    """On `rank`: cells and tagged facets by tag, as global node ids, and the
    coordinates of every node by id."""
    mesh, comm = jm.mesh, jm.mesh.comm
    tdim = mesh.topology.dim
    ids_of = mesh.geometry.input_global_indices

    def owned(tags, dim):
        keep = tags.indices < mesh.topology.index_map(dim).size_local
        entities, values = tags.indices[keep], tags.values[keep]
        if dim == tdim:
            nodes = mesh.geometry.dofmap[entities]
        else:
            nodes = entity_nodes(mesh, dim, entities)
        return values, ids_of[nodes]

    cells, facets = owned(jm.cell_tags, tdim), owned(jm.facet_tags, tdim - 1)
    all_nodes = np.unique(mesh.geometry.dofmap[: mesh.topology.index_map(tdim).size_local])
    pieces = comm.gather((cells, facets, ids_of[all_nodes], mesh.geometry.x[all_nodes]), root=rank)
    if comm.rank != rank:
        return None

    def merge(which):
        values = np.concatenate([p[which][0] for p in pieces])
        ids = np.concatenate([p[which][1] for p in pieces])
        return {int(v): ids[values == v] for v in np.unique(values)}

    ids = np.concatenate([p[2] for p in pieces])
    x = np.concatenate([p[3] for p in pieces])
    ids, first = np.unique(ids, return_index=True)
    return merge(0), merge(1), ids, x[first]


def _gmsh_type(dim: int) -> int:
    return {1: 1, 2: 2, 3: 4}[dim]  # line, triangle, tetrahedron


def save(jm: JointMesh, path: pathlib.Path, rank: int = 0) -> None:
    """Write the mesh of `jm` with its tags as a Gmsh file, atomically."""
    comm, tdim = jm.mesh.comm, jm.mesh.topology.dim
    gathered = _gather_mesh(jm, rank)
    with gmsh_session(comm, "checkpoint", rank):
        if comm.rank == rank:
            cells, facets, ids, x = gathered
            for body, nodes in cells.items():
                e = gmsh.model.addDiscreteEntity(tdim)
                mine = np.unique(nodes)
                where = np.searchsorted(ids, mine)
                gmsh.model.mesh.addNodes(tdim, e, mine + 1, x[where].ravel())
                gmsh.model.mesh.addElementsByType(e, _gmsh_type(tdim), [], (nodes + 1).ravel())
                gmsh.model.addPhysicalGroup(tdim, [e], tag=body)
            for surface, nodes in facets.items():
                e = gmsh.model.addDiscreteEntity(tdim - 1)
                gmsh.model.mesh.addElementsByType(e, _gmsh_type(tdim - 1), [], (nodes + 1).ravel())
                gmsh.model.addPhysicalGroup(tdim - 1, [e], tag=surface)
            gmsh.option.setNumber("Mesh.Binary", 1)
            gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
            # Gmsh takes the format from the name, so the temporary ends in .msh.
            path = pathlib.Path(path)
            tmp = path.with_name(f".{path.stem}.partial.msh")
            gmsh.write(str(tmp))
            os.replace(tmp, path)
    comm.barrier()


def load(joint: Joint, path: pathlib.Path, comm: MPI.Comm = MPI.COMM_WORLD, rank: int = 0) -> JointMesh:
    """Read a checkpoint mesh and distribute it as models.create_mesh does."""
    with gmsh_session(comm, "checkpoint", rank):
        if comm.rank == rank:
            gmsh.merge(str(path))
        return distribute(joint, comm, rank)


def write_state(path: pathlib.Path, state: dict, comm: MPI.Comm) -> None:
    if comm.rank == 0:
        write_text_atomically(path, json.dumps(state, indent=2, sort_keys=True) + "\n")
    comm.barrier()


def read_state(path: pathlib.Path) -> dict | None:
    path = pathlib.Path(path)
    return json.loads(path.read_text()) if path.is_file() else None
