"""The articular surfaces seen en face: each as the joint sees it, along its own axis.

A side view shows a 3D joint's contact only at its rim. Here each rudiment's
articular surface (the cells of its boundary that face the joint, within
FACING_DEG of its axis and one radius of its tip) is cut out of a field grid and
turned into a common frame: its tip at the origin, its axis onto +z (a plate's
face cut to REACH_RADII rudiment radii of the axis), so that one
camera looking along +z from the joint's side shows every surface of every run
of a kind alike, the proximal rudiment with anterior (+x) up.

A grown surface is compared with another (a biological-only run's) in that
frame: `height_over` is how far each of its points stands out towards the joint
beyond the other surface, along the axis; `far_end` is where the rudiment's far
end lies along it, so that the two can be compared each from its own far end
(the runs realign their distal rudiments each by its own approach).

pyvista is imported where it is used, not when this module is.
"""

from __future__ import annotations

import math

import numpy as np

from models import Body, Frame
from models.rigid import ray_hits

FACING_DEG = 60.0  # a boundary cell is articular when its normal is this close to the joint's
REACH_RADII = 2.0  # how far from the axis a face is shown, in rudiment radii
# The camera of the en-face view: looking along +z from below, anterior (+x) up.
DIRECTION, UP = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)


def onto_z(axis: np.ndarray) -> np.ndarray:
    """The rotation that turns the unit `axis` onto +z about the axis normal to both
    (the identity for +z; a half turn about x for -z)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(a, z), float(a @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def articular_face(grid, body: Body, frame: Frame, reach_mm: float | None = None):
    """The articular surface of `body` in a grid (point data "body" names each
    point's), with the grid's point data, turned into the en-face frame.

    Args:
        grid: a pyvista grid of the joint in its start pose (a run's field grid).
        body: the rudiment.
        frame: its frame in the start pose (models.layout): the tip and the axis away
            from the joint; `radius_mm` bounds how far from the tip the surface reaches.
        reach_mm: how far from the axis the surface reaches at most (a plate's face is
            wider than the head that presses it); None: as far as it goes.

    Returns:
        A pyvista PolyData: the surface's cells, tip at the origin, axis along +z.
    """
    inside = np.asarray(grid.point_data["body"]) == int(body)
    part = grid.extract_points(inside, adjacent_cells=False)
    surface = part.extract_surface().compute_normals(
        cell_normals=True, point_normals=False, auto_orient_normals=True
    )
    a, tip = _axis_and_tip(frame)
    offset = np.asarray(surface.cell_centers().points) - tip
    along = offset @ a
    across = np.linalg.norm(offset - along[:, None] * a, axis=1)
    facing = np.asarray(surface.cell_data["Normals"]) @ -a
    keep = (facing > math.cos(math.radians(FACING_DEG))) & (along < frame.radius_mm)
    if reach_mm is not None:
        keep &= across <= reach_mm
    face = surface.extract_cells(np.flatnonzero(keep)).extract_surface()
    face.points = (np.asarray(face.points) - tip) @ onto_z(a).T
    return face


FAR_BAND = 0.01  # the far end's points: within this fraction of the length of the farthest


def _axis_and_tip(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    a, tip = np.zeros(3), np.zeros(3)
    a[: len(frame.axis)], tip[: len(frame.apex)] = frame.axis, frame.apex
    return a, tip


def far_end(grid, body: Body, frame: Frame) -> float:
    """Where the far end of `body` in a grid (point data "body") lies along its start
    frame's axis from the start tip [mm]: the mean over its points within FAR_BAND of
    its length of the farthest."""
    a, tip = _axis_and_tip(frame)
    along = (np.asarray(grid.points)[np.asarray(grid.point_data["body"]) == int(body)] - tip) @ a
    return float(along[along >= along.max() - FAR_BAND * frame.length_mm].mean())


def height_over(face, reference) -> np.ndarray:
    """How far each point of `face` stands out towards the joint (-z) beyond the
    surface `reference`, both in the en-face frame (articular_face): the distance
    along z from the point to where `reference` lies at the same (x, y), positive
    where `face` is the nearer to the joint; NaN where `reference` is not under it.

    Args:
        face, reference: pyvista surfaces of triangles, turned by articular_face.

    Returns:
        One height per point of `face` [mm].
    """
    points = np.asarray(face.points, dtype=float)
    triangles = reference.triangulate()
    corners = np.asarray(triangles.points)[triangles.faces.reshape(-1, 4)[:, 1:]]
    hit, t = ray_hits(points, corners, np.array([0.0, 0.0, 1.0]))
    height = np.full(len(points), np.nan)
    # A ray may cross the reference more than once (its rim folds back): the crossing
    # nearest the point is the surface under it.
    order = np.lexsort((np.abs(t), hit))
    first = np.unique(hit[order], return_index=True)[1]
    height[hit[order][first]] = t[order][first]
    return height
