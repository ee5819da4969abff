"""Physical-group numbers shared by every geometry, mesh and solver.

Gmsh writes them as physical groups; dolfinx reads them back as cell tags
(bodies) and facet tags (surfaces). Every boundary surface of every body
carries exactly one facet tag, so a solver can select, say, the articular
surface of the distal rudiment without knowing how the geometry was built.
"""

from enum import IntEnum


class Body(IntEnum):
    """Cell tags: one per body."""

    PROXIMAL = 1
    DISTAL = 2
    CAPSULE = 3


class Surface(IntEnum):
    """Facet tags: one per kind of boundary surface of each body."""

    PROXIMAL_FIXED = 11  # proximal (far) end of the proximal rudiment: clamped
    PROXIMAL_ARTICULAR = 12  # its joint surface (hemisphere, or plate face)
    PROXIMAL_LATERAL = 13  # the rest of its boundary
    DISTAL_LOADED = 21  # far end of the distal rudiment: displacement applied
    DISTAL_ARTICULAR = 22
    DISTAL_LATERAL = 23
    CAPSULE_INNER = 31  # capsule surfaces that face the rudiments
    CAPSULE_OUTER = 32  # sphere and truncation planes


ARTICULAR = {Body.PROXIMAL: Surface.PROXIMAL_ARTICULAR, Body.DISTAL: Surface.DISTAL_ARTICULAR}
SURFACES_OF = {
    Body.PROXIMAL: (Surface.PROXIMAL_FIXED, Surface.PROXIMAL_ARTICULAR, Surface.PROXIMAL_LATERAL),
    Body.DISTAL: (Surface.DISTAL_LOADED, Surface.DISTAL_ARTICULAR, Surface.DISTAL_LATERAL),
    Body.CAPSULE: (Surface.CAPSULE_INNER, Surface.CAPSULE_OUTER),
}

# What the distal cap may touch of the proximal rudiment: past 90 degrees of
# hinge flexion it meets the proximal shaft, not only the proximal cap.
PROXIMAL_CONTACT = (Surface.PROXIMAL_ARTICULAR, Surface.PROXIMAL_LATERAL)
