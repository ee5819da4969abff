"""Shape numbers of a joint, from its mesh: what the paper shows as pictures.

- The profile of each articular surface in the sagittal section (and the
  frontal one in 3D), measured along its arc (runs/measures/profiles.py): the
  local curvature at the midline (1/mm) and the depth of the midline below the
  chord across one rudiment radius (um): positive convex (bulging towards the
  other rudiment), negative concave. A hemisphere of radius R gives 1/R and a
  depth of R - sqrt(R^2 - R^2/4), a flat plate 0 and 0.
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
import ufl
from mpi4py import MPI

from models import Body, Frame, Surface
from models.ends import facet_corners, far_end_centre, owned_facets
from models.tags import ARTICULAR
from runs.measures.profiles import ProfileMeasures, ProfileParameters, surface_profile


def _gather(comm: MPI.Comm, local: np.ndarray, width: int) -> np.ndarray:
    return np.concatenate(comm.allgather(local.reshape(-1, width)))


def sagittal_outline(mesh, facet_tags, surface: Surface) -> np.ndarray:
    """Points (x, z) of a surface's section by the sagittal plane y = 0, on
    every rank. In 2D the surface is its own section."""
    tdim = mesh.topology.dim
    corners = facet_corners(mesh, owned_facets(mesh, facet_tags, surface))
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


@dataclass(frozen=True)
class RudimentShape:
    volume_mm3: float  # area (mm^2) in 2D
    length_mm: float
    width_mm: float
    posterior_epiphysis_mm3: float
    anterior_epiphysis_mm3: float
    profiles: dict[str, ProfileMeasures]  # by plane: "sagittal" (and "frontal" in 3D)


def rudiment_shape(
    mesh,
    cell_tags,
    facet_tags,
    body: Body,
    frame: Frame,
    radius_mm: float,
    params: ProfileParameters = ProfileParameters(),
) -> RudimentShape:
    """The shape numbers of one rudiment (collective over the mesh's ranks).

    Args:
        frame: the rudiment's frame: its axis is the long axis.
        radius_mm: the unit of the profile widths in `params`: the rudiments'
            radius, for the plate too, whose contact is with a rudiment's end.
        params: the widths of the profile measures."""
    comm, gdim = mesh.comm, mesh.geometry.dim
    axis = sagittal(frame.axis)
    axis = axis / np.linalg.norm(axis)
    lateral = np.array([-axis[1], axis[0]])
    origin = sagittal(far_end_centre(mesh, facet_tags, body))

    cells = cell_tags.indices[cell_tags.values == body]
    nodes = np.unique(mesh.geometry.dofmap[cells])
    x = mesh.geometry.x[nodes][:, [0, 2] if gdim == 3 else [0, 1]]
    s, t = (x - origin) @ axis, (x - origin) @ lateral

    def extent(v):
        return comm.allreduce(v.max(initial=-np.inf), op=MPI.MAX) - comm.allreduce(
            v.min(initial=np.inf), op=MPI.MIN
        )

    tip = comm.allreduce(s.min(initial=np.inf), op=MPI.MIN)

    planes = ("sagittal", "frontal") if gdim == 3 else ("sagittal",)
    far = far_end_centre(mesh, facet_tags, body)
    profiles = {
        plane: surface_profile(
            mesh, facet_tags, ARTICULAR[body], far, frame.axis, radius_mm, params, plane
        )
        for plane in planes
    }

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
        return comm.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(expr * dx(int(body)))), op=MPI.SUM
        )

    return RudimentShape(
        volume_mm3=integral(1.0),
        length_mm=float(extent(s)),
        width_mm=float(extent(t)),
        posterior_epiphysis_mm3=integral(near_tip * ufl.conditional(ufl.lt(X[0], 0.0), 1.0, 0.0)),
        anterior_epiphysis_mm3=integral(near_tip * ufl.conditional(ufl.gt(X[0], 0.0), 1.0, 0.0)),
        profiles=profiles,
    )
