"""Where each body of a joint sits: the frame of each rudiment.

A rudiment's frame is its articular tip (apex), the unit vector of its long
axis pointing away from the joint, its length along that axis and its radius.
The geometry builder, the loading (load direction, realignment) and the growth
law (xi along the long axis) all read positions from here, so they agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.parameters import Joint
from models.tags import Body
from models.validation import ParameterError


@dataclass(frozen=True)
class Frame:
    """`apex` and `axis` have `dim` components (3D (x, z) is 2D (x, y))."""

    apex: np.ndarray
    axis: np.ndarray
    length_mm: float
    radius_mm: float
    shape: str  # "rudiment" (cylinder with hemispherical end) or "plate" (disc)

    @property
    def far_end(self) -> np.ndarray:
        return self.apex + self.length_mm * self.axis


def distal_axis(sagittal_deg: float, frontal_deg: float) -> np.ndarray:
    """Unit axis of the distal rudiment, away from the joint, in 3D.

    Rotating -z by `sagittal_deg` about +y (shaft to -x, posterior, for a
    positive angle), then by `frontal_deg` about +x."""
    t, f = math.radians(sagittal_deg), math.radians(frontal_deg)
    return np.array([-math.sin(t), math.cos(t) * math.sin(f), -math.cos(t) * math.cos(f)])


def distal_rotation(sagittal_deg: float, frontal_deg: float) -> np.ndarray:
    """The rotation that turns the aligned distal rudiment (axis -z) into the
    pose: about +y by `sagittal_deg`, then about +x by `frontal_deg`."""
    t, f = math.radians(sagittal_deg), math.radians(frontal_deg)
    about_y = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
    about_x = np.array([[1, 0, 0], [0, math.cos(f), -math.sin(f)], [0, math.sin(f), math.cos(f)]])
    return about_x @ about_y


def pose_motion(start: Joint, target: Joint) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion x -> Q x + t that takes the distal rudiment from the
    pose of `start` to that of `target`: turned about its hemisphere centre,
    which goes to where the target pose puts it. In the joint's dimension."""
    Q = (
        distal_rotation(target.sagittal_deg, target.frontal_deg)
        @ distal_rotation(start.sagittal_deg, start.frontal_deg).T
    )
    centre = {}
    for name, joint in (("start", start), ("target", target)):
        f = _frames_3d(joint)[Body.DISTAL]
        centre[name] = f.apex + f.radius_mm * f.axis
    t = centre["target"] - Q @ centre["start"]
    if start.dim == 3:
        return Q, t
    keep = [0, 2]
    return Q[np.ix_(keep, keep)], t[keep]


def _frames_3d(joint: Joint) -> dict[Body, Frame]:
    R, L, g = joint.rudiment.radius_mm, joint.rudiment.length_mm, joint.gap_mm
    z = np.array([0.0, 0.0, 1.0])
    a = distal_axis(joint.sagittal_deg, joint.frontal_deg)
    if joint.kind == "ball_and_socket":
        proximal = Frame(
            np.array([0, 0, g / 2]), z, joint.plate.thickness_mm, joint.plate.radius_mm, "plate"
        )
        # The distal axis passes through the centre of the plate's face, so a
        # load along it presses towards that centre and the contact moves
        # across the plate with the pose; the top of the distal cap, its point
        # nearest the plate, stays the gap below it.
        centre = proximal.apex + (R + g) / float(-a @ z) * a
    else:
        proximal = Frame(np.array([0, 0, g / 2]), z, L, R, "rudiment")
        # The distal rudiment turns about the proximal hemisphere centre, its
        # axis through that centre, so that a load along its axis presses its
        # cap onto the proximal rudiment in every pose. Past 90 degrees its cap
        # faces the proximal shaft, not the proximal cap: it stays the gap
        # away from that cylinder.
        reach = 2 * R + g
        rise = float(a @ z)
        distance = reach if rise <= 0 else reach / math.sqrt(1 - rise**2)
        centre = proximal.apex + R * z + distance * a
    distal = Frame(centre - R * a, a, L, R, "rudiment")
    return {Body.PROXIMAL: proximal, Body.DISTAL: distal}


def layout(joint: Joint) -> dict[Body, Frame]:
    """The frames of the two rudiments of `joint`, in its own dimension."""
    frames = _frames_3d(joint)
    if joint.dim == 3:
        return frames
    keep = [0, 2]
    return {
        b: Frame(f.apex[keep], f.axis[keep], f.length_mm, f.radius_mm, f.shape)
        for b, f in frames.items()
    }


def _reach(frame: Frame) -> tuple[float, float]:
    """Largest distance from the origin and largest |z| of a body (3D frame).

    Both bodies are convex, so the maxima are attained on the far rim or on
    the hemispherical cap."""
    a, R = frame.axis, frame.radius_mm
    e = frame.far_end
    e_perp = np.linalg.norm(e - (e @ a) * a)
    rim = math.sqrt(e @ e + R**2 + 2 * R * e_perp)
    rim_z = abs(e[2]) + R * math.sqrt(max(0.0, 1 - a[2] ** 2))
    if frame.shape == "plate":
        near = frame.apex
        near_rim = math.sqrt(near @ near + R**2)
        return max(rim, near_rim), max(rim_z, abs(near[2]))
    centre = frame.apex + R * a
    return max(rim, np.linalg.norm(centre) + R), max(rim_z, abs(centre[2]) + R)


def check_contained(joint: Joint) -> None:
    """Raise ParameterError unless the capsule holds both rudiments with at
    least one far-field element of clearance (nothing to check without a
    capsule). Called where a joint is meshed or configured, before Gmsh.

    Args:
        joint: the joint, in the pose to check.
    """
    if joint.capsule is None:
        return
    clearance = joint.mesh.size_mm * joint.mesh.far_ratio
    radius, height = 0.0, 0.0
    for frame in _frames_3d(joint).values():
        r, h = _reach(frame)
        radius, height = max(radius, r), max(height, h)
    need_d = 2 * (radius + clearance)
    if joint.capsule.diameter_mm < need_d:
        raise ParameterError(
            f"capsule.diameter_mm = {joint.capsule.diameter_mm!r} is out of range: "
            f"allowed >= {need_d:.4g} "
            "to contain the joint in this pose"
        )
    need_h = height + clearance
    if joint.capsule.truncation_mm < need_h:
        raise ParameterError(
            f"capsule.truncation_mm = {joint.capsule.truncation_mm!r} is out of range: allowed "
            f"[{need_h:.4g}, {joint.capsule.diameter_mm / 2}] to contain the joint in this pose"
        )
