"""The shape measures of a hip: the femoral head's sphericity, the acetabulum's
coverage of the head, and the acetabular depth with its asymmetry.

The prenatal hip (Giorgi et al., J. Biomech. 2015) is read by these three: early
in development the acetabulum is deep and almost encloses the femoral head; by
birth it is shallower and the head less spherical, so that coverage falls. Each
measure takes surface triangulations, vertex coordinates (facets, 3, 3) as
models.rigid.surface_vertices gathers them on every rank, and is the same on
every rank.

- Sphericity: the area-weighted RMS distance of the head's articular surface
  from its best-fit sphere, over that sphere's radius (0 for a sphere; about
  0.30 e for a spheroid of small eccentricity e, whose radius goes as
  R (1 + e cos^2 theta)).
- Coverage: the fraction of the head's articular area that the acetabulum
  covers, seen from the head's centre: a head facet is covered where the ray
  from the centre through it meets the acetabulum ((1 - cos theta_c) / 2 of a
  sphere for a spherical cup reaching theta_c from its pole).
- Depth: how far the cup's deepest point lies beyond its rim, along its pole
  (the direction from its centre to its deepest point at the start), over its
  radius (1 - cos theta_c for a spherical cup; 1 for a hemisphere, more for a
  cup deeper than one); the asymmetry: the mean polar angle of the rim on the
  `side` half minus the other half, in degrees (0 for a cup symmetric about
  the plane normal to `side`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

GAUSS_NEWTON_STEPS = 20  # the geometric fit from the algebraic one; 3-5 suffice on a shape


@dataclass(frozen=True)
class SphereFit:
    """A sphere fitted to points: its centre [mm], radius [mm] and the weighted RMS
    distance of the points from it [mm]."""

    centre: np.ndarray
    radius_mm: float
    rms_mm: float


def _areas_and_centroids(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(triangles, dtype=float)
    cross = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    return 0.5 * np.linalg.norm(cross, axis=1), t.mean(axis=1)


def _vertices(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct vertices of a triangulation given by coordinates, and each
    facet's corners as their indices (facets, 3): equal to round-off is the same."""
    points = np.asarray(triangles, dtype=float).reshape(-1, 3)
    scale = max(float(np.ptp(points, axis=0).max()), 1e-300)
    keys = np.round(points / (1e-9 * scale)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return points[first], inverse.reshape(-1, 3)


def _vertex_weights(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct vertices of a triangulation and a third of the area of the facets
    about each: points that lie on the surface, not inside it as facet centroids of a
    curved surface do."""
    areas, _ = _areas_and_centroids(triangles)
    points, ids = _vertices(triangles)
    weights = np.bincount(ids.ravel(), weights=np.repeat(areas / 3, 3), minlength=len(points))
    return points, weights


def sphere_fit(points: np.ndarray, weights: np.ndarray | None = None) -> SphereFit:
    """The sphere that fits `points` (n, 3) best in the weighted least-squares sense
    of their distances: the algebraic fit |p|^2 + D . p + E = 0 as the start, then
    Gauss-Newton on the distances (the algebraic fit alone is biased on a part of a
    sphere).

    Raises:
        ValueError: with fewer than 4 points, or points on one plane.
    """
    p = np.asarray(points, dtype=float)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=float)
    if len(p) < 4:
        raise ValueError(f"a sphere needs at least 4 points, got {len(p)}")
    origin = np.average(p, axis=0, weights=w)
    q = p - origin
    sw = np.sqrt(w)
    Z = np.column_stack([q, np.ones(len(q))]) * sw[:, None]
    rhs = -(q * q).sum(axis=1) * sw
    D, _, rank, _ = np.linalg.lstsq(Z, rhs, rcond=None)
    if rank < 4:
        raise ValueError("the points lie on one plane or line: no sphere fits them")
    c = -D[:3] / 2
    R = float(np.sqrt(max(c @ c - D[3], 0.0)))
    for _ in range(GAUSS_NEWTON_STEPS):
        r = np.linalg.norm(q - c, axis=1)
        residual = r - R
        J = np.column_stack([-(q - c) / r[:, None], -np.ones(len(q))])
        step = np.linalg.lstsq(J * sw[:, None], -residual * sw, rcond=None)[0]
        c, R = c + step[:3], R + step[3]
        if np.linalg.norm(step) < 1e-14 * R:
            break
    distance = np.linalg.norm(q - c, axis=1) - R
    rms = float(np.sqrt(np.average(distance**2, weights=w)))
    return SphereFit(origin + c, float(R), rms)


def sphericity(head: np.ndarray) -> tuple[float, SphereFit]:
    """The head's articular surface (facets, 3, 3): its RMS distance from its best-fit
    sphere over that sphere's radius, and the fit."""
    points, weights = _vertex_weights(head)
    fit = sphere_fit(points, weights)
    return fit.rms_mm / fit.radius_mm, fit


def coverage(head: np.ndarray, acetabulum: np.ndarray, centre: np.ndarray) -> float:
    """The fraction of the head's area (facets, 3, 3) whose direction from `centre`
    (the head's, say its sphere_fit centre) falls within a facet of the acetabulum
    (facets, 3, 3) as seen from there: the rays from the centre through the head
    that meet the acetabulum."""
    areas, centroids = _areas_and_centroids(head)
    u = centroids - centre
    u /= np.linalg.norm(u, axis=1)[:, None]
    cup = np.asarray(acetabulum, dtype=float) - centre
    corners = cup / np.linalg.norm(cup, axis=2)[:, :, None]
    mid = corners.mean(axis=1)
    mid /= np.linalg.norm(mid, axis=1)[:, None]
    reach = float(np.linalg.norm(corners - mid[:, None], axis=2).max()) * (1 + 1e-9)
    candidates = cKDTree(mid).query_ball_point(u, reach)
    lengths = np.array([len(c) for c in candidates])
    covered = np.zeros(len(u), dtype=bool)
    if lengths.sum():
        pi = np.repeat(np.arange(len(u)), lengths)
        fi = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates])
        # u in the cone of the facet's corners: its coefficients in them all >= 0.
        M = np.transpose(cup[fi], (0, 2, 1))
        ok = np.abs(np.linalg.det(M)) > 1e-300
        s = np.linalg.solve(M[ok], u[pi[ok]][..., None])[..., 0]
        inside = (s >= -1e-12).all(axis=1)
        covered[pi[ok][inside]] = True
    return float(areas[covered].sum() / areas.sum())


