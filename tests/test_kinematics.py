"""The kinematics of each reading of the paper's loading (docs/model.md section 2).

For every pose of the 2D hinge and ball and socket, every `loading.pivot` and
every `loading.direction`: the joint is meshed in its start pose, moved to the
pose and pressed along its load direction to first touch, as a run does. The
test then checks against geometry it computes itself, from the definitions:

- the pivot: the distal head centre in the pose, and what the option says of
  it (the axis through the proximal centre; the centre where the start pose
  put it; the line of centres bisecting the axes);
- where the contact lands on each body: the angle from each head's apex (on the
  plate, the distance from its centre), from the closest nodes of the pressed
  mesh, against a brute-force ray cast between the outlines;
- the angle between the load and the contact normal (models.layout.first_touch).

A pose in which the direction cannot press the bodies together is refused
(ParameterError) where the brute force finds no touch.
"""

import functools
import itertools
import math

import numpy as np
import pytest
from mpi4py import MPI

import models
from models.layout import first_touch, layout, load_direction, pose_motion
from models.parameters import DIRECTIONS, PIVOTS
from models.rigid import body_nodes, move, ray_hits, surface_vertices
from models.tags import PROXIMAL_CONTACT, Body, Surface
from solvers.loading import bring_into_contact

SIZE_MM = 0.02  # the articular mesh: contact angles to about SIZE_MM / R (2 degrees)
ANGLE_TOL_DEG = 3.0
POSES = {"hinge": (45.0, (45.0, 90.0, 120.0)), "ball_and_socket": (0.0, (0.0, 40.0, -40.0))}
R, G, L = models.Rudiment().radius_mm, models.Joint().gap_mm, models.Rudiment().length_mm


def joint(kind, angle, pivot, direction):
    start = POSES[kind][0]
    return models.Joint(
        kind=kind,
        dim=2,
        sagittal_deg=angle,
        capsule=None,
        mesh=models.MeshSize(size_mm=SIZE_MM, contact_facets=0, far_ratio=1.0),
        kinematics=models.Kinematics(pivot, direction, (start, 0.0)),
    )


# -- The geometry from the definitions ----------------------------------------------------


def axis(angle):
    t = math.radians(angle)
    return np.array([-math.sin(t), -math.cos(t)])


def proximal_centre(kind):
    return np.array([0.0, G / 2 + (R if kind == "hinge" else 0.0)])


def centre_about_proximal(kind, angle):
    a = axis(angle)
    if kind == "ball_and_socket":
        return proximal_centre(kind) + (R + G) / -a[1] * a
    reach = 2 * R + G
    return proximal_centre(kind) + (reach if a[1] <= 0 else reach / math.sqrt(1 - a[1] ** 2)) * a


def head_centre(kind, angle, pivot):
    """The distal head centre by the option's definition (docs/model.md)."""
    if pivot == "proximal_centre":
        return centre_about_proximal(kind, angle)
    if pivot == "distal_centre":
        return centre_about_proximal(kind, POSES[kind][0])
    if kind == "ball_and_socket":  # rolled on the plate without slip
        return np.array([-R * math.radians(angle), G / 2 - R - G])
    half = math.radians(angle) / 2
    return proximal_centre(kind) + (2 * R + G) * np.array([-math.sin(half), -math.cos(half)])


def direction(kind, angle, pivot, rule):
    if rule == "distal_axis":
        return -axis(angle)
    if rule == "proximal_axis" or kind == "ball_and_socket":
        return np.array([0.0, 1.0])
    d = proximal_centre(kind) - head_centre(kind, angle, pivot)
    return d / np.linalg.norm(d)


def outline(centre, a, n=1500):
    """Points of a rudiment's outline near the joint: the cap facing -a and the shaft sides."""
    perp = np.array([-a[1], a[0]])
    phi = np.linspace(-math.pi / 2, math.pi / 2, n)
    cap = centre - R * (np.outer(np.cos(phi), a) + np.outer(np.sin(phi), perp))
    s = np.linspace(0.0, L - R, n)[:, None]
    return np.vstack([cap, centre + R * perp + s * a, centre - R * perp + s * a])


