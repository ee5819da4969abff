"""The bodies of a joint mesh as rigid objects: their nodes, rigid motions, and
how far one can move before it touches another.

The bodies share no nodes, so moving the geometry nodes of one body moves it
and leaves the rest of the mesh where it is. The loading (turning the distal
rudiment into a pose, bringing it to first touch), the contact zones and the
realignment after growth all move bodies through here.
"""

from __future__ import annotations

import dolfinx
import numpy as np
from scipy.spatial import cKDTree

from models.mesh import entity_nodes
from models.parallel import owned
from models.tags import Tags, tagged


def body_nodes(mesh: dolfinx.mesh.Mesh, cell_tags: dolfinx.mesh.MeshTags, body: int) -> np.ndarray:
    """Local geometry nodes (ghosts included) of the cells tagged `body`, sorted."""
    return np.unique(mesh.geometry.dofmap[cell_tags.find(int(body))])


def surface_nodes(
    mesh: dolfinx.mesh.Mesh, facet_tags: dolfinx.mesh.MeshTags, surface: int
) -> np.ndarray:
    """Local geometry nodes of the facets tagged `surface`, sorted."""
    return np.unique(entity_nodes(mesh, mesh.topology.dim - 1, facet_tags.find(int(surface))))


def move(
    mesh: dolfinx.mesh.Mesh,
    nodes: np.ndarray,
    rotation: np.ndarray | None = None,
    shift: np.ndarray | None = None,
) -> None:
    """Move geometry nodes rigidly: x -> rotation x + shift (about the origin).

    Args:
        mesh: whose geometry to change.
        nodes: the geometry nodes to move, say body_nodes(...).
        rotation: (gdim, gdim), or None for none.
        shift: (gdim,), or None for none.
    """
    gdim = mesh.geometry.dim
    x = mesh.geometry.x[nodes, :gdim]
    if rotation is not None:
        x = x @ np.asarray(rotation).T
    if shift is not None:
        x = x + np.asarray(shift, dtype=float)
    mesh.geometry.x[nodes, :gdim] = x


def surface_vertices(
    mesh: dolfinx.mesh.Mesh, facet_tags: dolfinx.mesh.MeshTags, tags: Tags
) -> np.ndarray:
    """Vertex coordinates (facets, gdim, gdim) of the facets carrying any of `tags`,
    gathered on every rank (each facet once)."""
    fdim = mesh.topology.dim - 1
    facets = owned(tagged(facet_tags, tags), mesh.topology.index_map(fdim))
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    gdim = mesh.geometry.dim
    local = mesh.geometry.x[entity_nodes(mesh, fdim, facets)][:, :, :gdim]
    return np.concatenate(mesh.comm.allgather(local))


def ray_hits(
    points: np.ndarray, facets: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every (point, facet) hit of the rays points + t d.

    Args:
        points: (n, gdim) ray origins.
        facets: (m, gdim, gdim) facet vertices.
        d: unit direction (gdim).

    Returns:
        (point indices, signed distances t) of the hits.
    """
    gdim = points.shape[1]
    # Coordinates in the plane normal to d: a ray hits a facet iff its foot lies in the
    # facet's shadow.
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


def touch_distance(
    mesh: dolfinx.mesh.Mesh,
    facet_tags: dolfinx.mesh.MeshTags,
    moving_tag: Tags,
    fixed_tag: Tags,
    direction: np.ndarray,
) -> float:
    """How far the surface `moving_tag` can translate along `direction` before it
    touches the surface `fixed_tag` (negative if they already overlap).

    Args:
        mesh, facet_tags: the joint mesh and its surface tags.
        moving_tag, fixed_tag: a tag or a sequence of tags each.
        direction: the direction of motion (need not be unit).

    Returns:
        The distance, the same on every rank.
    """
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    moving = surface_vertices(mesh, facet_tags, moving_tag)
    fixed = surface_vertices(mesh, facet_tags, fixed_tag)
    # A first touch is at a vertex of one surface on a facet of the other (up to mesh-size
    # error at edge-edge touches), so cast rays both ways.
    _, forward = ray_hits(np.unique(moving.reshape(-1, d.size), axis=0), fixed, d)
    _, backward = ray_hits(np.unique(fixed.reshape(-1, d.size), axis=0), moving, -d)
    t = np.concatenate([forward, backward])
    if t.size == 0:
        raise ValueError(f"surface {moving_tag} moving along {d} never meets surface {fixed_tag}")
    return float(t.min())
