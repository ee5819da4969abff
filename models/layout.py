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
    which goes to where the target pose puts it (by `target.kinematics.pivot`).
    In the joint's dimension."""
    Q = (
        distal_rotation(target.sagittal_deg, target.frontal_deg)
        @ distal_rotation(start.sagittal_deg, start.frontal_deg).T
    )
    t = head_centre(target) - Q @ head_centre(start)
    if start.dim == 3:
        return Q, t
    keep = [0, 2]
    return Q[np.ix_(keep, keep)], t[keep]


def head_centre(joint: Joint) -> np.ndarray:
    """The distal hemisphere centre in the joint's pose, 3D."""
    f = _frames_3d(joint)[Body.DISTAL]
    return f.apex + f.radius_mm * f.axis


_Z = np.array([0.0, 0.0, 1.0])


def _centre_about_proximal(joint: Joint, a: np.ndarray) -> np.ndarray:
    """The distal head centre with the distal axis `a` through the proximal
    joint centre, the head the gap away from the proximal body."""
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    if joint.kind == "ball_and_socket":
        # The distal axis passes through the centre of the plate's face; the
        # top of the distal cap, its point nearest the plate, stays the gap below it.
        return np.array([0, 0, g / 2]) + (R + g) / float(-a @ _Z) * a
    # Past 90 degrees the cap faces the proximal shaft, not the proximal cap: it
    # stays the gap away from that cylinder.
    reach = 2 * R + g
    rise = float(a @ _Z)
    distance = reach if rise <= 0 else reach / math.sqrt(1 - rise**2)
    return np.array([0, 0, g / 2 + R]) + distance * a


def _rolled_centre(joint: Joint, a: np.ndarray) -> np.ndarray:
    """The distal head centre of a head that has rolled, without slip, from the
    aligned pose to the axis `a`."""
    R, g = joint.rudiment.radius_mm, joint.gap_mm
    if joint.kind == "ball_and_socket":
        # On the flat plate the head rolls the arc R phi along the shaft's lean.
        lean = a - (a @ _Z) * _Z
        phi = math.acos(min(1.0, float(-a @ _Z)))
        side = lean / np.linalg.norm(lean) if np.linalg.norm(lean) > 1e-12 else lean
        return np.array([0, 0, g / 2 - R - g]) + R * phi * side
    # Two equal heads rolling on each other: the line of centres bisects the
    # axes (-z of the proximal, a of the distal, both away from the joint).
    n = (a - _Z) / np.linalg.norm(a - _Z)
    return np.array([0, 0, g / 2 + R]) + (2 * R + g) * n


def _frames_3d(joint: Joint) -> dict[Body, Frame]:
    R, L, g = joint.rudiment.radius_mm, joint.rudiment.length_mm, joint.gap_mm
    a = distal_axis(joint.sagittal_deg, joint.frontal_deg)
    if joint.kind == "ball_and_socket":
        proximal = Frame(
            np.array([0, 0, g / 2]), _Z, joint.plate.thickness_mm, joint.plate.radius_mm, "plate"
        )
    else:
        proximal = Frame(np.array([0, 0, g / 2]), _Z, L, R, "rudiment")
    pivot = joint.kinematics.pivot
    if pivot == "proximal_centre":
        centre = _centre_about_proximal(joint, a)
    elif pivot == "distal_centre":
        sagittal, frontal = joint.kinematics.reference_deg or (
            joint.sagittal_deg,
            joint.frontal_deg,
        )
        centre = _centre_about_proximal(joint, distal_axis(sagittal, frontal))
    else:
        centre = _rolled_centre(joint, a)
    distal = Frame(centre - R * a, a, L, R, "rudiment")
    return {Body.PROXIMAL: proximal, Body.DISTAL: distal}


def load_direction(joint: Joint) -> np.ndarray:
    """The unit direction the distal rudiment is pressed in, in the joint's
    pose and dimension (`joint.kinematics.direction`)."""
    frames = _frames_3d(joint)
    rule = joint.kinematics.direction
    if rule == "distal_axis":
        d = -frames[Body.DISTAL].axis
    elif rule == "proximal_axis" or joint.kind == "ball_and_socket":
        # Towards the proximal element along its axis; for the plate that is
        # also its normal, the "centres" press of a head on a flat face.
        d = frames[Body.PROXIMAL].axis
    else:
        proximal_centre = frames[Body.PROXIMAL].apex + joint.rudiment.radius_mm * _Z
        d = proximal_centre - head_centre(joint)
        d = d / np.linalg.norm(d)
    return d if joint.dim == 3 else d[[0, 2]]


