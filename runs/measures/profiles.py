"""Shape profiles of an articular surface: measures that see a concavity.

A single circle fitted over a fixed half-width of the long axis (as in
runs.measures.morphometrics) averages a concavity narrower than its window
away, and moves by ~0.03 /mm when one node moves by 1 um. Here the section of
the surface is kept as one ordered polyline and measured along its arc:

- a curvature profile: a circle fitted in a short window around each of
  `samples` points of the arc, with the RMS residual of each fit;
- the midline depth: the signed distance of the midline point from the chord
  that spans `chord_width_fraction` radii across it, the sagitta R -
  sqrt(R^2 - W^2/4) of a circle, negative where the middle has sunk in. The
  three points are found along the polyline (t = 0, +-W/2) and then taken
  from the local fits there, so that nodal noise averages out of the depth.

Coordinates in the section plane are t (lateral) and h (outward: from the
body towards the joint, -Frame.axis), measured from a point of the long axis.
Signs: positive convex (bulging towards +h), negative concave; the arc is 0
at the midline (where the curve crosses t = 0) and grows towards +t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
from scipy.spatial import cKDTree

from models import Surface
from models.mesh import entity_nodes
from models.validation import number, positive, whole

MIN_FIT_POINTS = 4  # a circle has 3 parameters: one more point leaves a residual


@dataclass(frozen=True)
class ProfileParameters:
    """Widths as fractions of the rudiment radius, so one set fits every size.

    `fit_width_fraction`: width of each local circle fit along the arc, in (0, 2].
    `chord_width_fraction`: width W of the chord of the midline depth, in (0, 2].
    `samples`: points of the curvature profile, >= 5.
    """

    fit_width_fraction: float = 0.5
    chord_width_fraction: float = 1.0
    samples: int = 81

    def __post_init__(self):
        for key in ("fit_width_fraction", "chord_width_fraction"):
            number(f"profile.{key}", getattr(self, key), 0.0, 2.0, low_open=True)
        whole("profile.samples", self.samples, 5)


# -- The section: one ordered polyline, the same on any number of ranks -------------------


def _plane_cuts(corners: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Segments (k, 2, 3) where triangles (f, 3, 3) cross a plane.

    A vertex on the plane counts as above it (a symbolic perturbation), so
    every triangle is cut on 0 or 2 edges and the cuts join into a manifold
    polyline even where mesh vertices lie exactly on the plane, as they do on
    the seam of an OpenCASCADE sphere. Each cut is interpolated from the
    edge's upper vertex, with elementwise arithmetic only: a point comes out
    bit for bit the same whichever rank, and whichever triangle, computes it."""
    d = sum((corners[..., k] - point[k]) * normal[k] for k in range(3))
    up = d >= 0
    points, crossed = [], []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        i_up = up[:, i]
        xa = np.where(i_up[:, None], corners[:, i], corners[:, j])
        xb = np.where(i_up[:, None], corners[:, j], corners[:, i])
        da, db = np.where(i_up, d[:, i], d[:, j]), np.where(i_up, d[:, j], d[:, i])
        cross = up[:, i] != up[:, j]
        s = np.where(cross, da / np.where(cross, da - db, 1.0), 0.0)
        points.append(xa + s[:, None] * (xb - xa))
        crossed.append(cross)
    points, crossed = np.stack(points, axis=1), np.stack(crossed, axis=1)
    cut = crossed.sum(axis=1) == 2
    return points[cut][crossed[cut]].reshape(-1, 2, 3)


