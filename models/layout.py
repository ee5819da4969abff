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

from models.bodies import RUDIMENT
from models.frame import Frame  # also models.layout.Frame
from models.kinds import KINDS
from models.parameters import Joint
from models.tags import Body
from models.validation import ParameterError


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


def _frames_3d(joint: Joint) -> dict[Body, Frame]:
    kind = KINDS[joint.kind]
    R, L, g = joint.rudiment.radius_mm, joint.rudiment.length_mm, joint.gap_mm
    a = distal_axis(joint.sagittal_deg, joint.frontal_deg)
    # The proximal body's articular tip is the gap's half above the joint centre.
    proximal = Frame(np.array([0, 0, g / 2]), _Z, *kind.proximal.size(joint), kind.proximal.name)
    pivot = joint.kinematics.pivot
    if pivot == "proximal_centre":
        centre = kind.centre_about_proximal(joint, a)
    elif pivot == "distal_centre":
        sagittal, frontal = joint.kinematics.reference_deg or (
            joint.sagittal_deg,
            joint.frontal_deg,
        )
        centre = kind.centre_about_proximal(joint, distal_axis(sagittal, frontal))
    else:
        centre = kind.rolled_centre(joint, a)
    distal = Frame(centre - R * a, a, L, R, RUDIMENT.name)
    return {Body.PROXIMAL: proximal, Body.DISTAL: distal}


def load_direction(joint: Joint) -> np.ndarray:
    """The unit direction the distal rudiment is pressed in, in the joint's
    pose and dimension (`joint.kinematics.direction`)."""
    frames = _frames_3d(joint)
    rule = joint.kinematics.direction
    if rule == "distal_axis":
        d = -frames[Body.DISTAL].axis
    elif rule == "proximal_axis":
        d = frames[Body.PROXIMAL].axis
    else:
        d = KINDS[joint.kind].press_centres(joint, frames)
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
    d = load_direction(joint)
    d = d if joint.dim == 3 else np.array([d[0], 0.0, d[1]])
    what = (
        f"loading.direction = {joint.kinematics.direction!r} with loading.pivot = "
        f"{joint.kinematics.pivot!r} at sagittal {joint.sagittal_deg:g}, frontal "
        f"{joint.frontal_deg:g} deg"
    )
    s, point, normal = KINDS[joint.kind].proximal.touch(
        frames[Body.PROXIMAL], frames[Body.DISTAL], d, joint.gap_mm, what
    )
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
    shapes = KINDS[joint.kind].shapes
    for body, frame in _frames_3d(joint).items():
        r, h = shapes[body].reach(frame)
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
