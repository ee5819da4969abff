"""Section profiles against closed forms: arcs, lines, a midline dip, noise, meshes."""

import numpy as np
import pytest
from mpi4py import MPI

import models
from models import Body
from models.tags import ARTICULAR
from runs.measures.profiles import (
    ProfileParameters,
    measure_profile,
    profile_coordinates,
    section_curve,
    section_frame,
    surface_profile,
)

R_DIP = 0.5  # the dipped profiles: a convex circle with a Gaussian pit at the midline
DIP_UM = 5.0
NARROW = ProfileParameters(fit_width_fraction=0.3)  # a 0.15 mm window


def sagitta_um(radius: float, width: float) -> float:
    return 1e3 * (radius - np.sqrt(radius**2 - width**2 / 4))


def world(t, h, origin, outward):
    """Points origin + t lateral + h outward in 2D, lateral = outward turned by +90 degrees."""
    lateral = np.array([-outward[1], outward[0]])
    return origin + np.outer(t, lateral) + np.outer(h, outward), lateral


def dipped(step: float, sigma: float, noise_um: float = 0.0, seed: int = 0, dip_um: float = DIP_UM):
    """(t, h) of a convex circle of radius R_DIP, a Gaussian of depth `dip_um` and
    width `sigma` taken off along the outward direction, optional normal noise."""
    t = np.arange(-0.45, 0.45 + 1e-12, step)
    h = np.sqrt(R_DIP**2 - t**2) - 1e-3 * dip_um * np.exp(-(t**2) / (2 * sigma**2))
    if noise_um:
        h = h + 1e-3 * np.random.default_rng(seed).normal(0.0, noise_um, len(t))
    return t, h


@pytest.mark.parametrize("radius", [0.3, 0.5, 2.0])
@pytest.mark.parametrize("sign", [1, -1])
def test_circular_arcs(radius, sign):
    """Exact points of an arc, any axis orientation and origin, listed in either
    direction: curvature +-1/R everywhere, depth +-the sagitta."""
    theta = np.linspace(-1.1, 1.1, 201)
    outward = np.array([np.cos(2.1), np.sin(2.1)])
    origin = np.array([0.3, -0.7])
    # The arc's midline point 1.5 mm out along the axis line; its centre on it.
    t, h = radius * np.sin(theta), 1.5 + sign * radius * (np.cos(theta) - 1)
    points, lateral = world(t, h, origin, outward)
    for order in (slice(None), slice(None, None, -1)):
        m = measure_profile(*profile_coordinates(points[order], origin, outward, lateral), radius)
        assert m.curvature_per_mm == pytest.approx(np.full(81, sign / radius), rel=1e-6)
        assert m.midline_curvature_per_mm == pytest.approx(sign / radius, rel=1e-6)
        assert m.midline_depth_um == pytest.approx(sign * sagitta_um(radius, radius), rel=1e-6)
        assert np.all(m.residual_um < 1e-6)
        # Arc 0 at the midline, growing towards +t; samples symmetric for a symmetric arc.
        assert np.all(np.diff(m.arc_mm) > 0) and np.all(np.diff(m.t_mm) > 0)
        assert m.arc_mm == pytest.approx(-m.arc_mm[::-1], abs=1e-12)
        half_window = ProfileParameters().fit_width_fraction * radius / 2
        assert m.arc_mm[-1] == pytest.approx(1.1 * radius - half_window, rel=1e-3)


@pytest.mark.parametrize("slope", [0.0, 0.4])
def test_straight_profile_is_flat(slope):
    t = np.linspace(-1, 1, 400)
    m = measure_profile(t, 0.1 + slope * t, 0.5)
    assert np.abs(m.curvature_per_mm).max() < 1e-9
    assert abs(m.midline_curvature_per_mm) < 1e-9
    assert abs(m.midline_depth_um) < 1e-9