def _chain(segments: np.ndarray, lateral: np.ndarray | None, what: str) -> np.ndarray:
    """The longest polyline (n, gdim) that the segments (k, 2, gdim) form."""
    gdim = segments.shape[2]
    x = segments.reshape(-1, gdim)
    # Sorted first, so that the node numbers, and from them the start and the
    # choice among pieces, do not depend on which rank sent which segment.
    order = np.lexsort(x.T[::-1])
    sorted_x = x[order]
    tol = 1e-9 * max(float(np.ptp(x, axis=0).max()), 1e-300)
    pairs = cKDTree(sorted_x).query_pairs(tol, output_type="ndarray")
    n = len(sorted_x)
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs)), tuple(pairs.T)), shape=(n, n))
    _, cluster = scipy.sparse.csgraph.connected_components(graph, directed=False)
    # Renumber the clusters by their first (lexicographically least) point.
    first = np.full(cluster.max() + 1, n)
    np.minimum.at(first, cluster, np.arange(n))
    rank_of = np.empty_like(first)
    rank_of[np.argsort(first)] = np.arange(len(first))
    node = np.empty(n, dtype=np.int64)
    node[order] = rank_of[cluster]
    nodes = sorted_x[np.sort(first)]

    # Dropped: segments shrunk to a point, and the second cut of an edge in the
    # plane (once from the triangle on each side).
    ends = node.reshape(-1, 2)
    ends = np.unique(np.sort(ends[ends[:, 0] != ends[:, 1]], axis=1), axis=0)
    if len(ends) == 0:
        raise ValueError(f"the section of {what} has no segment of nonzero length")
    m = len(nodes)
    degree = np.bincount(ends.ravel(), minlength=m)
    if degree.max() > 2:
        raise ValueError(f"the section of {what} branches at {nodes[np.argmax(degree)]}")
    neighbours = [[] for _ in range(m)]
    for a, b in ends:
        neighbours[a].append(b)
        neighbours[b].append(a)
    adjacency = scipy.sparse.coo_matrix((np.ones(len(ends)), tuple(ends.T)), shape=(m, m))
    _, piece = scipy.sparse.csgraph.connected_components(adjacency, directed=False)

    best, best_length = None, -1.0
    for p in np.unique(piece[degree > 0]):
        members = np.flatnonzero(piece == p)
        tips = members[degree[members] == 1]
        start = tips.min() if len(tips) else members.min()  # a closed loop starts at its least node
        path, previous = [start], -1
        while True:
            following = [q for q in neighbours[path[-1]] if q != previous]
            if not following or (len(path) > 1 and following[0] == start):
                break
            previous = path[-1]
            path.append(min(following))
        if not len(tips):
            path.append(start)
        line = nodes[path]
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        if length > best_length * (1 + 1e-12):
            best, best_length = line, length
    if lateral is not None and (best[-1] - best[0]) @ lateral < 0:
        best = best[::-1]
    return np.ascontiguousarray(best)


def section_curve(
    mesh,
    facet_tags,
    surface: Surface,
    point: np.ndarray | None = None,
    normal: np.ndarray | None = None,
    lateral: np.ndarray | None = None,
) -> np.ndarray:
    """The section of a boundary surface by a plane, as one ordered polyline on every rank.

    Args:
        mesh: a dolfinx mesh of P1 simplices.
        facet_tags: its facet tags (models.tags.Surface).
        surface: the tag of the surface to cut.
        point, normal: a point of the plane and its unit normal (gdim = 3);
            in 2D the surface is its own section and both are ignored.
        lateral: if given, the polyline runs so that its end lies further along
            `lateral` than its start; otherwise it starts at its lexicographically
            least end (x, then y, then z). Either way the same on any number of ranks.

    Returns:
        Points (n, gdim) in order along the curve. If the section falls into
        several pieces (the plane cuts a wavy surface twice, say) only the
        longest is kept; a closed section repeats its first point at the end.

    Raises:
        ValueError: if the plane misses the surface (or no facet carries the tag).
    """
    tdim, gdim = mesh.topology.dim, mesh.geometry.dim
    facets = facet_tags.indices[facet_tags.values == int(surface)]
    facets = facets[facets < mesh.topology.index_map(tdim - 1).size_local]  # each facet once
    corners = mesh.geometry.x[entity_nodes(mesh, tdim - 1, facets)]
    if tdim == 2:
        segments = corners[:, :, :gdim]
    else:
        if point is None or normal is None:
            raise ValueError("a section of a 3D mesh needs the plane's point and normal")
        point, normal = np.asarray(point, dtype=float), np.asarray(normal, dtype=float)
        segments = _plane_cuts(corners, point, normal)
    segments = np.ascontiguousarray(segments).reshape(-1, 2, gdim)
    segments = np.concatenate(mesh.comm.allgather(segments))
    name = Surface(surface).name if surface in Surface._value2member_map_ else surface
    what = f"surface {name}"
    if tdim == 3:
        what += f" by the plane through {point} normal to {normal}"
    if len(segments) == 0:
        raise ValueError(f"the section of {what} is empty")
    return _chain(segments, lateral, what)