def segments(points):
    return points[:-1], points[1:]


def proximal_outline(kind, n=1500):
    if kind == "ball_and_socket":
        x = np.linspace(-models.Plate().radius_mm, models.Plate().radius_mm, n)
        return [np.column_stack([x, np.full(n, G / 2)])]
    c = proximal_centre(kind)
    phi = np.linspace(math.pi, 2 * math.pi, n)
    cap = c + R * np.column_stack([np.cos(phi), np.sin(phi)])
    up = np.linspace(0.0, L - R, n)[:, None] * np.array([0.0, 1.0])
    return [cap, c + [R, 0.0] + up, c + [-R, 0.0] + up]


def ray_cast(points, d, polylines):
    """Smallest s >= 0 with points + s d on a polyline: (s, the point, the hit) or None."""
    best = (np.inf, None)
    for line in polylines:
        a, b = segments(line)
        e = b - a  # segment k: a_k + u e_k, u in [0, 1]; ray p + s d
        det = e[:, 0] * -d[1] - e[:, 1] * -d[0]
        ok = np.abs(det) > 1e-14
        rel = points[:, None, :] - a[None, :, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = (rel[..., 0] * -d[1] - rel[..., 1] * -d[0]) / det
            s = (e[:, 0] * rel[..., 1] - e[:, 1] * rel[..., 0]) / det
        hit = ok & (u >= 0) & (u <= 1) & (s >= -1e-12)
        s = np.where(hit, s, np.inf)
        k = np.unravel_index(np.argmin(s), s.shape)
        if s[k] < best[0]:
            best = (float(s[k]), points[k[0]], points[k[0]] + s[k] * d)
    return None if best[1] is None else best


def brute_touch(kind, angle, pivot, rule):
    """The first touch by rays both ways between the outlines: (distance, point) or None."""
    c, a = head_centre(kind, angle, pivot), axis(angle)
    d = direction(kind, angle, pivot, rule)
    distal = outline(c, a)
    proximal = proximal_outline(kind)
    # The touch point is on the proximal body: where a distal ray lands, or where a
    # proximal ray starts.
    forward = ray_cast(distal, d, proximal)
    backward = ray_cast(np.vstack(proximal), -d, list(segments_of(distal)))
    hits = [(h[0], h[2]) for h in [forward] if h] + [(h[0], h[1]) for h in [backward] if h]
    return min(hits, key=lambda h: h[0]) if hits else None


def segments_of(distal):
    n = len(distal) // 3
    return distal[:n], distal[n : 2 * n], distal[2 * n :]


def outward_normal(kind, point):
    """The proximal body's outward normal at a point of its outline."""
    if kind == "ball_and_socket":
        return np.array([0.0, -1.0])
    c = proximal_centre(kind)
    if point[1] <= c[1]:
        return (point - c) / np.linalg.norm(point - c)
    return np.array([math.copysign(1.0, point[0]), 0.0])


def apex_angle(point, centre, apex_direction):
    v = (point - centre) / np.linalg.norm(point - centre)
    return math.degrees(math.acos(np.clip(v @ apex_direction, -1, 1)))


# -- The code's kinematics on a mesh ------------------------------------------------------


@functools.lru_cache(maxsize=None)
def start_mesh(kind, pivot):
    return models.create_mesh(joint(kind, POSES[kind][0], pivot, "distal_axis"), MPI.COMM_WORLD)


def pressed_contact(kind, angle, pivot, rule):
    """The pose as a run loads it: where the surfaces touch (the vertex of one that
    lies on the other, found by rays along the load both ways), and its gap."""
    jm = start_mesh(kind, pivot)
    x0 = jm.mesh.geometry.x.copy()
    try:
        start, target = (joint(kind, t, pivot, rule) for t in (POSES[kind][0], angle))
        Q, t = pose_motion(start, target)
        move(jm.mesh, body_nodes(jm.mesh, jm.cell_tags, Body.DISTAL), Q, t)
        d = load_direction(target)
        bring_into_contact(
            jm.mesh,
            jm.cell_tags,
            jm.facet_tags,
            Body.DISTAL,
            Surface.DISTAL_ARTICULAR,
            PROXIMAL_CONTACT,
            d,
        )
        distal = surface_vertices(jm.mesh, jm.facet_tags, Surface.DISTAL_ARTICULAR)
        proximal = surface_vertices(jm.mesh, jm.facet_tags, PROXIMAL_CONTACT)
    finally:
        jm.mesh.geometry.x[:] = x0
    touches = []
    for points, facets, way in ((distal, proximal, d), (proximal, distal, -d)):
        points = np.unique(points.reshape(-1, 2), axis=0)
        i, gap = ray_hits(points, facets, way)
        if len(gap):
            k = int(np.argmin(gap))
            touches.append((float(gap[k]), points[i[k]] + (gap[k] * way if way is d else 0)))
    gap, point = min(touches, key=lambda h: h[0])
    return point, gap


CASES = [
    (kind, angle, pivot, rule)
    for kind, (_, angles) in POSES.items()
    for angle, pivot, rule in itertools.product(angles, PIVOTS, DIRECTIONS)
]


@pytest.mark.parametrize("kind, angle, pivot, rule", CASES)
def test_contact_lands_where_the_reading_puts_it(kind, angle, pivot, rule):
    target = joint(kind, angle, pivot, rule)
    c, a = head_centre(kind, angle, pivot), axis(angle)

    # The pivot: the layout's head centre is the definition's ...
    frame = layout(target)[Body.DISTAL]
    assert np.allclose(frame.apex + R * frame.axis, c, atol=1e-12)
    assert np.allclose(frame.axis, a, atol=1e-12)
    # ... and has the option's property.
    if pivot == "proximal_centre":
        to_centre = proximal_centre(kind) - c
        assert abs(to_centre[0] * a[1] - to_centre[1] * a[0]) < 1e-12  # on the distal axis
    elif pivot == "distal_centre":
        assert np.allclose(c, head_centre(kind, POSES[kind][0], "proximal_centre"), atol=1e-12)
    elif kind == "hinge":
        n = (c - proximal_centre(kind)) / np.linalg.norm(c - proximal_centre(kind))
        assert math.isclose(
            math.degrees(math.acos(-n[1])), math.degrees(math.acos(-n @ -a)), abs_tol=1e-9
        )

    expected = brute_touch(kind, angle, pivot, rule)
    if expected is None:
        with pytest.raises(models.ParameterError, match="loading.direction"):
            first_touch(target)
        return
    touch = first_touch(target)
    assert touch.distance_mm == pytest.approx(expected[0], abs=2e-3)
    assert np.allclose(touch.point, expected[1], atol=2e-3)
    d = direction(kind, angle, pivot, rule)
    assert np.allclose(load_direction(target), d, atol=1e-12)
    into = -outward_normal(kind, expected[1])  # the contact normal, into the proximal body
    assert np.allclose(touch.normal, into, atol=1e-2)
    load_angle = math.degrees(math.acos(np.clip(d @ into, -1, 1)))
    assert touch.load_angle_deg == pytest.approx(load_angle, abs=0.5)

    point, gap = pressed_contact(kind, angle, pivot, rule)
    assert abs(gap) < 1e-9  # touching, neither apart nor through
    pressed = c + touch.distance_mm * d
    distal_angle = apex_angle(point, pressed, -a)
    assert distal_angle == pytest.approx(apex_angle(expected[1], pressed, -a), abs=ANGLE_TOL_DEG)
    if kind == "hinge":
        pc = proximal_centre(kind)
        proximal_angle = apex_angle(point, pc, np.array([0.0, -1.0]))
        assert proximal_angle == pytest.approx(
            apex_angle(expected[1], pc, np.array([0.0, -1.0])), abs=ANGLE_TOL_DEG
        )
    else:
        assert point[0] == pytest.approx(expected[1][0], abs=SIZE_MM)


@pytest.mark.parametrize(
    "kind, pivot, rule, where",
    [
        # Rolling heads pressed along the line of centres: half the pose angle on each.
        ("hinge", "rolling", "centres", lambda t: (t / 2, t / 2)),
        # Turned about the proximal centre, pressed along its axis (up to 90 degrees):
        # always its own apex, the pose angle on the proximal head.
        ("hinge", "proximal_centre", "distal_axis", lambda t: (t, 0.0)),
        # Turned about its own head, pressed normally: the start pose's point of the
        # proximal head, the turn past the start on its own.
        ("hinge", "distal_centre", "centres", lambda t: (45.0, t - 45.0)),
    ],
)
def test_the_hinge_readings_in_closed_form(kind, pivot, rule, where):
    for angle in POSES[kind][1]:
        if pivot == "proximal_centre" and angle > 90:
            continue  # past 90 degrees the cap meets the proximal shaft
        touch = first_touch(joint(kind, angle, pivot, rule))
        c = head_centre(kind, angle, pivot) + touch.distance_mm * direction(
            kind, angle, pivot, rule
        )
        proximal = apex_angle(touch.point, proximal_centre(kind), np.array([0.0, -1.0]))
        distal = apex_angle(touch.point, c, -axis(angle))
        assert (proximal, distal) == pytest.approx(where(angle), abs=1e-6)


@pytest.mark.parametrize(
    "pivot, plate_x",
    [
        ("distal_centre", lambda t: 0.0),  # the head turns in place under the plate's centre
        ("rolling", lambda t: -R * math.radians(t)),  # rolled the arc R theta
    ],
)
def test_the_ball_readings_in_closed_form(pivot, plate_x):
    """Pressed along the plate's normal, the head touches the plate right above its
    centre, at the pose angle from its apex."""
    for angle in POSES["ball_and_socket"][1]:
        touch = first_touch(joint("ball_and_socket", angle, pivot, "proximal_axis"))
        assert touch.point[0] == pytest.approx(plate_x(angle), abs=1e-9)
        assert touch.load_angle_deg == pytest.approx(0.0, abs=1e-9)


def joint_3d(kind, sagittal, frontal, pivot, rule):
    return models.Joint(
        kind=kind,
        dim=3,
        sagittal_deg=sagittal,
        frontal_deg=frontal,
        capsule=None,
        kinematics=models.Kinematics(pivot, rule, (POSES[kind][0], 0.0)),
    )


@pytest.mark.parametrize("pivot, rule", list(itertools.product(PIVOTS, DIRECTIONS)))
def test_3d_is_the_2d_section_and_the_frontal_plane_its_turn(pivot, rule):
    """In 3D, a sagittal pose is the 2D one in the x-z plane (the same head centre,
    load and touch), and the ball's frontal pose is its sagittal pose turned by 90
    degrees about the proximal axis (the shaft leaning to +y instead of -x)."""
    for kind, (_, angles) in POSES.items():
        for angle in angles:
            flat = joint(kind, angle, pivot, rule)
            solid = joint_3d(kind, angle, 0.0, pivot, rule)
            f2, f3 = layout(flat)[Body.DISTAL], layout(solid)[Body.DISTAL]
            assert np.allclose(f3.apex[[0, 2]], f2.apex, atol=1e-12) and f3.apex[1] == 0
            assert np.allclose(load_direction(solid)[[0, 2]], load_direction(flat), atol=1e-12)
            try:
                t2 = first_touch(flat)
            except models.ParameterError:
                with pytest.raises(models.ParameterError):
                    first_touch(solid)
                continue
            t3 = first_touch(solid)
            assert np.allclose(t3.point[[0, 2]], t2.point, atol=1e-9)
            assert t3.load_angle_deg == pytest.approx(t2.load_angle_deg, abs=1e-9)
            if kind != "ball_and_socket":
                continue
            turned = first_touch(joint_3d(kind, 0.0, angle, pivot, rule))
            x, _, z = t3.point
            assert np.allclose(turned.point, [0.0, -x, z], atol=1e-9)
            assert turned.load_angle_deg == pytest.approx(t3.load_angle_deg, abs=1e-9)
