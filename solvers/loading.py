"""Loading of a joint (docs/model.md section 2): pose, rigid approach to first touch,
then the applied displacement of the distal rudiment's loaded end.

Moving a body moves its mesh nodes; the bodies share no nodes, so the rest of
the mesh stays where it is. Build the ContactSolver after the move: pairing
reads the geometry.
"""

from dataclasses import dataclass

import numpy as np
from dolfinx import mesh as dmesh
from scipy.spatial import cKDTree

from models.mesh import entity_nodes
from solvers.pairing import tagged_facets


@dataclass(frozen=True)
class LoadCase:
    """Direction the distal rudiment moves in (towards the proximal one) and how far past first touch."""

    direction: tuple
    indentation_mm: float = 0.010

    def __post_init__(self):
        if not len(self.direction) in (2, 3) or not np.linalg.norm(self.direction) > 0:
            raise ValueError(f"direction must be a non-zero 2- or 3-vector, got {self.direction}")
        if not 0 <= self.indentation_mm < 1.0:
            raise ValueError(f"indentation_mm must be in [0, 1), got {self.indentation_mm}")

    @property
    def unit(self):
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    @property
    def displacement_mm(self):
        return self.indentation_mm * self.unit


def rotation(axis, angle_deg):
    """Rotation matrix by angle_deg about a 3D axis (right-handed), or in-plane in 2D when axis is None."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    if axis is None:
        return np.array([[c, -s], [s, c]])
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return c * np.eye(3) + s * cross + (1 - c) * np.outer(k, k)


def body_nodes(mesh, cell_tags, body):
    return np.unique(mesh.geometry.dofmap[cell_tags.find(int(body))])


def move_body(mesh, cell_tags, body, rotation_matrix=None, pivot=None, shift=None):
    """Rigidly move one body: rotate about pivot, then shift."""
    gdim = mesh.geometry.dim
    nodes = body_nodes(mesh, cell_tags, body)
    x = mesh.geometry.x[nodes, :gdim]
    if rotation_matrix is not None:
        pivot = np.zeros(gdim) if pivot is None else np.asarray(pivot, dtype=float)
        x = (x - pivot) @ np.asarray(rotation_matrix).T + pivot
    if shift is not None:
        x = x + np.asarray(shift, dtype=float)
    mesh.geometry.x[nodes, :gdim] = x


def facet_vertices(mesh, facet_tags, tag):
    """Vertex coordinates (n, gdim, gdim) of all facets with `tag` (one or several), gathered on every rank."""
    fdim = mesh.topology.dim - 1
    facets = tagged_facets(facet_tags, tag)
    facets = facets[facets < mesh.topology.index_map(fdim).size_local]
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    gdim = mesh.geometry.dim
    local = mesh.geometry.x[entity_nodes(mesh, fdim, facets)][:, :, :gdim]
    return np.concatenate(mesh.comm.allgather(local))


def ray_hits(points, facets, d):
    """Every (point, facet) hit of the rays points + t d: (point indices, signed distances t)."""
    gdim = points.shape[1]
    # Coordinates in the plane normal to d: a ray hits a facet iff its foot lies in the facet's shadow.
    basis = np.linalg.svd(d[None, :])[2][1:]
    p2, f2 = points @ basis.T, facets @ basis.T
    centre = f2.mean(axis=1)
    reach = np.linalg.norm(f2 - centre[:, None], axis=2).max() * (1 + 1e-9)
    candidates = cKDTree(centre).query_ball_point(p2, reach)
    lengths = np.array([len(c) for c in candidates])
    if lengths.sum() == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    pi = np.repeat(np.arange(len(points)), lengths)
    fi = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates])
    v = f2[fi]
    rhs = p2[pi] - v[:, 0]
    if gdim == 2:
        e = v[:, 1, 0] - v[:, 0, 0]
        s = rhs[:, 0] / np.where(e == 0, np.inf, e)
        bary = np.stack([1 - s, s], axis=1)
    else:
        J = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]], axis=2)
        ok = np.abs(np.linalg.det(J)) > 1e-300
        s = np.linalg.solve(J[ok], rhs[ok][..., None])[..., 0]
        pi, fi = pi[ok], fi[ok]
        bary = np.column_stack([1 - s.sum(axis=1), s])
    inside = (bary >= -1e-10).all(axis=1)
    hit = np.einsum("pv,pvd->pd", bary[inside], facets[fi[inside]])
    return pi[inside], (hit - points[pi[inside]]) @ d


def touch_distance(mesh, facet_tags, moving_tag, fixed_tag, direction):
    """How far the surface `moving_tag` can translate along `direction` before it
    touches the surface `fixed_tag` (negative if they already overlap). Either may
    be a sequence of tags."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    moving = facet_vertices(mesh, facet_tags, moving_tag)
    fixed = facet_vertices(mesh, facet_tags, fixed_tag)
    # A first touch is at a vertex of one surface on a facet of the other (up to mesh-size
    # error at edge-edge touches), so cast rays both ways.
    _, forward = ray_hits(np.unique(moving.reshape(-1, d.size), axis=0), fixed, d)
    _, backward = ray_hits(np.unique(fixed.reshape(-1, d.size), axis=0), moving, -d)
    t = np.concatenate([forward, backward])
    if t.size == 0:
        raise ValueError(f"surface {moving_tag} moving along {d} never meets surface {fixed_tag}")
    return float(t.min())


def bring_into_contact(mesh, cell_tags, facet_tags, moving_body, moving_tag, fixed_tag, direction):
    """Translate `moving_body` along `direction` until its surface `moving_tag` touches `fixed_tag`."""
    t = touch_distance(mesh, facet_tags, moving_tag, fixed_tag, direction)
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    move_body(mesh, cell_tags, moving_body, shift=t * d)
    return t

