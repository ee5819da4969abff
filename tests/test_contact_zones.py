"""Contact-resolving meshes: where the poses touch, and the mesh refined there.

Two hemispherical ends of radius R pressed by delta past first touch overlap
within r = sqrt(2 delta R_eff), R_eff = R / 2 (the sum of the two sagittas
equals delta): the zone radius, in 2D and 3D alike. A ball end on the flat
plate has R_eff = R.
"""

import math

import numpy as np
import pytest
from mpi4py import MPI

import models
from models import Body, MeshSize, ParameterError, Surface
from models.mesh import entity_nodes
from models.refinement import Zone, size_at
from solvers.contact_zones import contact_zones

DELTA = 0.010


def _zones(joint, comm, poses):
    jm = models.create_mesh(joint, comm)
    return jm, contact_zones(jm, joint, [joint.replace(**p) for p in poses], DELTA)


@pytest.mark.parametrize("dim", [2, 3])
def test_hinge_zone_is_the_overlap_of_two_spheres(comm, dim):
    """At 45 degrees the distal axis passes through the proximal centre: the
    caps touch apex to apex, on the line of the two hemisphere centres."""
    joint = models.hinge(dim=dim, capsule=None, mesh=MeshSize(size_mm=0.0625 if dim == 2 else 0.1))
    _, (proximal, distal) = _zones(joint, comm, [{"sagittal_deg": 45.0}])
    R = joint.rudiment.radius_mm
    expected = math.sqrt(2 * DELTA * R / 2)
    for zone in (proximal, distal):
        assert zone.zone_radius_mm == pytest.approx(expected, rel=0.05)
    # The proximal touch point lies on its cap, R from its centre, towards the distal one.
    frames = models.layout(joint)
    c_prox = frames[Body.PROXIMAL].apex + R * frames[Body.PROXIMAL].axis
    c_dist = frames[Body.DISTAL].apex + R * frames[Body.DISTAL].axis
    towards = (c_dist - c_prox) / np.linalg.norm(c_dist - c_prox)
    h = joint.mesh.size_mm
    assert np.linalg.norm(np.array(proximal.centre[:dim]) - (c_prox + R * towards)) < h
    assert np.linalg.norm(np.array(distal.centre[:dim]) - (c_dist - R * towards)) < h


def test_ball_on_plate_zone(comm):
    joint = models.ball_and_socket(dim=2, capsule=None)
    _, (plate, ball) = _zones(joint, comm, [{"sagittal_deg": 0.0}])
    R = joint.rudiment.radius_mm
    assert plate.zone_radius_mm == pytest.approx(math.sqrt(2 * DELTA * R), rel=0.05)
    # Below the plate's centre: the faceted cap touches at a vertex within an element of it.
    assert abs(plate.centre[0]) < joint.mesh.size_mm


@pytest.mark.parametrize("dim", [2, 3])
def test_refined_mesh_resolves_the_zone(comm, dim):
    """On the articular surface inside the zone, the facets are the size that
    puts `contact_facets` of them across it (within 35 %: a mesh generator
    meets a size field only approximately), and the mesh is coarser away."""
    n = 8 if dim == 2 else 4
    joint = models.hinge(
        dim=dim, capsule=None, mesh=MeshSize(size_mm=0.0625 if dim == 2 else 0.1, contact_facets=n)
    )
    jm0, zones = _zones(joint, comm, [{"sagittal_deg": 45.0}])
    jm = models.create_mesh(joint, comm, zones=zones)
    mesh, tdim = jm.mesh, jm.mesh.topology.dim
    facets = jm.facet_tags.find(int(Surface.PROXIMAL_ARTICULAR))
    facets = facets[facets < mesh.topology.index_map(tdim - 1).size_local]
    x = mesh.geometry.x[entity_nodes(mesh, tdim - 1, facets)]
    edge = np.linalg.norm(x[:, 1] - x[:, 0], axis=1)
    centre = np.linalg.norm(x.mean(axis=1) - np.array(zones[0].centre), axis=1)
    inside = centre < zones[0].zone_radius_mm
    wanted = zones[0].facet_size_mm(n)
    inside_mean = comm.allreduce(float(edge[inside].sum()), op=MPI.SUM) / comm.allreduce(
        int(inside.sum()), op=MPI.SUM
    )
    assert inside_mean == pytest.approx(wanted, rel=0.35)
    far = centre > 0.4
    far_mean = comm.allreduce(float(edge[far].sum()), op=MPI.SUM) / comm.allreduce(
        int(far.sum()), op=MPI.SUM
    )
    assert far_mean > 2 * inside_mean
    assert (
        jm.mesh.topology.index_map(tdim).size_global > jm0.mesh.topology.index_map(tdim).size_global
    )


def test_size_law_grades_out_of_the_zone():
    mesh_size = MeshSize(size_mm=0.0625, contact_facets=8, contact_margin=1.5, contact_grading=0.3)
    zone = Zone((0.0, 0.0, 0.0), 0.07)
    h_zone = 2 * 0.07 / 8
    points = np.array([[0.0, 0, 0], [1.5 * 0.07, 0, 0], [1.5 * 0.07 + 0.1, 0, 0]])
    assert size_at(points, [zone], mesh_size, 0.5) == pytest.approx([h_zone, h_zone, h_zone + 0.03])
    assert np.isinf(size_at(points, [zone], MeshSize(contact_facets=0), 0.5)).all()


def test_levels_and_range_checks():
    default, fine = MeshSize.level("default"), MeshSize.level("fine")
    assert fine.size_mm == pytest.approx(default.size_mm / 2)
    assert fine.contact_facets == 2 * default.contact_facets
    assert default.refined(2) == fine
    for bad in (-1, 2.0, True, MeshSize.MAX_CONTACT_FACETS + 1):
        with pytest.raises(
            ParameterError, match=r"mesh\.contact_facets = .* allowed a whole number in \[0, 64\]"
        ):
            MeshSize(contact_facets=bad)
    with pytest.raises(ParameterError, match=r"mesh\.contact_grading"):
        MeshSize(contact_grading=0.0)
