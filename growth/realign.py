"""Realignment after a growth step (docs/model.md section 4, step 5).

The growth solve leaves each rudiment free, so growth moves and turns it a
little. Before the next step:

- the proximal rudiment's fixed end is put back where it was, facing the way
  it faced (the best rigid fit of its end-face nodes, before against after);
- the distal rudiment's loaded end likewise, and then the distal rudiment is
  moved along the load axis until its distance to the proximal rudiment along
  that axis is the rest value measured on the initial joint.

Only rigid motions are applied, so the grown shapes are kept exactly. The
capsule never moves.
"""

from __future__ import annotations

import dolfinx
import numpy as np

from models.mesh import entity_nodes
from models.tags import PROXIMAL_CONTACT, Body, Surface
from solvers.loading import body_nodes, touch_distance

END_OF = {Body.PROXIMAL: Surface.PROXIMAL_FIXED, Body.DISTAL: Surface.DISTAL_LOADED}


def surface_nodes(mesh: dolfinx.mesh.Mesh, facet_tags: dolfinx.mesh.MeshTags, surface: Surface) -> np.ndarray:
    """Local geometry nodes of the facets tagged `surface`."""
    return np.unique(entity_nodes(mesh, mesh.topology.dim - 1, facet_tags.find(int(surface))))


def rigid_fit(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising sum |R p + t - q|^2 (Kabsch)."""
    p0, q0 = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((P - p0).T @ (Q - q0))
    D = np.eye(P.shape[1])
    D[-1, -1] = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ D @ U.T
    return R, q0 - R @ p0


def move_rigidly(mesh, nodes: np.ndarray, R: np.ndarray, t: np.ndarray) -> None:
    gdim = mesh.geometry.dim
    x = mesh.geometry.x
    x[nodes, :gdim] = x[nodes, :gdim] @ R.T + t


def restore_end(mesh, cell_tags, facet_tags, body: Body, reference_x: np.ndarray) -> None:
    """Move `body` rigidly so that its end face best matches the node positions
    `reference_x` (the geometry array before growth; same mesh, same nodes)."""
    comm, gdim = mesh.comm, mesh.geometry.dim
    end = surface_nodes(mesh, facet_tags, END_OF[body])
    # Owned nodes only, so that each node counts once whatever the number of
    # ranks; every rank fits the same gathered pairs, so shared nodes move alike.
    end = end[end < mesh.geometry.index_map().size_local]
    P = np.concatenate(comm.allgather(mesh.geometry.x[end, :gdim]))
    Q = np.concatenate(comm.allgather(reference_x[end, :gdim]))
    R, t = rigid_fit(P, Q)
    move_rigidly(mesh, body_nodes(mesh, cell_tags, body), R, t)


def approach_distance(mesh, facet_tags, direction: np.ndarray) -> float:
    """How far the distal articular surface can move along `direction` before
    it touches the proximal rudiment."""
    return touch_distance(mesh, facet_tags, Surface.DISTAL_ARTICULAR, PROXIMAL_CONTACT, direction)


def realign(mesh, cell_tags, facet_tags, reference_x: np.ndarray, load_direction: np.ndarray,
            rest_approach_mm: float) -> float:
    """Realign both rudiments after growth (see the module docstring); returns
    the shift along the load axis that restored the rest approach (mm)."""
    for body in (Body.PROXIMAL, Body.DISTAL):
        restore_end(mesh, cell_tags, facet_tags, body, reference_x)
    d = np.asarray(load_direction, dtype=float) / np.linalg.norm(load_direction)
    shift = approach_distance(mesh, facet_tags, d) - rest_approach_mm
    move_rigidly(mesh, body_nodes(mesh, cell_tags, Body.DISTAL), np.eye(len(d)), shift * d)
    return shift
