"""From a joint's parameters to a distributed dolfinx mesh with its tags."""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import gmsh
from mpi4py import MPI

from models.geometry import build
from models.parameters import Joint


@dataclass
class JointMesh:
    """The bodies of one joint in one mesh: `cell_tags` are models.tags.Body,
    `facet_tags` models.tags.Surface."""

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    joint: Joint


def create_mesh(joint: Joint, comm: MPI.Comm = MPI.COMM_WORLD, rank: int = 0,
                verbose: bool = False) -> JointMesh:
    """Mesh `joint` with Gmsh on `rank` and distribute it over `comm`."""
    started = gmsh.isInitialized()
    if not started:
        gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
    try:
        if comm.rank == rank:
            gmsh.model.add(f"{joint.kind}-{joint.dim}d")
            build(joint)
            gmsh.model.mesh.generate(joint.dim)
        mesh, cell_tags, facet_tags = dolfinx.io.gmshio.model_to_mesh(gmsh.model, comm, rank, gdim=joint.dim)[:3]
        if comm.rank == rank:
            gmsh.model.remove()
    finally:
        if not started:
            gmsh.finalize()
    cell_tags.name, facet_tags.name = "bodies", "surfaces"
    return JointMesh(mesh, cell_tags, facet_tags, joint)
