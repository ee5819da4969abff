"""Where a rudiment's far end is, and the frame of a grown rudiment.

The realignment keeps each rudiment's far end in place and its long axis as
built (growth/realign.py), so a grown rudiment's frame is its initial axis
through the centre of its far end, with its apex at the farthest node along
the axis: what the density (xi along the axis) and the shape measures read.
"""

from __future__ import annotations

import dolfinx
import numpy as np
from mpi4py import MPI

from models.layout import Frame
from models.mesh import entity_nodes
from models.parallel import owned
from models.rigid import body_nodes
from models.tags import FAR_END, Body, tagged


def owned_facets(mesh: dolfinx.mesh.Mesh, facet_tags, tag) -> np.ndarray:
    """The owned facets tagged `tag`: each facet once over the ranks."""
    return owned(tagged(facet_tags, tag), mesh.topology.index_map(mesh.topology.dim - 1))


def facet_corners(mesh: dolfinx.mesh.Mesh, facets: np.ndarray) -> np.ndarray:
    """Vertex coordinates (facets, vertices, 3) of facets."""
    return mesh.geometry.x[entity_nodes(mesh, mesh.topology.dim - 1, facets)]


def far_end_centre(mesh: dolfinx.mesh.Mesh, facet_tags, body: Body) -> np.ndarray:
    """Mean of the far-end facet vertices (gdim components), on every rank."""
    gdim = mesh.geometry.dim
    x = facet_corners(mesh, owned_facets(mesh, facet_tags, FAR_END[body]))[:, :, :gdim]
    total = mesh.comm.allreduce(x.reshape(-1, gdim).sum(axis=0), op=MPI.SUM)
    count = mesh.comm.allreduce(x.shape[0] * x.shape[1], op=MPI.SUM)
    return total / count


def grown_frame(mesh: dolfinx.mesh.Mesh, cell_tags, facet_tags, body: Body, frame0: Frame) -> Frame:
    """The frame of a grown rudiment (on every rank).

    Args:
        mesh: the joint's mesh, grown.
        cell_tags: its bodies.
        facet_tags: its surfaces (the far ends).
        body: the rudiment.
        frame0: its frame as built (models.layout), whose axis, radius and shape it keeps.

    Returns:
        Its apex, the farthest node along the axis from the far end's centre, and its
        length from there.
    """
    gdim = mesh.geometry.dim
    axis = frame0.axis
    far = far_end_centre(mesh, facet_tags, body)
    s = (far - mesh.geometry.x[body_nodes(mesh, cell_tags, body), :gdim]) @ axis
    length = mesh.comm.allreduce(float(s.max(initial=0.0)), op=MPI.MAX)
    return Frame(far - length * axis, axis, length, frame0.radius_mm, frame0.shape)