def test_midline_dip_is_seen():
    """A pit 5 um deep, narrower than today's single circle: the depth recovers it;
    a fit window narrower than the pit turns the midline curvature negative,
    where the 0.25 mm circle of runs.measures.morphometrics stays convex."""
    sagitta = sagitta_um(R_DIP, R_DIP)
    t, h = dipped(step=0.001, sigma=0.03)
    narrow = measure_profile(t, h, R_DIP, ProfileParameters(fit_width_fraction=0.1))
    assert abs((sagitta - narrow.midline_depth_um) - DIP_UM) <= 0.1 * DIP_UM
    assert narrow.midline_curvature_per_mm < -1.0
    assert narrow.curvature_per_mm.min() < -1.0  # the profile dips too, ...
    assert narrow.curvature_per_mm[0] == pytest.approx(1 / R_DIP, rel=1e-3)  # ... only at the pit
    # One circle over +-0.25 mm, the measure this module replaces, stays convex.
    single = measure_profile(t, h, R_DIP, ProfileParameters(fit_width_fraction=1.0))
    assert single.midline_curvature_per_mm > 0

    # A pit wider than a 0.15 mm window: recovered.
    t, h = dipped(step=0.001, sigma=0.05)
    m = measure_profile(t, h, R_DIP, NARROW)
    assert abs((sagitta - m.midline_depth_um) - DIP_UM) <= 0.1 * DIP_UM


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_midline_dip_through_noise(seed):
    """0.5 um of nodal noise 5 um apart: the fits average it out of the depth,
    and their residual reports it."""
    t, h = dipped(step=0.005, sigma=0.05, noise_um=0.5, seed=seed)
    m = measure_profile(t, h, R_DIP, NARROW)
    assert abs((sagitta_um(R_DIP, R_DIP) - m.midline_depth_um) - DIP_UM) <= 0.1 * DIP_UM
    # Noise along h: its part normal to the curve shrinks away from the midline.
    assert 0.35 <= m.midline_residual_um <= 0.65
    assert 0.35 <= np.median(m.residual_um[np.abs(m.arc_mm) < 0.15]) <= 0.65


def test_rows():
    t = np.linspace(-0.4, 0.4, 101)
    m = measure_profile(t, np.sqrt(0.25 - t**2), 0.5, ProfileParameters(samples=5))
    rows = m.rows(step=3, body="proximal")
    assert len(rows) == 5
    assert list(rows[0]) == [
        "step",
        "body",
        "arc_mm",
        "t_mm",
        "h_mm",
        "curvature_per_mm",
        "residual_um",
    ]
    assert rows[2]["step"] == 3
    assert rows[2]["arc_mm"] == pytest.approx(0.0, abs=1e-12)
    assert rows[2]["t_mm"] == pytest.approx(0.0, abs=1e-12)
    assert rows[2]["curvature_per_mm"] == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize(
    "key, value",
    [
        ("fit_width_fraction", 0.0),
        ("fit_width_fraction", 2.5),
        ("fit_width_fraction", True),
        ("fit_width_fraction", "0.3"),
        ("fit_width_fraction", float("nan")),
        ("chord_width_fraction", -1.0),
        ("chord_width_fraction", 2.01),
        ("samples", 4),
        ("samples", 81.0),
        ("samples", True),
    ],
)
def test_bad_parameters(key, value):
    with pytest.raises(ValueError, match=key):
        ProfileParameters(**{key: value})


def test_a_window_with_too_few_nodes_widens_and_says_so():
    """0.05 mm between nodes, a 0.1 mm window: widened to the 4 nearest nodes (0.2 mm),
    still exact on a circle; a curve of 3 points cannot be fitted."""
    t = np.linspace(-0.4, 0.4, 17)
    h = np.sqrt(0.25 - t**2)
    m = measure_profile(t, h, 0.5, ProfileParameters(fit_width_fraction=0.2))
    assert m.fit_width_mm == pytest.approx(0.1)
    assert m.midline_fit_width_mm == pytest.approx(
        0.2, rel=0.02
    )  # 2 nodes each side, along the arc
    assert m.midline_curvature_per_mm == pytest.approx(2.0, rel=1e-9)
    with pytest.raises(ValueError, match="refine the mesh"):
        measure_profile(
            t[7:10],
            h[7:10],
            0.5,
            ProfileParameters(fit_width_fraction=0.02, chord_width_fraction=0.1),
        )


def test_unmeasurable_profiles():
    t = np.linspace(-0.4, 0.4, 17)  # 0.05 mm apart
    h = np.sqrt(0.25 - t**2)
    with pytest.raises(ValueError, match="chord_width_fraction"):
        measure_profile(
            t, h, 0.5, ProfileParameters(fit_width_fraction=0.5, chord_width_fraction=1.8)
        )
    with pytest.raises(ValueError, match="fit_width_fraction"):  # no room for the window
        measure_profile(t, h, 0.5, ProfileParameters(fit_width_fraction=2.0))
    with pytest.raises(ValueError, match="midline"):
        measure_profile(t + 1.0, h, 0.5)


def test_section_frame():
    """Sagittal lateral +x (anterior) for the proximal rudiment, 2D the same."""
    outward, lateral, normal = section_frame(np.array([0.0, 0.0, 1.0]))
    assert np.allclose(outward, [0, 0, -1]) and np.allclose(lateral, [1, 0, 0])
    assert np.allclose(normal, [0, 1, 0])
    outward, lateral, normal = section_frame(np.array([0.0, 0.0, 1.0]), "frontal")
    assert np.allclose(lateral, [0, 1, 0]) and np.allclose(normal, [1, 0, 0])
    outward, lateral, normal = section_frame(np.array([0.0, 1.0]))
    assert np.allclose(lateral, [1, 0]) and normal is None
    with pytest.raises(ValueError, match="plane"):
        section_frame(np.array([0.0, 1.0]), "frontal")


