"""Loading of a joint (docs/model.md section 2): pose, rigid approach to first touch,
then the applied displacement of the distal rudiment's loaded end.

Moving a body moves its mesh nodes (models/rigid.py); the bodies share no
nodes, so the rest of the mesh stays where it is. Build the ContactSolver
after the move: pairing reads the geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import numpy as np

from models import rigid
from models.tags import Tags
from models.validation import check, is_number, number


@dataclass(frozen=True)
class LoadCase:
    """Direction the distal rudiment moves in (towards the proximal one) and how far past
    first touch."""

    direction: tuple
    indentation_mm: float = 0.010

    def __post_init__(self):
        d = self.direction
        vector = (
            isinstance(d, (tuple, list, np.ndarray))
            and len(d) in (2, 3)
            and all(is_number(c) for c in d)
        )
        check("direction", d, vector and np.linalg.norm(d) > 0, "a non-zero 2- or 3-vector")
        number("indentation_mm", self.indentation_mm, 0.0, 1.0, high_open=True)

    @property
    def unit(self) -> np.ndarray:
        d = np.asarray(self.direction, dtype=float)
        return d / np.linalg.norm(d)

    @property
    def displacement_mm(self) -> np.ndarray:
        return self.indentation_mm * self.unit


def bring_into_contact(
    mesh: dolfinx.mesh.Mesh,
    cell_tags: dolfinx.mesh.MeshTags,
    facet_tags: dolfinx.mesh.MeshTags,
    moving_body: int,
    moving_tag: Tags,
    fixed_tag: Tags,
    direction: np.ndarray,
) -> float:
    """Translate `moving_body` along `direction` until its surface `moving_tag` touches `fixed_tag`.

    Returns:
        The distance moved (mm; negative if the surfaces overlapped).
    """
    t = rigid.touch_distance(mesh, facet_tags, moving_tag, fixed_tag, direction)
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    rigid.move(mesh, rigid.body_nodes(mesh, cell_tags, moving_body), shift=t * d)
    return t
