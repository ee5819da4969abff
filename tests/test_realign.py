"""Realignment: ends back in place, rest approach restored, shapes untouched."""

import numpy as np
import pytest

import models
from growth.realign import approach_distance, realign, rigid_fit
from models import Body, Surface
from models.rigid import body_nodes, surface_nodes


def rotation(angle, dim):
    c, s = np.cos(angle), np.sin(angle)
    if dim == 2:
        return np.array([[c, -s], [s, c]])
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.array(
        [
            [1, 0, 0],
            [0, np.cos(0.5 * angle), -np.sin(0.5 * angle)],
            [0, np.sin(0.5 * angle), np.cos(0.5 * angle)],
        ]
    )


def test_rigid_fit_recovers_a_motion():
    rng = np.random.default_rng(1)
    P = rng.normal(size=(20, 3))
    R = rotation(0.3, 3)
    t = np.array([0.1, -0.2, 0.3])
    R_fit, t_fit = rigid_fit(P, P @ R.T + t)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, t, atol=1e-12)


def end_centre(jm, surface):
    comm, gdim = jm.mesh.comm, jm.mesh.geometry.dim
    nodes = surface_nodes(jm.mesh, jm.facet_tags, surface)
    nodes = nodes[nodes < jm.mesh.geometry.index_map().size_local]  # each node once
    x = np.concatenate(comm.allgather(jm.mesh.geometry.x[nodes, :gdim]))
    return x.mean(axis=0)


@pytest.mark.parametrize(
    "joint",
    [
        models.hinge(dim=2, capsule=None),
        models.hinge(dim=3, capsule=None, mesh=models.MeshSize.level("coarse")),
    ],
    ids=["hinge-2d", "hinge-3d"],
)
def test_realign_after_growth_like_motion(comm, joint):
    jm = models.create_mesh(joint, comm)
    mesh, gdim = jm.mesh, jm.mesh.geometry.dim
    d = -models.layout(joint)[Body.DISTAL].axis
    rest = approach_distance(mesh, jm.facet_tags, d)
    reference = mesh.geometry.x.copy()
    fixed0, loaded0 = end_centre(jm, Surface.PROXIMAL_FIXED), end_centre(jm, Surface.DISTAL_LOADED)

    # What a free growth step does to a body: expand it, turn it, shift it.
    x = mesh.geometry.x
    for body, (growth, angle, shift) in {
        Body.PROXIMAL: (0.04, 0.05, 0.03),
        Body.DISTAL: (0.06, -0.08, -0.05),
    }.items():
        nodes = body_nodes(mesh, jm.cell_tags, body)
        x[nodes, :gdim] = (1 + growth) * x[nodes, :gdim] @ rotation(angle, gdim).T + shift
    grown = x.copy()

    realign(mesh, jm.cell_tags, jm.facet_tags, reference, d, rest)

    np.testing.assert_allclose(end_centre(jm, Surface.PROXIMAL_FIXED), fixed0, atol=1e-12)
    for surface in (Surface.PROXIMAL_FIXED, Surface.DISTAL_LOADED):
        nodes = surface_nodes(mesh, jm.facet_tags, surface)
        P = np.concatenate(comm.allgather(mesh.geometry.x[nodes, :gdim]))
        Q = np.concatenate(comm.allgather(reference[nodes, :gdim]))
        R, _ = rigid_fit(P, Q)
        np.testing.assert_allclose(R, np.eye(gdim), atol=1e-12)
    # The distal end moved only along the load axis, to the rest approach.
    offset = end_centre(jm, Surface.DISTAL_LOADED) - loaded0
    np.testing.assert_allclose(offset - (offset @ d) * d, 0, atol=1e-12)
    assert approach_distance(mesh, jm.facet_tags, d) == pytest.approx(rest, abs=1e-9)
    # Rigid motions only: distances within each body are those after growth.
    for body in (Body.PROXIMAL, Body.DISTAL):
        nodes = body_nodes(mesh, jm.cell_tags, body)[:50]
        before = np.linalg.norm(grown[nodes, None, :gdim] - grown[None, nodes, :gdim], axis=2)
        after = np.linalg.norm(x[nodes, None, :gdim] - x[None, nodes, :gdim], axis=2)
        np.testing.assert_allclose(after, before, atol=1e-12)
