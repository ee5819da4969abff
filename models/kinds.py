"""The joint kinds: what a hinge, a ball and socket and a paralysis differ by.

Each kind is one `JointKind` entry of `KINDS`, keyed by `Joint.kind`: the
shape of its proximal body (a models/bodies.py `Shape`; the distal body is
always a rudiment), where the distal head centre goes under each pivot,
which way "centres" presses, and the angles it moves in with their limit.
The paralysis is the hinge pair held in one pose: its entry is the hinge's.
Frames are 3D, z the proximal axis (models/parameters.py).

A hip would be one more entry: `proximal=CUP`, a `Shape` whose geometry is
a cup deeper than a hemisphere (a Gmsh ball cut from a slab, with its
articular test, reach and touch), `centre_about_proximal` and
`rolled_centre` keeping the head centre at the cup's centre (the pivot at
the head's centre), and `angles` with a third one, rotation about the distal
shaft, once Joint has that field (and distal_rotation turns about it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from models.bodies import PLATE, RUDIMENT, RudimentSize, Shape
from models.frame import Frame
from models.tags import Body

_Z = np.array([0.0, 0.0, 1.0])

# The angles of a pose (Joint's fields); a 2D model, the sagittal section, keeps
# only those that turn the distal rudiment within that plane.
ANGLES = ("sagittal_deg", "frontal_deg")
SECTION_ANGLES = ("sagittal_deg",)


class Spacing(Protocol):
    """What a kind's placement reads of a joint (models.parameters.Joint)."""

    @property
    def rudiment(self) -> RudimentSize: ...
    @property
    def gap_mm(self) -> float: ...


@dataclass(frozen=True)
class JointKind:
    """What one kind of joint is.

    proximal: the proximal body's shape (the distal body is a RUDIMENT).
    centre_about_proximal: the distal head centre when the distal axis `a`
        passes through the proximal joint centre, the head the gap away from
        the proximal body (pivots "proximal_centre" and "distal_centre").
    rolled_centre: the head centre once rolled without slip from the aligned
        pose to the axis `a` (pivot "rolling").
    press_centres: the unit load direction of "centres", from the 3D frames.
    angles: the pose angles (Joint fields) it moves in, in 3D.
    limit_deg: the largest magnitude of each.
    """

    proximal: Shape
    centre_about_proximal: Callable[[Spacing, np.ndarray], np.ndarray]
    rolled_centre: Callable[[Spacing, np.ndarray], np.ndarray]
    press_centres: Callable[[Spacing, dict[Body, Frame]], np.ndarray]
    angles: tuple[str, ...]
    limit_deg: float

    @property
    def shapes(self) -> dict[Body, Shape]:
        return {Body.PROXIMAL: self.proximal, Body.DISTAL: RUDIMENT}

    def moves_in(self, dim: int) -> tuple[str, ...]:
        """The angles a joint of this kind and dimension moves in."""
        return self.angles if dim == 3 else tuple(a for a in self.angles if a in SECTION_ANGLES)


def _hinge_centre(joint: Spacing, a: np.ndarray) -> np.ndarray:
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    # Past 90 degrees the cap faces the proximal shaft, not the proximal cap: it
    # stays the gap away from that cylinder.
    reach = 2 * R + g
    rise = float(a @ _Z)
    distance = reach if rise <= 0 else reach / math.sqrt(1 - rise**2)
    return np.array([0, 0, g / 2 + R]) + distance * a


def _hinge_rolled(joint: Spacing, a: np.ndarray) -> np.ndarray:
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    # Two equal heads rolling on each other: the line of centres bisects the
    # axes (-z of the proximal, a of the distal, both away from the joint).
    n = (a - _Z) / np.linalg.norm(a - _Z)
    return np.array([0, 0, g / 2 + R]) + (2 * R + g) * n


def _hinge_press(joint: Spacing, frames: dict) -> np.ndarray:
    """From the distal head centre towards the proximal one."""
    proximal, distal = frames[Body.PROXIMAL], frames[Body.DISTAL]
    d = (proximal.apex + joint.rudiment.radius_mm * _Z) - (
        distal.apex + distal.radius_mm * distal.axis
    )
    return d / np.linalg.norm(d)


def _ball_centre(joint: Spacing, a: np.ndarray) -> np.ndarray:
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    # The distal axis passes through the centre of the plate's face; the
    # top of the distal cap, its point nearest the plate, stays the gap below it.
    return np.array([0, 0, g / 2]) + (R + g) / float(-a @ _Z) * a


def _ball_rolled(joint: Spacing, a: np.ndarray) -> np.ndarray:
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    # On the flat plate the head rolls the arc R phi along the shaft's lean.
    lean = a - (a @ _Z) * _Z
    phi = math.acos(min(1.0, float(-a @ _Z)))
    side = lean / np.linalg.norm(lean) if np.linalg.norm(lean) > 1e-12 else lean
    return np.array([0, 0, g / 2 - R - g]) + R * phi * side


def _ball_press(joint: Spacing, frames: dict) -> np.ndarray:
    """A head pressed normally onto a flat face: along the plate's normal."""
    return frames[Body.PROXIMAL].axis


HINGE = JointKind(
    proximal=RUDIMENT,
    centre_about_proximal=_hinge_centre,
    rolled_centre=_hinge_rolled,
    press_centres=_hinge_press,
    angles=("sagittal_deg",),
    limit_deg=135.0,  # beyond it the shafts, not the ends, would meet
)

BALL_AND_SOCKET = JointKind(
    proximal=PLATE,
    centre_about_proximal=_ball_centre,
    rolled_centre=_ball_rolled,
    press_centres=_ball_press,
    angles=("sagittal_deg", "frontal_deg"),
    limit_deg=80.0,
)

KINDS: dict[str, JointKind] = {
    "hinge": HINGE,
    "ball_and_socket": BALL_AND_SOCKET,
    "paralysis": HINGE,  # the hinge pair, held in one pose
}


def movers(angle: str) -> str:
    """Which kinds move in `angle`, for a message: "a 3D ball and socket"."""
    names = [name.replace("_", " ") for name, kind in KINDS.items() if angle in kind.angles]
    return f"a 3D {' or '.join(names)}"
