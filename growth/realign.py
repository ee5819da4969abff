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

from models.parallel import owned
from models.rigid import body_nodes, move, surface_nodes, touch_distance
from models.tags import FAR_END, PROXIMAL_CONTACT, RUDIMENTS, Body, Surface


def rigid_fit(P: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising sum |R p + t - q|^2 (Kabsch)."""
    p0, q0 = P.mean(axis=0), Q.mean(axis=0)
    U, _, Vt = np.linalg.svd((P - p0).T @ (Q - q0))
    D = np.eye(P.shape[1])
    D[-1, -1] = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ D @ U.T
    return R, q0 - R @ p0


def restore_end(
    mesh: dolfinx.mesh.Mesh,
    cell_tags: dolfinx.mesh.MeshTags,
    facet_tags: dolfinx.mesh.MeshTags,
    body: Body,
    reference_x: np.ndarray,
) -> None:
    """Move `body` rigidly so that its end face best matches the node positions
    `reference_x` (the geometry array before growth; same mesh, same nodes)."""
    comm, gdim = mesh.comm, mesh.geometry.dim
    # Owned nodes only, so that each node counts once whatever the number of
    # ranks; every rank fits the same gathered pairs, so shared nodes move alike.
    end = owned(surface_nodes(mesh, facet_tags, FAR_END[body]), mesh.geometry.index_map())
    P = np.concatenate(comm.allgather(mesh.geometry.x[end, :gdim]))
    Q = np.concatenate(comm.allgather(reference_x[end, :gdim]))
    R, t = rigid_fit(P, Q)
    move(mesh, body_nodes(mesh, cell_tags, body), R, t)


def approach_distance(
    mesh: dolfinx.mesh.Mesh, facet_tags: dolfinx.mesh.MeshTags, direction: np.ndarray
) -> float:
    """How far the distal articular surface can move along `direction` before
    it touches the proximal rudiment."""
    return touch_distance(mesh, facet_tags, Surface.DISTAL_ARTICULAR, PROXIMAL_CONTACT, direction)


def realign(
    mesh: dolfinx.mesh.Mesh,
    cell_tags: dolfinx.mesh.MeshTags,
    facet_tags: dolfinx.mesh.MeshTags,
    reference_x: np.ndarray,
    load_direction: np.ndarray,
    rest_approach_mm: float,
) -> float:
    """Realign both rudiments after growth (see the module docstring); returns
    the shift along the load axis that restored the rest approach (mm)."""
    for body in RUDIMENTS:
        restore_end(mesh, cell_tags, facet_tags, body, reference_x)
    d = np.asarray(load_direction, dtype=float) / np.linalg.norm(load_direction)
    shift = approach_distance(mesh, facet_tags, d) - rest_approach_mm
    # As a rotation by the identity, as the fits are applied (the same arithmetic).
    move(mesh, body_nodes(mesh, cell_tags, Body.DISTAL), np.eye(len(d)), shift * d)
    return shift
