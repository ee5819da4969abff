"""The tallest feature of a section profile: a peg, a ridge or a pit, against the
circle of the rest of the profile.

A growth law read at single nodes can grow features as wide as a mesh cell (the
nodal sigma_h, docs/model.md); whether a feature's width follows the mesh or
has a length of its own is what tells a numerical feature from a shape. On an
ordered section curve (t lateral, h outward, as runs/measures/profiles.py
gives it) the measure is:

1. a circle fitted to the curve (Pratt's, runs.measures.profiles.circle_fit);
   each point's height is its signed distance from it, positive outward (+h);
2. the feature's top is the point of largest |height|; its edges are where the
   height, followed from the top along the curve, falls to half the top's
   (interpolated between points); the width at half height is measured along
   the circle, between the edges' feet (a bump's own slopes would lengthen an
   arc along the curve);
3. the circle is fitted again without the feature (the points within one
   width of the top), which would otherwise pull the circle towards itself,
   and steps 1-2 repeat until the excluded points no longer change.

A feature whose half height is not reached before an end of the curve is
`bounded = False`: its width is a lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runs.measures.profiles import MIN_FIT_POINTS, circle_distance, circle_fit

MAX_REFITS = 10  # the excluded points settle in 2-3 refits on a clean feature


@dataclass(frozen=True)
class Feature:
    """The tallest feature of a profile.

    height_um: its top's signed distance from the circle of the rest, outward (+h)
        positive: a peg or ridge > 0, a pit < 0.
    width_mm: its width where it stands at half its height, along the circle.
    arc_mm: where its top's foot lies along the circle, from the first point's.
    t_mm, h_mm: its top.
    bounded: whether both edges lie on the curve.
    """

    height_um: float
    width_mm: float
    arc_mm: float
    t_mm: float
    h_mm: float
    bounded: bool


def _heights(p: np.ndarray, fitted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of the points p from the circle through p[fitted], +h outward,
    and the arc length along that circle of their feet (the points moved by their
    distance along the circle's normal), from the first point's."""
    centre = p[fitted].mean(axis=0)
    scale = float(np.max(np.linalg.norm(p[fitted] - centre, axis=1)))
    q = (p - centre) / scale
    a, _ = circle_fit(*q[fitted].T)
    A, B, C, _ = a
    distance = circle_distance(a, *q.T)
    gradient = np.column_stack([2 * A * q[:, 0] + B, 2 * A * q[:, 1] + C])
    normal = gradient / np.linalg.norm(gradient, axis=1)[:, None]
    feet = q - distance[:, None] * normal
    base = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(feet, axis=0), axis=1))]
    # An eigenvector's sign is free: outward is where F grows along +h at the curve.
    outward = np.sign(np.median(gradient[:, 1]))
    return scale * outward * distance, scale * base


def _edge(s: np.ndarray, d: np.ndarray, top: int, step: int) -> tuple[float, bool]:
    """The arc where |d| falls to half of |d[top]|, walking from top by step (+-1)."""
    half = 0.5 * abs(d[top])
    i = top
    while 0 <= i + step < len(d) and np.sign(d[i + step]) == np.sign(d[top]):
        j = i + step
        if abs(d[j]) <= half:
            w = (abs(d[i]) - half) / (abs(d[i]) - abs(d[j]))
            return float(s[i] + w * (s[j] - s[i])), True
        i = j
    return float(s[i]), False


def tallest_feature(t: np.ndarray, h: np.ndarray) -> Feature:
    """The tallest feature of the ordered curve (t, h) (module docstring).

    Args:
        t, h: lateral and outward coordinates (n,) of an ordered polyline, mm.

    Returns:
        The feature.

    Raises:
        ValueError: if the curve has fewer than MIN_FIT_POINTS + 1 points, or the
            feature leaves fewer than MIN_FIT_POINTS outside it to fit the circle.
    """
    p = np.column_stack([np.asarray(t, dtype=float).ravel(), np.asarray(h, dtype=float).ravel()])
    if len(p) <= MIN_FIT_POINTS or not np.all(np.isfinite(p)):
        raise ValueError(
            f"a feature needs a curve of more than {MIN_FIT_POINTS} finite points, got {len(p)}"
        )
    fitted = np.ones(len(p), dtype=bool)
    for _ in range(MAX_REFITS):
        d, s = _heights(p, fitted)
        top = int(np.argmax(np.abs(d)))
        (left, left_in), (right, right_in) = _edge(s, d, top, -1), _edge(s, d, top, 1)
        width = right - left
        outside = np.abs(s - s[top]) > width
        if np.count_nonzero(outside) < MIN_FIT_POINTS:
            raise ValueError(
                f"the feature at t = {p[top, 0]:.4g} mm, {width:.4g} mm wide, leaves fewer "
                f"than {MIN_FIT_POINTS} points of the curve to fit the circle of the rest"
            )
        if np.array_equal(outside, fitted):
            break
        fitted = outside
    return Feature(
        height_um=float(1e3 * d[top]),
        width_mm=float(width),
        arc_mm=float(s[top]),
        t_mm=float(p[top, 0]),
        h_mm=float(p[top, 1]),
        bounded=left_in and right_in,
    )
