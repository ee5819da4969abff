"""Shape numbers of a joint, from its mesh: what the paper shows as pictures.

- Signed curvature of each articular surface at the sagittal midline (1/mm):
  positive convex (bulging towards the other rudiment), negative concave.
  It is the curvature of a circle fitted to the section of the articular
  surface by the sagittal plane, within `half_width_mm` of the long axis.
  A hemisphere of radius R gives 1/R, a flat plate 0.
- Volume, length (extent along the long axis) and width (extent across it in
  the sagittal plane) of each rudiment.
- Epiphyseal volume posterior (x < 0) and anterior (x > 0) of the long axis,
  within one radius of the articular tip: where the joint end grows.

The long axis of a rudiment is the line along its frame axis (models.layout)
through the centre of its far end, which the realignment keeps in place.
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import numpy as np
import scipy.linalg
import ufl
from mpi4py import MPI

from models import Body, Frame, Surface
from models.mesh import entity_nodes
from models.tags import ARTICULAR

FAR_END = {Body.PROXIMAL: Surface.PROXIMAL_FIXED, Body.DISTAL: Surface.DISTAL_LOADED}


def _facets(facet_tags, tags) -> np.ndarray:
    return facet_tags.indices[np.isin(facet_tags.values, [int(t) for t in tags])]


def _corners(mesh, facets: np.ndarray) -> np.ndarray:
    """Vertex coordinates (facets, vertices, 3) of facets."""
    return mesh.geometry.x[entity_nodes(mesh, mesh.topology.dim - 1, facets)]


def _gather(comm: MPI.Comm, local: np.ndarray, width: int) -> np.ndarray:
    return np.concatenate(comm.allgather(local.reshape(-1, width)))


def sagittal_outline(mesh, facet_tags, surface: Surface) -> np.ndarray:
    """Points (x, z) of a surface's section by the sagittal plane y = 0, on
    every rank. In 2D the surface is its own section."""
    tdim = mesh.topology.dim
    facets = _facets(facet_tags, [surface])
    facets = facets[facets < mesh.topology.index_map(tdim - 1).size_local]
    corners = _corners(mesh, facets)
    if tdim == 2:
        return _gather(mesh.comm, corners[:, :, :2], 2)
    points = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ya, yb = corners[:, a, 1], corners[:, b, 1]
        crossing = ya * yb < 0
        t = ya[crossing] / (ya[crossing] - yb[crossing])
        p = corners[crossing, a] + t[:, None] * (corners[crossing, b] - corners[crossing, a])
        points.append(p[:, [0, 2]])
    return _gather(mesh.comm, np.vstack(points), 2)


def sagittal(v: np.ndarray) -> np.ndarray:
    """The (x, z) components of a 3D vector; 2D vectors are already so."""
    return v[[0, 2]] if len(v) == 3 else v


def far_end_centre(mesh, facet_tags, body: Body) -> np.ndarray:
    """Mean of the far-end facet vertices (gdim components), on every rank."""
    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    facets = _facets(facet_tags, [FAR_END[body]])
    facets = facets[facets < mesh.topology.index_map(tdim - 1).size_local]
    x = _corners(mesh, facets)[:, :, :gdim]
    total = mesh.comm.allreduce(x.reshape(-1, gdim).sum(axis=0), op=MPI.SUM)
    count = mesh.comm.allreduce(x.shape[0] * x.shape[1], op=MPI.SUM)
    return total / count


def midline_curvature(outline: np.ndarray, origin: np.ndarray, axis: np.ndarray,
                      half_width_mm: float) -> float:
    """Signed curvature (1/mm) at the axis line of an outline in the sagittal plane.

    `origin` is a point of the axis line, `axis` points into the body. The
    points within `half_width_mm` of the axis get a circle fitted to them
    (Pratt's algebraic fit, which takes a straight line as a circle of zero
    curvature, and is exact for a circle from three points up)."""
    a = axis / np.linalg.norm(axis)
    n = np.array([-a[1], a[0]])
    s, t = (outline - origin) @ a, (outline - origin) @ n
    near = np.abs(t) <= half_width_mm
    if np.count_nonzero(near) < 3:
        raise ValueError(f"only {np.count_nonzero(near)} outline points within {half_width_mm} mm of the axis; "
                         "widen half_width_mm or refine the mesh")
    # Centred and scaled for conditioning: F = A |p|^2 + B t + C s + D = 0.
    t0, s0 = t[near].mean(), s[near].mean()
    scale = half_width_mm
    pt, ps = (t[near] - t0) / scale, (s[near] - s0) / scale
    Z = np.column_stack([pt**2 + ps**2, pt, ps, np.ones_like(pt)])
    N = np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float)
    values, vectors = scipy.linalg.eig(Z.T @ Z, N)
    values = np.real(values)
    finite = np.isfinite(values) & (values > -1e-12 * np.abs(values[np.isfinite(values)]).max(initial=1.0))
    A, B, C, D = np.real(vectors[:, np.flatnonzero(finite)[np.argmin(values[finite])]])
    norm = np.sqrt(B**2 + C**2 - 4 * A * D)
    A, B, C, D = A / norm, B / norm, C / norm, D / norm
    # The circle's point on the axis line (t = 0), nearest the data.
    ta = (0 - t0) / scale
    roots = np.roots([A, C, A * ta**2 + B * ta + D]) if abs(A) > 1e-14 else np.array([-(B * ta + D) / C])
    sa = np.real(roots[np.argmin(np.abs(roots - 0))])
    # Convex (centre deeper in the body than the surface) when F grows outwards.
    dF_ds = 2 * A * sa + C
    return float(-2 * A * np.sign(dF_ds) / scale)


@dataclass(frozen=True)
class RudimentShape:
    volume_mm3: float  # area (mm^2) in 2D
    length_mm: float
    width_mm: float
    curvature_per_mm: float
    posterior_epiphysis_mm3: float
    anterior_epiphysis_mm3: float


def rudiment_shape(mesh, cell_tags, facet_tags, body: Body, frame: Frame,
                   half_width_mm: float) -> RudimentShape:
    """The shape numbers of one rudiment (collective over the mesh's ranks)."""
    comm, gdim = mesh.comm, mesh.geometry.dim
    axis = sagittal(frame.axis)
    axis = axis / np.linalg.norm(axis)
    lateral = np.array([-axis[1], axis[0]])
    origin = sagittal(far_end_centre(mesh, facet_tags, body))

    cells = cell_tags.indices[cell_tags.values == body]
    nodes = np.unique(mesh.geometry.dofmap[cells])
    x = mesh.geometry.x[nodes][:, [0, 2] if gdim == 3 else [0, 1]]
    s, t = (x - origin) @ axis, (x - origin) @ lateral
    extent = lambda v: comm.allreduce(v.max(initial=-np.inf), op=MPI.MAX) - comm.allreduce(
        v.min(initial=np.inf), op=MPI.MIN)
    tip = comm.allreduce(s.min(initial=np.inf), op=MPI.MIN)

    outline = sagittal_outline(mesh, facet_tags, ARTICULAR[body])
    curvature = midline_curvature(outline, origin, axis, half_width_mm)

    # Volumes by UFL over the body, split by the sign of x, near the tip. The
    # positions enter as Constants, so that the form compiles once for all steps.
    X = ufl.SpatialCoordinate(mesh)
    X2 = ufl.as_vector([X[0], X[2]]) if gdim == 3 else X
    c_origin = dolfinx.fem.Constant(mesh, np.asarray(origin, dtype=float))
    c_axis = dolfinx.fem.Constant(mesh, np.asarray(axis, dtype=float))
    c_reach = dolfinx.fem.Constant(mesh, float(tip + frame.radius_mm))
    along = ufl.dot(X2 - c_origin, c_axis)
    near_tip = ufl.conditional(ufl.lt(along, c_reach), 1.0, 0.0)
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=cell_tags)

    def integral(expr):
        return comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(expr * dx(int(body)))), op=MPI.SUM)

    return RudimentShape(
        volume_mm3=integral(1.0),
        length_mm=float(extent(s)),
        width_mm=float(extent(t)),
        curvature_per_mm=curvature,
        posterior_epiphysis_mm3=integral(near_tip * ufl.conditional(ufl.lt(X[0], 0.0), 1.0, 0.0)),
        anterior_epiphysis_mm3=integral(near_tip * ufl.conditional(ufl.gt(X[0], 0.0), 1.0, 0.0)),
    )
