"""The joint geometries: volumes, tags, the 2D section, and parameter errors."""

import math

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

import models
from models import Body, MeshSize, ParameterError, Surface
from models.tags import SURFACES_OF

COARSE = MeshSize.level("coarse")


def body_measure(jm, body):
    dx = ufl.Measure("dx", domain=jm.mesh, subdomain_data=jm.cell_tags)
    local = dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx(int(body))))
    return jm.mesh.comm.allreduce(local, op=MPI.SUM)


def rudiment_measure(R, L, dim):
    """Cylinder plus hemisphere (3D); rectangle plus half disc (2D)."""
    return (
        math.pi * R**2 * (L - R) + 2 / 3 * math.pi * R**3
        if dim == 3
        else 2 * R * (L - R) + math.pi * R**2 / 2
    )


def truncated_ball_measure(rc, h, dim):
    if dim == 3:
        return math.pi * (2 * h * rc**2 - 2 * h**3 / 3)
    return 2 * h * math.sqrt(rc**2 - h**2) + 2 * rc**2 * math.asin(h / rc)


# --- Volumes against closed forms, at 0.0625 mm (the faceting error at a finer ---
# --- size is smaller still; 3D meshes at the default size take longer to make) ---
MEDIUM = MeshSize(size_mm=0.0625, contact_facets=8)


@pytest.mark.parametrize("dim", [2, 3])
def test_hinge_rudiment_volumes(comm, dim):
    joint = models.hinge(dim=dim, capsule=None, mesh=MEDIUM)
    jm = models.create_mesh(joint, comm)
    exact = rudiment_measure(joint.rudiment.radius_mm, joint.rudiment.length_mm, dim)
    for body in (Body.PROXIMAL, Body.DISTAL):
        assert body_measure(jm, body) == pytest.approx(exact, rel=0.01)


@pytest.mark.parametrize("dim", [2, 3])
def test_ball_and_socket_volumes_with_capsule(comm, dim):
    joint = models.ball_and_socket(dim=dim, sagittal_deg=40.0, mesh=MEDIUM)
    jm = models.create_mesh(joint, comm)
    plate, rud, cap = joint.plate, joint.rudiment, joint.capsule
    exact_plate = (
        math.pi * plate.radius_mm**2 * plate.thickness_mm
        if dim == 3
        else 2 * plate.radius_mm * plate.thickness_mm
    )
    exact_distal = rudiment_measure(rud.radius_mm, rud.length_mm, dim)
    exact_capsule = (
        truncated_ball_measure(cap.diameter_mm / 2, cap.truncation_mm, dim)
        - exact_plate
        - exact_distal
    )
    assert body_measure(jm, Body.PROXIMAL) == pytest.approx(exact_plate, rel=0.01)
    assert body_measure(jm, Body.DISTAL) == pytest.approx(exact_distal, rel=0.01)
    # The capsule's outer sphere is faceted at the coarse capsule size (it is
    # four thousand times softer than cartilage), hence the looser bound.
    assert body_measure(jm, Body.CAPSULE) == pytest.approx(exact_capsule, rel=0.02)


# --- Tags: present, non-empty, on the boundary of the body they name -------

CONFIGURATIONS = [
    models.hinge(dim=3, mesh=COARSE),
    models.hinge(dim=2, mesh=COARSE),
    models.ball_and_socket(dim=3, mesh=COARSE),
    models.ball_and_socket(dim=2, mesh=COARSE),
    models.paralysis(dim=3, mesh=COARSE),
    models.paralysis(dim=2, angle_deg=-60.0, mesh=COARSE),
    models.hinge(dim=3, angle_deg=120.0, capsule=None, mesh=COARSE),
]