@dataclass(frozen=True)
class Touch:
    """Where the distal rudiment, moved rigidly along its load direction, first
    touches the proximal body (the bodies as the geometry builds them, before
    meshing); vectors in the joint's dimension."""

    distance_mm: float  # how far it moved
    point: np.ndarray  # the touch point
    normal: np.ndarray  # the contact normal there, from the distal body towards the proximal
    load_angle_deg: float  # between the load direction and the normal


def _segment_distance(p0, p1, q0, q1) -> tuple[float, np.ndarray, np.ndarray]:
    """Distance between segments [p0, p1] and [q0, q1], and the closest points."""
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, b, c, d, e = u @ u, u @ v, v @ v, u @ w, v @ w
    denominator = a * c - b * b
    s = np.clip((b * e - c * d) / denominator, 0.0, 1.0) if denominator > 1e-14 * a * c else 0.0
    t = np.clip((b * s + e) / c, 0.0, 1.0)
    s = np.clip((b * t - d) / a, 0.0, 1.0)
    p, q = p0 + s * u, q0 + t * v
    return float(np.linalg.norm(p - q)), p, q


def first_touch(joint: Joint) -> Touch:
    """The first touch of the distal rudiment pressed along load_direction(joint).

    The rudiments are capsules (a segment swept by a ball of the radius): the
    cap and the shaft both count; the plate is a disc, touched on its face.

    Raises:
        ParameterError: naming loading.direction (or loading.pivot) when the
            bodies overlap in the pose, or when the motion misses the proximal
            body or slides along it (the normal part of the motion is nil):
            no contact could carry the load.
    """
    frames = _frames_3d(joint)
    R = joint.rudiment.radius_mm
    d = load_direction(joint)
    d = d if joint.dim == 3 else np.array([d[0], 0.0, d[1]])
    head = head_centre(joint)
    shaft_end = head + (joint.rudiment.length_mm - R) * frames[Body.DISTAL].axis
    what = (
        f"loading.direction = {joint.kinematics.direction!r} with loading.pivot = "
        f"{joint.kinematics.pivot!r} at sagittal {joint.sagittal_deg:g}, frontal "
        f"{joint.frontal_deg:g} deg"
    )
    proximal = frames[Body.PROXIMAL]
    if proximal.shape == "plate":
        if d[2] <= 1e-9:
            raise ParameterError(f"{what} moves the distal rudiment away from the plate")
        s = (proximal.apex[2] - head[2] - R) / d[2]
        point = head + s * d + R * _Z
        normal = _Z
        if np.linalg.norm(point[:2]) > proximal.radius_mm:
            raise ParameterError(f"{what} misses the plate: the touch point is off its face")
    else:
        p_centre = proximal.apex + R * _Z
        p_end = p_centre + (proximal.length_mm - R) * _Z

        def clearance(s):
            return _segment_distance(head + s * d, shaft_end + s * d, p_centre, p_end)

        if clearance(0.0)[0] <= 2 * R:
            raise ParameterError(f"{what} puts the distal rudiment into the proximal one")
        # March to the first overlap (the clearance can fall and rise again on a
        # miss), then bisect it.
        step, s = R / 50, 0.0
        while clearance(s + step)[0] > 2 * R:
            s += step
            if s > 4 * R + joint.gap_mm:
                raise ParameterError(f"{what} misses the proximal rudiment")
        lo, hi = s, s + step
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if clearance(mid)[0] > 2 * R else (lo, mid)
        _, on_distal, on_proximal = clearance(hi)
        normal = (on_proximal - on_distal) / np.linalg.norm(on_proximal - on_distal)
        point, s = on_distal + R * normal, hi
    angle = math.degrees(math.acos(np.clip(d @ normal, -1.0, 1.0)))
    if angle > 89.0:
        raise ParameterError(
            f"{what} slides the distal rudiment along the proximal body ({angle:.1f} deg from "
            "the contact normal): it cannot press them together"
        )
    keep = slice(None) if joint.dim == 3 else [0, 2]
    return Touch(float(s), point[keep], normal[keep], angle)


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
