"""Contact-resolving refinement: balls of fine mesh where the poses touch.

A contact zone narrower than one element is not resolved: its pressure and
the hydrostatic stress under it then move with the mesh (docs/convergence-2d.md).
So the mesh is refined in a ball about every point where a pose of the run
touches an articular surface, to the size that puts `contact_facets` facets
across the zone, and grades back to the articular size outside it.

`Zone` is pure data: where the zones are is computed on a mesh of the joint
(solvers/contact_zones.py), so the same code serves the first mesh and every
remesh of a grown shape. This module only turns zones into Gmsh size fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import gmsh
import numpy as np


@dataclass(frozen=True)
class Zone:
    """A ball of fine mesh about a touch point.

    centre: the touch point (3 components, z = 0 in 2D), mm.
    zone_radius_mm: radius of the geometric overlap of the two surfaces when
        pressed rigidly by the indentation past first touch (the Hertz contact
        radius is 1/sqrt(2) of it in 3D).
    """

    centre: tuple[float, float, float]
    zone_radius_mm: float

    def facet_size_mm(self, contact_facets: int) -> float:
        """The element size that puts `contact_facets` facets across the zone."""
        return 2.0 * self.zone_radius_mm / contact_facets


def zone_sizes(zones: list[Zone], mesh_size, rudiment_radius_mm: float) -> list[tuple]:
    """(centre, ball radius, fine size) of each zone, mm.

    The fine size never goes below that of a zone as wide as the rudiment,
    where the estimate of a conforming (grown, cupped) contact runs wide."""
    out = []
    for zone in zones:
        radius = min(zone.zone_radius_mm, rudiment_radius_mm)
        h_zone = min(mesh_size.size_mm, zone.facet_size_mm(mesh_size.contact_facets))
        out.append((np.asarray(zone.centre), mesh_size.contact_margin * radius, h_zone))
    return out


def size_at(
    points: np.ndarray, zones: list[Zone], mesh_size, rudiment_radius_mm: float
) -> np.ndarray:
    """The element size the zones ask for at `points` (n, 3), mm: inf where
    they ask nothing. The same law as the Gmsh fields of add_size_fields."""
    size = np.full(len(points), np.inf)
    if mesh_size.contact_facets == 0:
        return size
    for centre, ball, h_zone in zone_sizes(zones, mesh_size, rudiment_radius_mm):
        beyond = np.maximum(np.linalg.norm(points - centre, axis=1) - ball, 0.0)
        size = np.minimum(size, h_zone + mesh_size.contact_grading * beyond)
    return size


def add_size_fields(zones: list[Zone], mesh_size, rudiment_radius_mm: float) -> list[int]:
    """Gmsh Ball fields, one a zone, for the current model; returns their tags.

    Inside the ball the size is the zone's fine size; outside it grows by
    `contact_grading` per mm of distance, so combined (Min) with the joint's
    other fields it hands over to them smoothly wherever it passes them.

    Args:
        zones: where to refine.
        mesh_size: models.MeshSize: `contact_facets` across each zone (0: no
            refinement), `contact_margin` the ball radius in zone radii,
            `contact_grading` the growth of the element size outside the ball.
        rudiment_radius_mm: the widest zone counted (see zone_sizes).

    Returns:
        Field tags, to combine (Min) with the other size fields.
    """
    if mesh_size.contact_facets == 0:
        return []
    f = gmsh.model.mesh.field
    coarsest = mesh_size.size_mm * mesh_size.capsule_ratio
    tags = []
    for centre, ball, h_zone in zone_sizes(zones, mesh_size, rudiment_radius_mm):
        tag = f.add("Ball")
        for key, value in (
            ("Radius", ball),
            ("VIn", h_zone),
            ("VOut", coarsest),
            ("Thickness", (coarsest - h_zone) / mesh_size.contact_grading),
            ("XCenter", centre[0]),
            ("YCenter", centre[1]),
            ("ZCenter", centre[2]),
        ):
            f.setNumber(tag, key, float(value))
        tags.append(tag)
    return tags