# The default 0.15 mm window holds too few nodes of these coarse meshes.
MESH_PARAMS = ProfileParameters(fit_width_fraction=1.0)


@pytest.mark.parametrize(
    "joint",
    [
        models.hinge(dim=2, capsule=None),
        models.hinge(dim=3, capsule=None, mesh=models.MeshSize(size_mm=0.1)),
    ],
    ids=["hinge-2d", "hinge-3d"],
)
def test_mesh_profiles(comm, joint):
    """Hemispherical ends: midline curvature 1/R and depth the sagitta within 5 %,
    in every plane; the same numbers (1e-12) as on one rank."""
    jm = models.create_mesh(joint, comm)
    alone = models.create_mesh(joint, MPI.COMM_SELF) if comm.size > 1 else None
    R = joint.rudiment.radius_mm
    planes = ("sagittal", "frontal") if joint.dim == 3 else ("sagittal",)
    for body, frame in models.layout(joint).items():
        for plane in planes:
            args = (ARTICULAR[body], frame.far_end, frame.axis, R, MESH_PARAMS, plane)
            m = surface_profile(jm.mesh, jm.facet_tags, *args)
            assert m.midline_curvature_per_mm == pytest.approx(1 / R, rel=0.05)
            assert m.midline_depth_um == pytest.approx(sagitta_um(R, R), rel=0.05)
            assert np.all(np.abs(m.curvature_per_mm * R - 1) < 0.2)
            if body == Body.PROXIMAL and plane == "sagittal":
                assert m.t_mm[0] < 0 < m.t_mm[-1]
            if alone is not None:
                one = surface_profile(alone.mesh, alone.facet_tags, *args)
                for name in ("arc_mm", "t_mm", "h_mm", "curvature_per_mm", "residual_um"):
                    assert getattr(m, name) == pytest.approx(getattr(one, name), abs=1e-12)
                for name in ("midline_curvature_per_mm", "midline_depth_um"):
                    assert getattr(m, name) == pytest.approx(getattr(one, name), abs=1e-12)


def test_grown_mesh_from_a_run(comm, shared_tmp_path):
    """A hinge grown for a static and a dynamic step (share 0.8): the midline depth
    in its metrics is that of its final mesh read straight off the nodes (the curve
    interpolated linearly at t = 0 and t = +-R/2), within the chord error of the
    articular mesh, h^2 / (8 R) = 1 um at h = 0.0625 mm, doubled."""
    from models.ends import far_end_centre
    from runs import checkpoint
    from runs import config as run_config
    from runs.simulate import run

    config = run_config.parse(
        {
            "name": "grown",
            "geometry": {
                "kind": "hinge",
                "dim": 2,
                "capsule": False,
                "mesh": {"size_mm": 0.0625, "contact_facets": 8},
            },
            "poses": {"45": {"sagittal_deg": 45.0}, "90": {"sagittal_deg": 90.0}},
            "phases": [
                {"kind": "static", "steps": 1, "poses": ["45"]},
                {"kind": "dynamic", "steps": 1, "poses": ["45", "90"]},
            ],
            "growth": {
                "biological_share": 0.8,
                "integrator": "fixed",
                "substeps": 1,
                "max_strain_increment": 0.25,
            },
        }
    )
    rows = run(config, shared_tmp_path / "grown", comm=comm)
    jm = checkpoint.load(
        config.joint, shared_tmp_path / "grown" / "checkpoint" / "step-0002.msh", comm
    )
    R = config.joint.rudiment.radius_mm
    for body, frame in models.layout(config.joint).items():
        name = body.name.lower()
        outward, lateral, _ = section_frame(frame.axis)
        curve = section_curve(jm.mesh, jm.facet_tags, ARTICULAR[body], lateral=lateral)
        t, h = profile_coordinates(
            curve, far_end_centre(jm.mesh, jm.facet_tags, body), outward, lateral
        )
        ends = [np.interp(side * R / 2, t, h) for side in (-1, 1)]
        direct_um = 1e3 * (np.interp(0.0, t, h) - 0.5 * sum(ends))
        measured = float(rows[-1][f"{name}_depth_um"])
        assert measured == pytest.approx(direct_um, abs=2.0), name
        # The growth changed it: the initial hemisphere's depth is 67 um.
        assert abs(measured - float(rows[0][f"{name}_depth_um"])) > 0.5