def profile_coordinates(
    curve: np.ndarray, origin: np.ndarray, outward: np.ndarray, lateral: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """In-plane coordinates of a curve.

    Args:
        curve: points (n, gdim).
        origin: a point of the long axis (gdim).
        outward: unit vector from the body towards the joint (-Frame.axis).
        lateral: unit vector in the section plane, perpendicular to `outward`.

    Returns:
        (t, h): t = (x - origin) . lateral and h = (x - origin) . outward, (n,)
        each. A convex end has its largest h at t = 0.
    """
    x = np.asarray(curve, dtype=float) - np.asarray(origin, dtype=float)
    return x @ np.asarray(lateral, dtype=float), x @ np.asarray(outward, dtype=float)


# -- Measures of a profile (t, h): pure numpy ---------------------------------------------


@dataclass(frozen=True, eq=False)
class ProfileMeasures:
    """Curvature profile and midline numbers of one section.

    Arrays have one entry per sample, evenly spaced in arc over the part of
    the curve where a whole fit window fits.
    """

    arc_mm: np.ndarray  # signed arc length from the midline, positive towards +t
    t_mm: np.ndarray  # the sample points, lateral ...
    h_mm: np.ndarray  # ... and outward
    curvature_per_mm: np.ndarray  # local circle fits: positive convex, negative concave
    residual_um: np.ndarray  # RMS distance of the fitted points from their circle
    midline_curvature_per_mm: float  # the local fit at arc 0
    midline_residual_um: float
    midline_depth_um: float  # the midline point outward of the chord: positive convex
    fit_width_mm: float  # the nominal width of the local fits
    midline_fit_width_mm: float  # the width the midline fit used: wider where the mesh is coarse
    chord_width_mm: float

    def rows(self, **leading) -> list[dict]:
        """The profile as rows for a CSV: the `leading` columns (a step, a
        body, say), then arc_mm, t_mm, h_mm, curvature_per_mm, residual_um."""
        columns = ("arc_mm", "t_mm", "h_mm", "curvature_per_mm", "residual_um")
        values = zip(*(getattr(self, c) for c in columns))
        return [dict(leading, **{c: float(v) for c, v in zip(columns, row)}) for row in values]


# Pratt's constraint B^2 + C^2 - 4AD = 1 on the circle A|p|^2 + B u + C v + D = 0
# fixes the scale so that 1/(2|A|) is the radius, and lets A go to 0 for a line.
_PRATT = np.array([[0, 0, 0, -2], [0, 1, 0, 0], [0, 0, 1, 0], [-2, 0, 0, 0]], dtype=float)


@dataclass(frozen=True)
class _Fit:
    centre: np.ndarray  # the curve point the fit is about (t, h)
    scale: float  # local coordinates are (p - centre) / scale
    coefficients: np.ndarray  # A, B, C, D, Pratt-normalised
    curvature_per_mm: float
    residual_um: float


def circle_fit(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pratt's algebraic circle fit: (A, B, C, D) and the signed distances of the points.

    A circle, not a quadratic in the local tangent frame, because a circle is
    what a spherical end is: the fit is exact for points of any arc and so
    measures 1/R without a bias that grows with the window. Pratt's form
    passes continuously through a straight line (A = 0), where a centre-radius
    fit breaks down, and needs no starting guess."""
    Z = np.column_stack([u * u + v * v, u, v, np.ones_like(u)])
    M = Z.T @ Z / len(u)
    _, vectors = np.linalg.eig(np.linalg.solve(_PRATT, M))
    vectors = np.real(vectors)
    # The wanted pair has a^T N a > 0 and the least a^T M a / a^T N a (>= 0).
    norm = np.einsum("ij,ik,kj->j", vectors, _PRATT, vectors)
    cost = np.einsum("ij,ik,kj->j", vectors, M, vectors) / np.where(norm > 0, norm, np.nan)
    best = np.nanargmin(np.where(norm > 0, cost, np.nan))
    a = vectors[:, best] / math.sqrt(norm[best])
    return a, circle_distance(a, u, v)


def circle_distance(a: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed distances of the points (u, v) from the Pratt-normalised circle
    a = (A, B, C, D) of circle_fit, positive where A|p|^2 + B u + C v + D > 0."""
    A, B, C, D = a
    F = A * (u * u + v * v) + B * u + C * v + D
    # F = delta (1 + A delta) for the signed distance delta from the circle.
    return 2 * F / (1 + np.sqrt(np.maximum(1 + 4 * A * F, 0.0)))


class _Curve:
    """A polyline in (t, h) with its arc length from the midline, running towards +t there."""

    def __init__(self, t: np.ndarray, h: np.ndarray):
        t, h = np.asarray(t, dtype=float).ravel(), np.asarray(h, dtype=float).ravel()
        if len(t) < 2 or len(t) != len(h) or not np.all(np.isfinite(t) & np.isfinite(h)):
            raise ValueError("the profile needs matching t and h of at least 2 finite points")
        p = np.column_stack([t, h])
        p = p[np.r_[True, np.any(np.diff(p, axis=0) != 0, axis=1)]]  # repeated points
        i, f = self._midline(p)
        if p[i + 1, 0] < p[i, 0]:
            p = p[::-1]
            i, f = self._midline(p)
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
        self.p, self.mid = p, i
        self.arc = s - (s[i] + f * (s[i + 1] - s[i]))

    @staticmethod
    def _midline(p: np.ndarray) -> tuple[int, float]:
        """Segment and fraction where the curve crosses t = 0; of several, the
        outermost (largest h), the one facing the joint."""
        t0, t1 = p[:-1, 0], p[1:, 0]
        spans = (np.minimum(t0, t1) <= 0) & (np.maximum(t0, t1) >= 0) & (t0 != t1)
        crossing = np.flatnonzero(spans)
        if len(crossing) == 0:
            raise ValueError("the profile does not cross the midline t = 0")
        f = -t0[crossing] / (t1[crossing] - t0[crossing])
        h = p[crossing, 1] + f * (p[crossing + 1, 1] - p[crossing, 1])
        k = np.argmax(h)
        return int(crossing[k]), float(f[k])

    def at(self, arc: float) -> np.ndarray:
        return np.array([np.interp(arc, self.arc, x) for x in self.p.T])

    def arc_where_t(self, target: float) -> float | None:
        """Arc of the first point, walking away from the midline, where t reaches `target`."""
        side = 1 if target > 0 else -1
        i = self.mid + 1 if side > 0 else self.mid
        idx = np.arange(i, len(self.p)) if side > 0 else np.arange(i, -1, -1)
        arcs = np.r_[0.0, self.arc[idx]]
        t = np.r_[0.0, self.p[idx, 0]]
        beyond = np.flatnonzero(side * t >= side * target)
        if len(beyond) == 0:
            return None
        j = beyond[0]
        f = (target - t[j - 1]) / (t[j] - t[j - 1])
        return float(arcs[j - 1] + f * (arcs[j] - arcs[j - 1]))

    def fit(self, arc: float, half_width: float) -> _Fit:
        """A circle through the curve's points within `half_width` of arc (the
        window cut short at an end of the curve). Where the window holds fewer
        than MIN_FIT_POINTS nodes (a mesh coarser than a third of the window),
        it widens to the nearest MIN_FIT_POINTS: the fit's `scale` says how wide
        it was, so a widened, mesh-dependent fit shows in the results."""
        distance_along = np.abs(self.arc - arc)
        if len(distance_along) < MIN_FIT_POINTS:
            raise ValueError(
                f"only {len(distance_along)} curve points, {MIN_FIT_POINTS} needed for a fit: "
                "refine the mesh"
            )
        half_width = max(half_width, float(np.sort(distance_along)[MIN_FIT_POINTS - 1]))
        near = distance_along <= half_width * (1 + 1e-9)
        centre = self.at(arc)
        a, distance = circle_fit(*((self.p[near] - centre) / half_width).T)
        # Convex when the centre of the circle lies on the inner side, against
        # the normal (-tau_h, tau_t) that points to +h where the curve runs to +t.
        ahead, behind = min(arc + half_width, self.arc[-1]), max(arc - half_width, self.arc[0])
        tangent = self.at(ahead) - self.at(behind)
        normal = np.array([-tangent[1], tangent[0]])
        A, B, C, _ = a
        side = np.sign(B * normal[0] + C * normal[1])  # grad F at the centre point
        return _Fit(
            centre,
            half_width,
            a,
            float(2 * A * side / half_width),
            float(1e3 * half_width * np.sqrt(np.mean(distance**2))),
        )


def _fitted_point(fit: _Fit) -> np.ndarray:
    """The fitted circle's point at the fit centre's t, the root nearest the curve; where
    that vertical misses the circle, the circle's point nearest the curve."""
    A, B, C, D = fit.coefficients
    root = C * C - 4 * A * D
    denominator = C + math.copysign(math.sqrt(max(root, 0.0)), C)  # no cancellation
    if root >= 0 and denominator != 0:
        return fit.centre + fit.scale * np.array([0.0, -2 * D / denominator])
    grad = math.hypot(B, C)  # = sqrt(1 + 4AD) after Pratt's normalisation
    delta = 2 * D / (1 + grad)
    return fit.centre - fit.scale * delta * np.array([B, C]) / grad


def measure_profile(
    t: np.ndarray, h: np.ndarray, radius_mm: float, params: ProfileParameters = ProfileParameters()
) -> ProfileMeasures:
    """Curvature profile and midline depth of a section profile.

    Args:
        t, h: lateral and outward coordinates (n,) of an ordered polyline
            (profile_coordinates), in either direction.
        radius_mm: the rudiment radius, the unit of the widths in `params`.
        params: the widths and the number of samples.

    Returns:
        The measures, samples in order of increasing arc.

    Raises:
        ValueError: if the curve does not cross t = 0, is shorter than a fit
            window on either side of the midline, does not span the chord,
            or the curve has fewer than 4 points.
    """
    positive("radius_mm", radius_mm)
    curve = _Curve(t, h)
    b = params.fit_width_fraction * radius_mm / 2
    lo, hi = curve.arc[0] + b, curve.arc[-1] - b
    if not lo <= 0 <= hi:
        raise ValueError(
            f"the curve reaches arc [{curve.arc[0]:.4g}, {curve.arc[-1]:.4g}] mm about its "
            f"midline, less than the half fit window {b:.4g} mm on a side: narrow "
            "profile.fit_width_fraction"
        )
    arcs = np.linspace(lo, hi, params.samples)
    fits = [curve.fit(a, b) for a in arcs]
    midline = curve.fit(0.0, b)

    # The depth from fitted points rather than from the nodes: a node moved by
    # noise moves a fit only by its share of the window.
    W = params.chord_width_fraction * radius_mm
    ends = [curve.arc_where_t(side * W / 2) for side in (-1, 1)]
    if None in ends:
        raise ValueError(
            f"the curve spans t = [{curve.p[:, 0].min():.4g}, {curve.p[:, 0].max():.4g}] mm, "
            f"not the chord [-{W / 2:.4g}, {W / 2:.4g}] mm: narrow profile.chord_width_fraction"
        )
    left, right = (_fitted_point(curve.fit(a, b)) for a in ends)
    middle = _fitted_point(midline)
    chord = (right - left) / np.linalg.norm(right - left)
    depth = (middle - left) @ np.array([-chord[1], chord[0]])

    return ProfileMeasures(
        arc_mm=arcs,
        t_mm=np.array([f.centre[0] for f in fits]),
        h_mm=np.array([f.centre[1] for f in fits]),
        curvature_per_mm=np.array([f.curvature_per_mm for f in fits]),
        residual_um=np.array([f.residual_um for f in fits]),
        midline_curvature_per_mm=midline.curvature_per_mm,
        midline_residual_um=midline.residual_um,
        midline_depth_um=float(1e3 * depth),
        fit_width_mm=2 * b,
        midline_fit_width_mm=2 * midline.scale,
        chord_width_mm=W,
    )


# -- Glue: the profile of a surface of a mesh ---------------------------------------------


def section_frame(
    axis: np.ndarray, plane: str = "sagittal"
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(outward, lateral, plane normal) of a section through a rudiment's long axis.

    Args:
        axis: the Frame axis (away from the joint), 2 or 3 components.
        plane: "sagittal" (3D: the plane of the axis and the x-z directions,
            y = const for an axis in the x-z plane) or "frontal" (3D: the plane
            of the axis and e_y); 2D has only "sagittal".

    Returns:
        Unit vectors. Sagittal lateral = outward x e_y made unit: +x (anterior)
        for the proximal rudiment (outward -z); in 2D the same, outward turned
        by +90 degrees. Frontal lateral = e_y made perpendicular to the axis.
        The normal is None in 2D.
    """
    axis = np.asarray(axis, dtype=float)
    outward = -axis / np.linalg.norm(axis)
    if plane not in ("sagittal", "frontal") or (len(axis) == 2 and plane != "sagittal"):
        allowed = "'sagittal'" if len(axis) == 2 else "'sagittal' or 'frontal'"
        raise ValueError(f"plane = {plane!r} is out of range: allowed {allowed}")
    if len(axis) == 2:
        return outward, np.array([-outward[1], outward[0]]), None
    across = np.array([0.0, 1.0, 0.0]) - outward[1] * outward  # e_y, perpendicular to the axis
    if np.linalg.norm(across) < 1e-9:
        raise ValueError("the axis lies along e_y: no sagittal or frontal plane through it")
    across /= np.linalg.norm(across)
    forward = np.cross(outward, across)
    return (outward, forward, across) if plane == "sagittal" else (outward, across, forward)


def surface_profile(
    mesh,
    facet_tags,
    surface: Surface,
    origin: np.ndarray,
    axis: np.ndarray,
    radius_mm: float,
    params: ProfileParameters = ProfileParameters(),
    plane: str = "sagittal",
) -> ProfileMeasures:
    """The measures of a surface's section through a rudiment's long axis (collective).

    Args:
        mesh, facet_tags: the joint's mesh and its facet tags.
        surface: the surface, e.g. models.tags.ARTICULAR[body].
        origin: a point of the long axis (gdim), e.g. runs.measures.morphometrics.far_end_centre.
        axis: the Frame axis, away from the joint (gdim).
        radius_mm: the rudiment radius.
        params: widths and samples.
        plane: "sagittal" or (3D) "frontal", see section_frame.

    Returns:
        The same ProfileMeasures on every rank, whatever their number.
    """
    outward, lateral, normal = section_frame(axis, plane)
    origin = np.asarray(origin, dtype=float)
    if normal is None:
        curve = section_curve(mesh, facet_tags, surface, lateral=lateral)
    else:
        curve = section_curve(mesh, facet_tags, surface, origin, normal, lateral=lateral)
    t, h = profile_coordinates(curve, origin, outward, lateral)
    return measure_profile(t, h, radius_mm, params)
