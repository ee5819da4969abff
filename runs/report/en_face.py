"""The articular surfaces seen en face: each as the joint sees it, along its own axis.

A side view shows a 3D joint's contact only at its rim. Here each rudiment's
articular surface (the cells of its boundary that face the joint, within
FACING_DEG of its axis and one radius of its tip) is cut out of a field grid and
turned into a common frame: its tip at the origin, its axis onto +z (a plate's
face cut to REACH_RADII rudiment radii of the axis), so that one
camera looking along +z from the joint's side shows every surface of every run
of a kind alike, the proximal rudiment with anterior (+x) up.

pyvista is imported where it is used, not when this module is.
"""

from __future__ import annotations

import math

import numpy as np

from models import Body, Frame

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
    a = np.zeros(3)
    a[: len(frame.axis)] = frame.axis
    tip = np.zeros(3)
    tip[: len(frame.apex)] = frame.apex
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
