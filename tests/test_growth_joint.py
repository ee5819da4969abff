"""The growth model of a joint (growth/joint.py) built from growth/ alone, on a coarse
2D hinge: no run, no configuration file, only objects with the fields the model reads
(its JointRun protocol).

Checked: the biological rate is the density's closed form along each rudiment's
axis; the mechanical rate of a static pose is +w Cd sigma_h at every node (the
sign of eqs. 3-4), of a dynamic one -w Cd mean sigma_h; the weight calibrated
for a biological share gives both rudiments together that share; the rates do
not depend on the rank count (the test runs on 1 and 2 ranks)."""

from dataclasses import dataclass, field

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

import models
from growth.density import density
from growth.eigenstrain import EigenstrainParameters
from growth.joint import GrowingJoint, density_field
from growth.parameters import GrowthParameters
from growth.realign import approach_distance
from models.ends import grown_frame
from models.layout import load_direction
from models.tags import RUDIMENTS
from solvers.contact import ContactParameters
from solvers.linear import LinearSolverParameters


@dataclass(frozen=True)
class Solvers:
    contact: ContactParameters = field(default_factory=ContactParameters)
    linear: LinearSolverParameters = field(default_factory=LinearSolverParameters)
    growth: EigenstrainParameters = field(default_factory=EigenstrainParameters)


@dataclass(frozen=True)
class Loading:
    indentation_mm: float = 0.01


@dataclass(frozen=True)
class Run:
    """A hinge's run as the growth model sees it: the start pose 45 and the poses."""

    joint: models.Joint
    growth: GrowthParameters
    loading: Loading = Loading()
    solver: Solvers = Solvers()

    def joint_at(self, pose: str) -> models.Joint:
        return self.joint.replace(sagittal_deg=float(pose))


@dataclass(frozen=True)
class Phase:
    kind: str
    poses: tuple[str, ...] = ()


JOINT = models.hinge(dim=2, angle_deg=45.0, capsule=None, mesh=models.MeshSize.level("coarse"))


@pytest.fixture(scope="module")
def jm():
    return models.create_mesh(JOINT, MPI.COMM_WORLD)


def _joint(jm, growth: GrowthParameters, phase: Phase) -> GrowingJoint:
    rest = approach_distance(jm.mesh, jm.facet_tags, load_direction(JOINT))
    return GrowingJoint(
        jm, Run(JOINT, growth), phase, models.layout(JOINT), rest, None, {}, "test"
    )


def test_the_biological_rate_is_the_density_along_each_axis(jm):
    """eps_b = k p(xi) with xi = 1 at the apex and 0 at the far end, along the axis of
    the rudiment's frame as the mesh has it: the built frame's axis, through the
    centre of its far end's facets, to its farthest node."""
    e = _joint(jm, GrowthParameters(), Phase("biological")).evaluate()
    frames = models.layout(JOINT)
    W = e.cd.function_space
    x = W.tabulate_dof_coordinates()[:, :2]
    for body in RUDIMENTS:
        f = grown_frame(jm.mesh, jm.cell_tags, jm.facet_tags, body, frames[body])
        # Ungrown, that frame is the one built, to the mesh's facets.
        assert np.allclose(f.axis, frames[body].axis, atol=0)
        assert f.length_mm == pytest.approx(frames[body].length_mm, rel=1e-2)
        dofs = np.unique(W.dofmap.list[jm.cell_tags.find(int(body))].ravel())
        xi = 1 - np.clip((x[dofs] - f.apex) @ f.axis / f.length_mm, 0, 1)
        expected = density(xi, GrowthParameters().density)
        assert e.rates.biological.x.array[dofs] == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert np.all(e.rates.mechanical.x.array == 0.0)


@pytest.mark.parametrize("kind, sign", [("static", 1.0), ("dynamic", -1.0)])
def test_a_pose_moves_the_rate_by_w_cd_sigma_h_with_the_phase_sign(jm, kind, sign):
    w = 3.0
    growth = GrowthParameters().replace(weight_per_MPa=w)
    poses = ("45",) if kind == "static" else ("45", "90")
    e = _joint(jm, growth, Phase(kind, poses)).evaluate()
    mean = np.mean([p.sigma_h for p in e.poses.values()], axis=0)
    assert np.abs(mean).max() > 1e-3  # the poses do press the joint
    expected = sign * w * e.cd.x.array * mean
    assert e.rates.mechanical.x.array == pytest.approx(expected, rel=1e-12, abs=1e-15)
    total = e.rates.biological.x.array + e.rates.mechanical.x.array
    assert e.rates.strain.x.array == pytest.approx(total, rel=1e-12, abs=1e-15)


def test_a_share_sets_the_weight_that_gives_it(jm, comm):
    growth = GrowthParameters().replace(biological_share=0.8)
    joint = _joint(jm, growth, Phase("static", ("45",)))
    e = joint.evaluate()
    assert joint.weight_per_MPa > 0
    dx = ufl.Measure("dx", domain=jm.mesh, subdomain_data=jm.cell_tags)
    rudiments = dx(tuple(int(b) for b in RUDIMENTS))
    B, M = (
        comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(abs(f) * rudiments)), MPI.SUM)
        for f in (e.rates.biological, e.rates.mechanical)
    )
    assert B / (B + M) == pytest.approx(0.8, abs=1e-10)
    # The density the model took is the one it builds alone.
    cd = density_field(jm, models.layout(JOINT), growth.density)
    assert np.array_equal(cd.x.array, e.cd.x.array)
