"""Remeshing a grown joint keeps volumes, tags and the capsule around the rudiments."""

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

import models
from growth.remesh import remesh
from growth.warp import mean_ratio
from models import Body, MeshError, MeshSize, Surface
from models.mesh import JointMesh, entity_nodes
from models.parallel import owned_tags
from models.rigid import body_nodes
from models.tags import SURFACES_OF


def volumes(jm):
    dx = ufl.Measure("dx", domain=jm.mesh, subdomain_data=jm.cell_tags)
    return {
        b: jm.mesh.comm.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx(int(b)))), op=MPI.SUM
        )
        for b in Body
    }


def grow_unevenly(jm):
    """A smooth, non-rigid change of each rudiment, as growth would make."""
    gdim = jm.mesh.geometry.dim
    x = jm.mesh.geometry.x
    for body, rate in ((Body.PROXIMAL, 0.06), (Body.DISTAL, 0.03)):
        nodes = body_nodes(jm.mesh, jm.cell_tags, body)
        p = x[nodes, :gdim]
        centre = jm.mesh.comm.allreduce(p.sum(axis=0), op=MPI.SUM) / jm.mesh.comm.allreduce(
            len(p), op=MPI.SUM
        )
        r = p - centre
        x[nodes, :gdim] = centre + r * (1 + rate * (1 + r[:, :1]))


def boundary_points(jm, body):
    """The coordinates of the boundary nodes of a body, on every rank, sorted."""
    mesh = jm.mesh
    facets, values = owned_tags(jm.facet_tags, mesh)
    facets = facets[np.isin(values, [int(s) for s in SURFACES_OF[body]])]
    x = mesh.geometry.x[np.unique(entity_nodes(mesh, mesh.topology.dim - 1, facets))]
    x = np.unique(np.concatenate(mesh.comm.allgather(x)), axis=0)
    return x[np.lexsort(x.T[::-1])]


@pytest.mark.parametrize(
    "joint",
    [
        models.hinge(dim=2),
        models.hinge(dim=3, mesh=MeshSize.level("coarse")),
        models.ball_and_socket(dim=2, capsule=None),
    ],
    ids=["hinge-2d", "hinge-3d", "ball-2d-no-capsule"],
)
def test_remesh_keeps_volumes_tags_and_capsule(comm, joint):
    jm = models.create_mesh(joint, comm)
    grow_unevenly(jm)
    before = volumes(jm)
    new = remesh(jm)
    after = volumes(new)
    for body in (Body.PROXIMAL, Body.DISTAL):
        # The boundary is kept node for node, so the volume it encloses is kept to round-off.
        np.testing.assert_array_equal(boundary_points(new, body), boundary_points(jm, body))
        assert after[body] == pytest.approx(before[body], rel=1e-12)
        # The boundary is kept node for node, so its tagged facets are too.
        for surface in SURFACES_OF[body]:

            def count(m):
                return comm.allreduce(int(np.sum(m.facet_tags.values == surface)))

            assert count(new) == count(jm) > 0, surface.name
    if joint.capsule is not None:
        # Rebuilt around the grown rudiments, its outer surface kept: it lost
        # what the rudiments gained (the original inner surface was meshed
        # apart from the rudiments, hence not to round-off).
        grown = sum(
            after[b] - volumes(models.create_mesh(joint, comm))[b]
            for b in (Body.PROXIMAL, Body.DISTAL)
        )
        assert grown > 0
        assert after[Body.CAPSULE] == pytest.approx(before[Body.CAPSULE] - grown, rel=1e-3)
        assert comm.allreduce(int(np.sum(new.facet_tags.values == Surface.CAPSULE_INNER))) > 0
    # Every exterior facet tagged; fresh elements.
    tdim = new.mesh.topology.dim
    new.mesh.topology.create_connectivity(tdim - 1, tdim)
    exterior = dolfinx.mesh.exterior_facet_indices(new.mesh.topology)
    np.testing.assert_array_equal(np.sort(new.facet_tags.indices), exterior)
    worst = comm.allreduce(mean_ratio(new.mesh).min(initial=1.0), op=MPI.MIN)
    assert worst > 0.1


def test_a_gmsh_failure_is_raised_on_every_rank(comm):
    """A boundary Gmsh cannot close (one rudiment's lateral surface dropped from the
    tags) fails on the Gmsh rank alone; every rank raises the same MeshError instead
    of waiting for the new mesh."""
    jm = models.create_mesh(models.hinge(dim=2, capsule=None, mesh=MeshSize.level("coarse")), comm)
    keep = jm.facet_tags.values != Surface.DISTAL_LATERAL
    tags = dolfinx.mesh.meshtags(
        jm.mesh, jm.mesh.topology.dim - 1, jm.facet_tags.indices[keep], jm.facet_tags.values[keep]
    )
    with pytest.raises(MeshError, match=r"^Gmsh could not remesh the grown hinge-2d: ") as error:
        remesh(JointMesh(jm.mesh, jm.cell_tags, tags, jm.joint))
    messages = comm.allgather(str(error.value))
    assert all(m == messages[0] for m in messages)