def _rim(triangles: np.ndarray) -> np.ndarray:
    """The points of a triangulated surface's boundary: the ends of the edges that
    belong to one facet only."""
    points, ids = _vertices(triangles)
    edges = np.sort(np.concatenate([ids[:, [0, 1]], ids[:, [1, 2]], ids[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    return points[np.unique(unique[counts == 1])]


@dataclass(frozen=True)
class CupDepth:
    """depth_over_radius: how far the deepest point lies beyond the rim along the
    pole, over the fitted radius. asymmetry_deg: the rim's mean polar angle on the
    side half less on the other. fit: the sphere fitted to the cup."""

    depth_over_radius: float
    asymmetry_deg: float
    fit: SphereFit


def acetabular_depth(acetabulum: np.ndarray, pole: np.ndarray, side: np.ndarray) -> CupDepth:
    """The depth and asymmetry of a cup (facets, 3, 3) (module docstring).

    Args:
        acetabulum: the cup's articular surface, an open triangulation.
        pole: the direction from the cup's centre to its deepest point.
        side: a direction across the pole; the halves of the rim are the sides of
            the plane through the pole normal to it.

    Returns:
        The cup's depth, asymmetry and sphere.
    """
    points, weights = _vertex_weights(acetabulum)
    fit = sphere_fit(points, weights)
    a = np.asarray(pole, dtype=float) / np.linalg.norm(pole)
    s = np.asarray(side, dtype=float) - (np.asarray(side, dtype=float) @ a) * a
    s /= np.linalg.norm(s)
    rim = _rim(acetabulum) - fit.centre
    deepest = float(((points - fit.centre) @ a).max())
    depth = (deepest - float((rim @ a).mean())) / fit.radius_mm
    polar = np.degrees(np.arccos(np.clip(rim @ a / np.linalg.norm(rim, axis=1), -1.0, 1.0)))
    across = rim @ s
    asymmetry = float(polar[across > 0].mean() - polar[across < 0].mean())
    return CupDepth(depth, asymmetry, fit)
