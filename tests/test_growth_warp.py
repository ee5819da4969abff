"""Mesh warp by the growth displacement, and the mean-ratio quality."""

import basix.ufl
import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from growth.eigenstrain import GrowthProblem
from growth.warp import QualityParameters, mean_ratio, needs_remesh, orientation, warp
from test_growth_eigenstrain import MESH_SIZE, growth_strain, integral
from test_growth_meshes import blocks

GROWTH = {1: 0.01, 2: 0.03}


def volumes(mesh, tags):
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=tags)
    return np.array([integral(mesh, 1.0 * dx(b)) for b in GROWTH])


@pytest.mark.parametrize("ghosted", [True, False])
@pytest.mark.parametrize("dim", [2, 3])
def test_uniform_growth_scales_each_volume_by_the_closed_form(comm, dim, ghosted):
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim], ghosted=ghosted)
    eps_g = growth_strain(
        mesh, tags, {b: (lambda x, e=e: np.full(x.shape[1], e)) for b, e in GROWTH.items()}
    )
    u = GrowthProblem(mesh, tags, eps_g).solve()
    before, quality = volumes(mesh, tags), mean_ratio(mesh)
    warp(mesh, u)
    expected = before * (1 + np.array(list(GROWTH.values()))) ** dim
    assert volumes(mesh, tags) == pytest.approx(expected, rel=1e-6)
    # A similarity keeps every cell's shape.
    assert np.allclose(mean_ratio(mesh), quality, rtol=1e-8)


@pytest.mark.parametrize("ghosted", [True, False])
@pytest.mark.parametrize("dim", [2, 3])
def test_warp_keeps_ghost_nodes_consistent(comm, dim, ghosted):
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim], ghosted=ghosted)
    eps_g = growth_strain(mesh, tags, {1: lambda x: 0.01 + 0.03 * x[1] ** 2})
    warp(mesh, GrowthProblem(mesh, tags, eps_g, bodies=(1,)).solve())
    # Each rank's copy of a ghost node must equal its owner's.
    x = dolfinx.la.vector(mesh.geometry.index_map(), dim)
    x.array[:] = mesh.geometry.x[:, :dim].ravel()
    x.scatter_forward()
    assert np.array_equal(x.array, mesh.geometry.x[:, :dim].ravel())


def simplex(comm, points):
    """A one-cell mesh, the cell on rank 0."""
    points = np.asarray(points, dtype=float)
    d = points.shape[1]
    cells = np.arange(d + 1, dtype=np.int64)[None, :]
    if comm.rank != 0:
        points, cells = points[:0], cells[:0]
    element = basix.ufl.element("Lagrange", {2: "triangle", 3: "tetrahedron"}[d], 1, shape=(d,))
    return dolfinx.mesh.create_mesh(comm, cells, points, element)


EQUILATERAL = {
    2: [[0, 0], [1, 0], [0.5, np.sqrt(3) / 2]],
    3: [[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]],
}


def worst(mesh, reference=None):
    return mesh.comm.allreduce(mean_ratio(mesh, reference).min(initial=np.inf), op=MPI.MIN)


@pytest.mark.parametrize("dim", [2, 3])
def test_quality_is_one_for_the_equilateral_simplex_and_drops_when_flattened(comm, dim):
    mesh = simplex(comm, EQUILATERAL[dim])
    assert worst(mesh) == pytest.approx(1.0, rel=1e-14)
    params = QualityParameters(remesh_below=0.3)
    assert not needs_remesh(mesh, params)

    qualities = []
    for height in (0.5, 0.1, 0.01):
        mesh = simplex(comm, np.array(EQUILATERAL[dim]) * ([1] * (dim - 1) + [height]))
        qualities.append(worst(mesh))
    assert qualities[0] > qualities[1] > qualities[2] and qualities[2] < 0.1
    assert needs_remesh(mesh, params)


@pytest.mark.parametrize("dim", [2, 3])
def test_an_inverted_cell_has_negative_quality(comm, dim):
    mesh = simplex(comm, EQUILATERAL[dim])
    reference = orientation(mesh)
    mesh.geometry.x[:, 0] *= -1  # a mirror image: same shape, inside out
    assert worst(mesh) == pytest.approx(1.0, rel=1e-14)
    assert worst(mesh, reference) == pytest.approx(-1.0, rel=1e-14)
    assert needs_remesh(mesh, QualityParameters(), reference)


@pytest.mark.parametrize("value", [0.0, 1.0, -0.5])
def test_bad_threshold_is_named(value):
    with pytest.raises(ValueError, match=f"remesh_below = {value!r}"):
        QualityParameters(remesh_below=value)