@pytest.mark.parametrize(
    "joint", CONFIGURATIONS, ids=lambda j: f"{j.kind}-{j.dim}d-{j.sagittal_deg:g}"
)
def test_tags_present_and_on_their_body(comm, joint):
    jm = models.create_mesh(joint, comm)
    mesh, tdim = jm.mesh, jm.mesh.topology.dim
    bodies = [Body.PROXIMAL, Body.DISTAL] + ([Body.CAPSULE] if joint.capsule else [])
    for body in Body:
        count = comm.allreduce(int(np.sum(jm.cell_tags.values == body)))
        assert (count > 0) == (body in bodies), body.name
    for body in bodies:
        for surface in SURFACES_OF[body]:
            assert comm.allreduce(int(np.sum(jm.facet_tags.values == surface))) > 0, surface.name

    # Every exterior facet carries one tag, and only exterior facets do.
    mesh.topology.create_connectivity(tdim - 1, tdim)
    exterior = dolfinx.mesh.exterior_facet_indices(mesh.topology)
    np.testing.assert_array_equal(np.sort(jm.facet_tags.indices), exterior)

    # The cell next to each tagged facet belongs to the body the tag names.
    num_cells = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    body_of_cell = np.zeros(num_cells, dtype=np.int32)
    body_of_cell[jm.cell_tags.indices] = jm.cell_tags.values
    f2c = mesh.topology.connectivity(tdim - 1, tdim)
    owner = {s: b for b, surfaces in SURFACES_OF.items() for s in surfaces}
    for facet, value in zip(jm.facet_tags.indices, jm.facet_tags.values):
        cells = f2c.links(facet)
        assert np.all(body_of_cell[cells] == owner[Surface(value)]), Surface(value).name


# --- The 2D model is the sagittal section of the 3D one ---------------------


def boundary_tree(jm, body):
    """Bounding-box trees of the exterior facets of one body."""
    mesh, tdim = jm.mesh, jm.mesh.topology.dim
    facets = jm.facet_tags.indices[
        np.isin(jm.facet_tags.values, [int(s) for s in SURFACES_OF[body]])
    ]
    tree = dolfinx.geometry.bb_tree(mesh, tdim - 1, facets)
    midpoints = dolfinx.geometry.create_midpoint_tree(mesh, tdim - 1, facets)
    return facets, tree, midpoints


def distance_to_boundary(jm, body, points3):
    """Distance from each point (3 coordinates, z = 0 in 2D) to the body's surface."""
    mesh, tdim = jm.mesh, jm.mesh.topology.dim
    facets, tree, midpoints = boundary_tree(jm, body)
    closest = dolfinx.geometry.compute_closest_entity(tree, midpoints, mesh, points3)
    nodes = dolfinx.mesh.entities_to_geometry(mesh, tdim - 1, closest, False)
    x = mesh.geometry.x
    return np.array(
        [
            np.linalg.norm(dolfinx.geometry.compute_distance_gjk(x[n], p))
            for n, p in zip(nodes, points3)
        ]
    )


def section_points(jm, body):
    """Where the body's boundary triangles cross the plane y = 0, as (x, z)."""
    mesh = jm.mesh
    facets, _, _ = boundary_tree(jm, body)
    tri = mesh.geometry.x[dolfinx.mesh.entities_to_geometry(mesh, 2, facets, False)]
    points = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ya, yb = tri[:, a, 1], tri[:, b, 1]
        crossing = ya * yb < 0
        t = ya[crossing] / (ya[crossing] - yb[crossing])
        p = tri[crossing, a] + t[:, None] * (tri[crossing, b] - tri[crossing, a])
        points.append(p[:, [0, 2]])
    return np.vstack(points)


