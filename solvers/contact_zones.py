"""Where each pose of a run touches the articular surfaces, read off a mesh.

For each pose the distal rudiment is turned into the pose (as the loading
does) and brought along the load direction to first touch, rigidly. The touch
point is where both zones centre. The gap along the load direction near it
grows as g = c r^2 with the distance r from the touch point (c = (1/R1 +
1/R2) / 2 for two spheres), so pressing the indentation delta past first touch
overlaps the undeformed surfaces within r = sqrt(delta / c): the zone radius.
c is fitted to the gaps at the surface vertices within `window_mm` of the
touch point, so it reads the grown shape as well as the initial one, and it
does not depend on how finely the vertices sample the zone.

The zones come back in the mesh's own configuration (the start pose): the
proximal zone where the touch point is, the distal zone at the material point
of the distal surface that touches there.
"""

from __future__ import annotations

import numpy as np

from models.layout import load_direction, pose_motion
from models.mesh import JointMesh
from models.parameters import Joint
from models.refinement import Zone
from models.rigid import body_nodes, move, ray_hits, surface_vertices
from models.tags import PROXIMAL_CONTACT, Body, Surface


def _nearest_hits(
    points: np.ndarray, facets: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Points whose ray along d meets the facets, and the distance to the first facet met
    (a ray may also cross the far side of a body)."""
    index, t = ray_hits(points, facets, d)
    first = np.full(len(points), np.inf)
    np.minimum.at(first, index, t)
    hit = np.isfinite(first)
    return points[hit], first[hit]


def touch_zone(
    jm: JointMesh, start: Joint, pose: Joint, indentation_mm: float, window_mm: float
) -> tuple[Zone, Zone]:
    """The contact zone of one pose on the proximal and on the distal surface.

    Args:
        jm: the joint's mesh, in the start pose (left as it was).
        start: the joint in the pose of the mesh.
        pose: the joint in the pose to load.
        indentation_mm: how far the load presses past first touch.
        window_mm: the gap is fitted within this distance of the touch point.

    Returns:
        (proximal zone, distal zone), in the mesh's configuration.
    """
    mesh, cell_tags, facet_tags = jm.mesh, jm.cell_tags, jm.facet_tags
    gdim = mesh.geometry.dim
    x0 = mesh.geometry.x.copy()
    try:
        Q, t = pose_motion(start, pose)
        move(mesh, body_nodes(mesh, cell_tags, Body.DISTAL), Q, t)
        d = load_direction(pose)
        moving = surface_vertices(mesh, facet_tags, Surface.DISTAL_ARTICULAR)
        fixed = surface_vertices(mesh, facet_tags, PROXIMAL_CONTACT)
    finally:
        mesh.geometry.x[:] = x0
    forward_at, forward = _nearest_hits(np.unique(moving.reshape(-1, gdim), axis=0), fixed, d)
    backward_at, backward = _nearest_hits(np.unique(fixed.reshape(-1, gdim), axis=0), moving, -d)
    if forward.size == 0:
        raise ValueError(
            f"pose {pose.sagittal_deg}/{pose.frontal_deg} deg: the distal surface moving "
            f"along {d} never meets the proximal rudiment"
        )
    touch = min(forward.min(initial=np.inf), backward.min(initial=np.inf))
    at = (
        forward_at[np.argmin(forward)] + forward.min() * d
        if forward.min(initial=np.inf) <= touch
        else backward_at[np.argmin(backward)]
    )
    # The gap is sampled at the distal vertices, moved to first touch: their rays
    # meet the facing proximal surface first (a proximal vertex's ray may cross its
    # own body before it meets the distal one).
    rel = forward_at + touch * d - at
    r2 = np.einsum("ij,ij->i", rel, rel) - (rel @ d) ** 2
    gaps = forward - touch
    near = (r2 > 0) & (r2 < window_mm**2)
    c = float(gaps[near] @ r2[near] / (r2[near] @ r2[near])) if near.any() else 0.0
    radius = float(np.sqrt(indentation_mm / c)) if c > 0 else window_mm
    # The distal material point: undo the approach, then the pose motion.
    distal_at = Q.T @ (at - touch * d - t)

    def zone(p):
        return Zone(tuple(float(v) for v in np.pad(p, (0, 3 - gdim))), radius)

    return zone(at), zone(distal_at)


def contact_zones(
    jm: JointMesh,
    start: Joint,
    poses: list[Joint],
    indentation_mm: float,
    window_fraction: float = 0.4,
) -> list[Zone]:
    """The contact zones of every pose on both rudiments (see the module docstring).

    Args:
        jm: the joint's mesh, in the start pose.
        start: the joint in the pose of the mesh.
        poses: the joint in each pose the run loads.
        indentation_mm: how far the load presses past first touch.
        window_fraction: the gap fit's window, as a fraction of the rudiment radius.

    Returns:
        Two zones a pose (proximal, distal), in the mesh's configuration; the
        same on every rank.
    """
    window = window_fraction * start.rudiment.radius_mm
    zones = []
    for pose in poses:
        zones.extend(touch_zone(jm, start, pose, indentation_mm, window))
    return zones
