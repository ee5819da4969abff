"""The body shapes of a joint: a rudiment and a plate.

Each body `Shape` holds what every step needs of it: its size, its Gmsh
geometry, which of its boundary is articular, how far it reaches
(containment) and where a head pressed onto it first touches. The joint
kinds (models/kinds.py) pick their proximal body from these; the distal body
is always a RUDIMENT. Frames are 3D, z the proximal axis, except those Gmsh
builds from: in the joint's dimension.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import gmsh
import numpy as np

from models.frame import Frame
from models.validation import ParameterError

_Z = np.array([0.0, 0.0, 1.0])


class RudimentSize(Protocol):
    """A rudiment's size (models.parameters.Rudiment)."""

    @property
    def radius_mm(self) -> float: ...
    @property
    def length_mm(self) -> float: ...


class _Plate(Protocol):
    @property
    def radius_mm(self) -> float: ...
    @property
    def thickness_mm(self) -> float: ...


class Bodies(Protocol):
    """What a shape's size reads of a joint (models.parameters.Joint)."""

    @property
    def rudiment(self) -> RudimentSize: ...
    @property
    def plate(self) -> _Plate: ...


@dataclass(frozen=True)
class Shape:
    """One body's shape, as each step that reads it needs it.

    name: `Frame.shape`.
    size: (length along the axis, radius) of the body in a joint, mm.
    geometry: adds the body on its frame (in the joint's dimension) to the
        current Gmsh model; returns its tag.
    articular: whether a boundary piece whose centre of mass lies `along` the
        axis from the apex is the articular surface (`tol`: round-off, mm).
    reach: the largest distance from the origin and largest |z| (3D frame).
    touch: where the distal rudiment (its frame), moved by s d, first
        touches the body: (s, the touch point, the normal towards the body);
        also given the gap (how far to look) and what to name in an error.
    """

    name: str
    size: Callable[[Bodies], tuple[float, float]]
    geometry: Callable[[Frame, int], int]
    articular: Callable[[Frame, float, float], bool]
    reach: Callable[[Frame], tuple[float, float]]
    touch: Callable[[Frame, Frame, np.ndarray, float, str], tuple[float, np.ndarray, np.ndarray]]


def _rudiment_geometry(frame: Frame, dim: int) -> int:
    occ = gmsh.model.occ
    R, L = frame.radius_mm, frame.length_mm
    if dim == 3:
        c = frame.apex + R * frame.axis
        shaft = occ.addCylinder(*c, *((L - R) * frame.axis), R)
        cap = occ.addSphere(*c, R)
        (out, _) = occ.fuse([(3, shaft)], [(3, cap)])
        return out[0][1]
    # Built along +y from the origin, then turned onto the frame.
    shaft = occ.addRectangle(-R, R, 0, 2 * R, L - R)
    cap = occ.addDisk(0, R, 0, R, R)
    (out, _) = occ.fuse([(2, shaft)], [(2, cap)])
    occ.rotate(out, 0, 0, 0, 0, 0, 1, math.atan2(-frame.axis[0], frame.axis[1]))
    occ.translate(out, frame.apex[0], frame.apex[1], 0)
    return out[0][1]


def _plate_geometry(frame: Frame, dim: int) -> int:
    occ = gmsh.model.occ
    Rp, t = frame.radius_mm, frame.length_mm
    if dim == 3:
        return occ.addCylinder(*frame.apex, *(t * frame.axis), Rp)
    return occ.addRectangle(frame.apex[0] - Rp, frame.apex[1], 0, 2 * Rp, t)


def _far_rim(frame: Frame) -> tuple[float, float]:
    """Reach of the flat far end's rim: both bodies are convex, so their maxima
    are attained there or on the articular end."""
    a, R = frame.axis, frame.radius_mm
    e = frame.far_end
    e_perp = np.linalg.norm(e - (e @ a) * a)
    rim = math.sqrt(e @ e + R**2 + 2 * R * e_perp)
    return rim, abs(e[2]) + R * math.sqrt(max(0.0, 1 - a[2] ** 2))


def _rudiment_reach(frame: Frame) -> tuple[float, float]:
    rim, rim_z = _far_rim(frame)
    centre = frame.apex + frame.radius_mm * frame.axis
    return max(rim, np.linalg.norm(centre) + frame.radius_mm), max(
        rim_z, abs(centre[2]) + frame.radius_mm
    )


def _plate_reach(frame: Frame) -> tuple[float, float]:
    rim, rim_z = _far_rim(frame)
    near = frame.apex
    near_rim = math.sqrt(near @ near + frame.radius_mm**2)
    return max(rim, near_rim), max(rim_z, abs(near[2]))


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


def _touch_rudiment(body: Frame, distal: Frame, d: np.ndarray, gap_mm: float, what: str):
    """Both rudiments are capsules (a segment swept by a ball of the radius):
    the cap and the shaft both count."""
    R = distal.radius_mm
    head = distal.apex + R * distal.axis
    shaft_end = head + (distal.length_mm - R) * distal.axis
    reach = body.radius_mm + R
    p_centre = body.apex + body.radius_mm * body.axis
    p_end = p_centre + (body.length_mm - body.radius_mm) * body.axis

    def clearance(s):
        return _segment_distance(head + s * d, shaft_end + s * d, p_centre, p_end)

    if clearance(0.0)[0] <= reach:
        raise ParameterError(f"{what} puts the distal rudiment into the proximal one")
    # March to the first overlap (the clearance can fall and rise again on a
    # miss), then bisect it.
    step, s = R / 50, 0.0
    while clearance(s + step)[0] > reach:
        s += step
        if s > 2 * reach + gap_mm:
            raise ParameterError(f"{what} misses the proximal rudiment")
    lo, hi = s, s + step
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if clearance(mid)[0] > reach else (lo, mid)
    _, on_distal, on_body = clearance(hi)
    normal = (on_body - on_distal) / np.linalg.norm(on_body - on_distal)
    return hi, on_distal + R * normal, normal


def _touch_plate(body: Frame, distal: Frame, d: np.ndarray, gap_mm: float, what: str):
    """The plate is a disc, touched on its face (its apex plane, normal +z)."""
    R = distal.radius_mm
    head = distal.apex + R * distal.axis
    if d[2] <= 1e-9:
        raise ParameterError(f"{what} moves the distal rudiment away from the plate")
    s = (body.apex[2] - head[2] - R) / d[2]
    point = head + s * d + R * _Z
    if np.linalg.norm(point[:2]) > body.radius_mm:
        raise ParameterError(f"{what} misses the plate: the touch point is off its face")
    return s, point, _Z


RUDIMENT = Shape(
    name="rudiment",  # a cylinder with a hemispherical articular end
    size=lambda joint: (joint.rudiment.length_mm, joint.rudiment.radius_mm),
    geometry=_rudiment_geometry,
    articular=lambda frame, along, tol: along < frame.radius_mm - tol,  # on the cap
    reach=_rudiment_reach,
    touch=_touch_rudiment,
)

PLATE = Shape(
    name="plate",  # a disc, its face at the apex the articular surface
    size=lambda joint: (joint.plate.thickness_mm, joint.plate.radius_mm),
    geometry=_plate_geometry,
    articular=lambda frame, along, tol: abs(along) < tol,
    reach=_plate_reach,
    touch=_touch_plate,
)
