"""Small multi-body test meshes for the growth tests, and checks of them.

A block mesh is one dolfinx mesh holding unit squares (cubes) side by side
along x, 0.5 apart, sharing no nodes; block i carries cell tag i + 1, so the
first two are the proximal and distal rudiments and a third is a capsule.
"""

import numpy as np
import pytest
from mpi4py import MPI

import basix.ufl
import dolfinx

SPACING = 1.5  # block pitch along x: unit blocks with a 0.5 gap


def blocks(comm, dim: int, n: int = 4, count: int = 2):
    """(mesh, cell_tags) of `count` disconnected unit blocks, n cells per side."""
    if dim == 2:
        one = dolfinx.mesh.create_unit_square(MPI.COMM_SELF, n, n)
    else:
        one = dolfinx.mesh.create_unit_cube(MPI.COMM_SELF, n, n, n)
    x1, cells1 = one.geometry.x[:, :dim], one.geometry.dofmap
    if comm.rank == 0:
        x = np.vstack([x1 + ([SPACING * i] + [0] * (dim - 1)) for i in range(count)])
        cells = np.vstack([cells1 + i * len(x1) for i in range(count)]).astype(np.int64)
    else:
        x, cells = np.empty((0, dim)), np.empty((0, cells1.shape[1]), dtype=np.int64)
    element = basix.ufl.element("Lagrange", one.basix_cell(), 1, shape=(dim,))
    partitioner = dolfinx.mesh.create_cell_partitioner(dolfinx.mesh.GhostMode.shared_facet)
    mesh = dolfinx.mesh.create_mesh(comm, cells, x, element, partitioner=partitioner)
    mesh.topology.create_connectivity(dim, dim)  # for locate_dofs_topological on cells
    imap = mesh.topology.index_map(dim)
    local = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    midpoints = dolfinx.mesh.compute_midpoints(mesh, dim, local)
    tags = (np.floor(midpoints[:, 0] / SPACING) + 1).astype(np.int32)
    return mesh, dolfinx.mesh.meshtags(mesh, dim, local, tags)


@pytest.mark.parametrize("dim", [2, 3])
def test_blocks_are_disconnected_and_tagged(comm, dim):
    mesh, tags = blocks(comm, dim, n=2, count=3)
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    dofs = [dolfinx.fem.locate_dofs_topological(V, dim, tags.find(b)) for b in (1, 2, 3)]
    for i in range(3):
        for j in range(i + 1, 3):
            assert np.intersect1d(dofs[i], dofs[j]).size == 0
    n_cells = comm.allreduce(mesh.topology.index_map(dim).size_local, op=MPI.SUM)
    per_block = 2**dim * (2 if dim == 2 else 6)
    assert n_cells == 3 * per_block
    for b in (1, 2, 3):
        owned = tags.find(b)
        owned = owned[owned < mesh.topology.index_map(dim).size_local]
        assert comm.allreduce(len(owned), op=MPI.SUM) == per_block
