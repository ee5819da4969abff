"""Move the mesh by the growth displacement, and judge its element quality.

Quality is the mean-ratio metric of a simplex (Liu and Joe 1994):

    triangle     q = 4 sqrt(3) A / sum of the 3 squared edge lengths
    tetrahedron  q = 12 (3 V)^(2/3) / sum of the 6 squared edge lengths

q = 1 for the equilateral simplex and tends to 0 as it flattens. Given the
cell orientations from before a warp, an inverted cell gets -q.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import basix.ufl
import dolfinx
import numpy as np
from mpi4py import MPI

from models.validation import check, number


def warp(mesh: dolfinx.mesh.Mesh, u: dolfinx.fem.Function) -> None:
    """x <- x + u at every geometry node, ghosts included."""
    gdim, cmap = mesh.geometry.dim, mesh.geometry.cmap
    element = basix.ufl.element(
        "Lagrange", mesh.basix_cell(), cmap.degree, lagrange_variant=cmap.variant, shape=(gdim,)
    )
    Vx = dolfinx.fem.functionspace(mesh, element)
    ux = dolfinx.fem.Function(Vx)
    ux.interpolate(u)
    ux.x.scatter_forward()
    # Geometry and Vx number the nodes differently but list them in the same
    # order per cell (same element), so their dofmaps pair the nodes up. A node
    # repeats across cells: the right side is evaluated first, so each repeat
    # assigns the same value instead of accumulating.
    nodes, dofs = mesh.geometry.dofmap.ravel(), Vx.dofmap.list.ravel()
    x = mesh.geometry.x
    x[nodes, :gdim] = x[nodes, :gdim] + ux.x.array.reshape(-1, gdim)[dofs]


def _vertices(mesh) -> np.ndarray:
    """(owned cells, d + 1, gdim) vertex coordinates; vertices come first in a cell's nodes."""
    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    check(
        "cell type",
        mesh.topology.cell_name(),
        mesh.topology.cell_name() in ("triangle", "tetrahedron"),
        "'triangle' or 'tetrahedron'",
    )
    n = mesh.topology.index_map(tdim).size_local
    return mesh.geometry.x[mesh.geometry.dofmap[:n, : tdim + 1], :gdim]


def orientation(mesh) -> np.ndarray:
    """Sign of each owned cell's Jacobian determinant (gdim = tdim)."""
    check(
        "geometric dimension",
        mesh.geometry.dim,
        mesh.geometry.dim == mesh.topology.dim,
        f"the topological dimension {mesh.topology.dim}",
    )
    v = _vertices(mesh)
    return np.sign(np.linalg.det(v[:, 1:] - v[:, :1]))


def mean_ratio(mesh, reference_orientation=None) -> np.ndarray:
    """Mean-ratio quality of each owned cell, in (0, 1]; negative where the
    orientation differs from reference_orientation (an inverted cell)."""
    v = _vertices(mesh)
    d = v.shape[1] - 1
    edges = v[:, 1:] - v[:, :1]
    # Measure from the Gram determinant: valid for any gdim >= tdim.
    measure = np.sqrt(np.abs(np.linalg.det(edges @ edges.transpose(0, 2, 1)))) / math.factorial(d)
    squared = sum(
        np.sum((v[:, i] - v[:, j]) ** 2, axis=1) for i, j in itertools.combinations(range(d + 1), 2)
    )
    q = 4 * np.sqrt(3) * measure / squared if d == 2 else 12 * (3 * measure) ** (2 / 3) / squared
    if reference_orientation is not None:
        q = q * orientation(mesh) * reference_orientation
    return q


@dataclass(frozen=True)
class QualityParameters:
    """remesh_below: remesh when the worst cell's mean ratio falls below this, in (0, 1).

    The default sits under the worst cells Gmsh makes here (0.13 in the
    coarse 3D hinge, 0.58 in the 2D one), so a fresh mesh passes.
    """

    remesh_below: float = 0.1

    def __post_init__(self):
        number("remesh_below", self.remesh_below, 0.0, 1.0, low_open=True, high_open=True)


def needs_remesh(mesh, params: QualityParameters, reference_orientation=None) -> bool:
    """True, on every rank, when some cell's quality is below the threshold."""
    q = mean_ratio(mesh, reference_orientation)
    worst = mesh.comm.allreduce(q.min(initial=np.inf), op=MPI.MIN)
    return bool(worst < params.remesh_below)
