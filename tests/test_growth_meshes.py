"""Small multi-body test meshes for the growth tests, and checks of them.

A block mesh is one dolfinx mesh holding unit squares (cubes) side by side
along x, 0.5 apart, sharing no nodes; block i carries cell tag i + 1, so the
first two are the proximal and distal rudiments and a third is a capsule.
A graph partitioner would keep each block whole on one rank, so the blocks
are cut into slabs across y, one per rank: every body spans every rank.
"""

import basix.ufl
import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

SPACING = 1.5  # block pitch along x: unit blocks with a 0.5 gap


def slab_partitioner(x, ghosted: bool):
    """Cells to ranks by the y of their centroid; with `ghosted`, each cell is
    also a ghost on every other rank that owns a cell sharing a vertex with it."""

    def partition(comm, nparts, cell_types, cells):
        vertices = np.asarray(cells[0]).reshape(-1, x.shape[1] + 1)
        owner = np.minimum((x[vertices, 1].mean(axis=1) * nparts).astype(np.int32), nparts - 1)
        if not ghosted:
            return dolfinx.graph.adjacencylist(owner)
        touched = np.zeros((len(x), nparts), dtype=bool)
        for k in range(vertices.shape[1]):
            touched[vertices[:, k], owner] = True
        ghosts = touched[vertices].any(axis=1)
        ghosts[np.arange(len(owner)), owner] = False
        ranks = [np.concatenate([[o], np.flatnonzero(g)]) for o, g in zip(owner, ghosts)]
        offsets = np.cumsum([0] + [len(r) for r in ranks]).astype(np.int32)
        data = np.concatenate(ranks).astype(np.int32) if ranks else np.zeros(0, np.int32)
        return dolfinx.graph.adjacencylist(data, offsets)

    return partition


def blocks(comm, dim: int, n: int = 4, count: int = 2, ghosted: bool = True):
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
    mesh = dolfinx.mesh.create_mesh(
        comm, cells, x, element, partitioner=slab_partitioner(x, ghosted)
    )
    mesh.topology.create_connectivity(dim, dim)  # for locate_dofs_topological on cells
    imap = mesh.topology.index_map(dim)
    local = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    midpoints = dolfinx.mesh.compute_midpoints(mesh, dim, local)
    tags = (np.floor(midpoints[:, 0] / SPACING) + 1).astype(np.int32)
    return mesh, dolfinx.mesh.meshtags(mesh, dim, local, tags)


@pytest.mark.parametrize("ghosted", [True, False])
@pytest.mark.parametrize("dim", [2, 3])
def test_blocks_are_disconnected_tagged_and_split(comm, dim, ghosted):
    mesh, tags = blocks(comm, dim, n=2, count=3, ghosted=ghosted)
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
        assert len(owned) == per_block // comm.size  # every body on every rank
    has_ghosts = comm.allreduce(mesh.topology.index_map(dim).num_ghosts, op=MPI.SUM) > 0
    assert has_ghosts == (ghosted and comm.size > 1)
