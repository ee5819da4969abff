"""The frame of one body of a joint: where it sits and which way it points.

A frame is the body's articular tip (apex), the unit vector of its long axis
pointing away from the joint, its length along that axis and its radius
(models/layout.py places them; models/bodies.py builds a body on one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Frame:
    """`apex` and `axis` have `dim` components (3D (x, z) is 2D (x, y))."""

    apex: np.ndarray
    axis: np.ndarray
    length_mm: float
    radius_mm: float
    shape: str  # the name of its models.bodies.Shape: "rudiment" or "plate"

    @property
    def far_end(self) -> np.ndarray:
        return self.apex + self.length_mm * self.axis
