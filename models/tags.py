"""Physical-group numbers shared by every geometry, mesh and solver.

Gmsh writes them as physical groups; dolfinx reads them back as cell tags
(bodies) and facet tags (surfaces). Every boundary surface of every body
carries exactly one facet tag, so a solver can select, say, the articular
surface of the distal rudiment without knowing how the geometry was built.
"""

from collections.abc import Sequence
from enum import IntEnum

import numpy as np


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


# The two cartilage rudiments: the bodies that are loaded, grow and are measured.
RUDIMENTS = (Body.PROXIMAL, Body.DISTAL)

# The surfaces of each rudiment: its far end (away from the joint: the proximal
# one clamped, the distal one loaded), its joint surface, and the rest.
FAR_END = {Body.PROXIMAL: Surface.PROXIMAL_FIXED, Body.DISTAL: Surface.DISTAL_LOADED}
ARTICULAR = {Body.PROXIMAL: Surface.PROXIMAL_ARTICULAR, Body.DISTAL: Surface.DISTAL_ARTICULAR}
LATERAL = {Body.PROXIMAL: Surface.PROXIMAL_LATERAL, Body.DISTAL: Surface.DISTAL_LATERAL}
SURFACES_OF = {
    Body.PROXIMAL: (Surface.PROXIMAL_FIXED, Surface.PROXIMAL_ARTICULAR, Surface.PROXIMAL_LATERAL),
    Body.DISTAL: (Surface.DISTAL_LOADED, Surface.DISTAL_ARTICULAR, Surface.DISTAL_LATERAL),
    Body.CAPSULE: (Surface.CAPSULE_INNER, Surface.CAPSULE_OUTER),
}

# One tag, or several that form one surface (a cap and its shaft, say).
Tags = int | Sequence[int]

# What the distal cap may touch of the proximal rudiment: past 90 degrees of
# hinge flexion it meets the proximal shaft, not only the proximal cap.
PROXIMAL_CONTACT = (Surface.PROXIMAL_ARTICULAR, Surface.PROXIMAL_LATERAL)


def tagged(meshtags, tags: Tags) -> np.ndarray:
    """Local entities carrying any of `tags`, sorted.

    Args:
        meshtags: dolfinx MeshTags (cell or facet tags).
        tags: one tag or several (a surface may span, say, a rudiment's cap and
            its shaft).

    Returns:
        The entity indices, int32, each once.
    """
    tags = np.atleast_1d(np.asarray(tags, dtype=np.int32))
    return np.unique(np.concatenate([meshtags.find(int(t)) for t in tags])).astype(np.int32)