@pytest.mark.parametrize("make", [models.hinge, models.ball_and_socket, models.paralysis])
def test_2d_is_the_3d_midline_section(make):
    joint3 = make(dim=3, capsule=None, mesh=COARSE)
    joint2 = joint3.replace(dim=2)
    jm3 = models.create_mesh(joint3, MPI.COMM_SELF)
    jm2 = models.create_mesh(joint2, MPI.COMM_SELF)
    tolerance = joint3.mesh.size_mm * joint3.mesh.far_ratio
    for body in (Body.PROXIMAL, Body.DISTAL):
        # 2D outline -> 3D surface.
        facets2 = jm2.facet_tags.indices[
            np.isin(jm2.facet_tags.values, [int(s) for s in SURFACES_OF[body]])
        ]
        nodes2 = np.unique(dolfinx.mesh.entities_to_geometry(jm2.mesh, 1, facets2, False))
        outline2 = jm2.mesh.geometry.x[nodes2][:, :2]
        as_3d = np.column_stack([outline2[:, 0], np.zeros(len(outline2)), outline2[:, 1]])
        assert distance_to_boundary(jm3, body, as_3d).max() < tolerance
        # 3D midline section -> 2D outline.
        section = section_points(jm3, body)
        assert len(section) > 20
        as_2d = np.column_stack([section, np.zeros(len(section))])
        assert distance_to_boundary(jm2, body, as_2d).max() < tolerance


# --- Bad parameters: a clear error naming key and range, before Gmsh -------


@pytest.mark.parametrize(
    "build, key",
    [
        (lambda: models.hinge(rudiment=models.Rudiment(radius_mm=0.0)), "rudiment.radius_mm"),
        (lambda: models.hinge(rudiment=models.Rudiment(radius_mm=-1.0)), "rudiment.radius_mm"),
        (lambda: models.hinge(rudiment=models.Rudiment(length_mm=0.0)), "rudiment.length_mm"),
        (lambda: models.hinge(rudiment=models.Rudiment(length_mm=0.4)), "rudiment.length_mm"),
        (
            lambda: models.ball_and_socket(plate=models.Plate(thickness_mm=-0.1)),
            "plate.thickness_mm",
        ),
        (lambda: models.hinge(gap_mm=0.0), "gap_mm"),
        (lambda: models.hinge(gap_mm=-0.2), "gap_mm"),
        (lambda: models.hinge(angle_deg=170.0), "sagittal_deg"),
        (lambda: models.ball_and_socket(frontal_deg=-85.0), "frontal_deg"),
        (lambda: models.hinge(dim=2).replace(frontal_deg=10.0), "frontal_deg"),
        # Containment needs the layout: checked where the joint is meshed, still before Gmsh.
        (
            lambda: models.create_mesh(
                models.hinge(capsule=models.Capsule(diameter_mm=3.0, truncation_mm=1.5))
            ),
            "capsule.diameter_mm",
        ),
        (
            lambda: models.create_mesh(models.hinge(capsule=models.Capsule(truncation_mm=1.0))),
            "capsule.truncation_mm",
        ),
        (lambda: models.Capsule(truncation_mm=6.0), "capsule.truncation_mm"),
        (lambda: models.hinge(mesh=MeshSize(size_mm=0.0)), "mesh.size_mm"),
        (lambda: MeshSize.level("medium"), "mesh.level"),
        (lambda: models.Joint(kind="knee"), "kind"),
        (lambda: models.Joint(dim=1), "dim"),
        # Strict types: a float is not a dimension, a bool is not a length, a string not a ratio.
        (lambda: models.Joint(dim=2.0), "dim"),
        (lambda: models.hinge(rudiment=models.Rudiment(radius_mm=True)), "rudiment.radius_mm"),
        (lambda: MeshSize(far_ratio="1.5"), "mesh.far_ratio"),
        (lambda: MeshSize(capsule_ratio=None), "mesh.capsule_ratio"),
        (lambda: MeshSize(contact_facets=8.0), "mesh.contact_facets"),
        (lambda: models.hinge(gap_mm=float("nan")), "gap_mm"),
        (lambda: models.Material(E_MPa=1.1, nu=0.5), "nu"),
    ],
)
def test_bad_parameters_name_key_and_range(monkeypatch, build, key):
    import gmsh

    monkeypatch.setattr(
        gmsh, "initialize", lambda *a, **k: pytest.fail("Gmsh ran before the error")
    )
    with pytest.raises(ParameterError, match=rf"^{key.replace('.', '[.]')} = .* allowed "):
        build()
