"""The growth model of a joint (docs/model.md section 3): the rates of its shape now,
and its growth by them.

A joint grows at the rate the law gives in its current shape:
1. each pose of the step's phase is solved (solvers/joint_pose.py): sigma_h at the nodes;
2. the chondrocyte density Cd of each rudiment, along its grown axis (growth/density.py);
3. the rates eps_b = Cd and eps_m = -/+ w Cd mean sigma_h (growth/law.py), with the
   stimulus taken only away from the supports where growth.support_band_mm asks, and
   w, where the run gives a biological share instead, set on the first loaded
   evaluation so that both rudiments together have that share;
4. growth by a nodal strain: eigenstrain, warp and realignment (growth/step.py).

`GrowingJoint` gathers them as the operations the time stepping takes
(growth/integrator.py, `GrowingShape`). What it needs of a run (the joint, its
poses, the loading, the solvers' numbers and the growth parameters) comes
through the `JointRun` protocol, which runs/config.py's RunConfig meets and
nothing here imports.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

import models
from growth.density import DensityParameters, set_density
from growth.eigenstrain import EigenstrainParameters
from growth.law import GrowthLawParameters, GrowthRates, LoadRegime, growth_rates
from growth.parameters import GrowthParameters
from growth.step import grow, grown_dofs, largest
from models.ends import far_end_centre, grown_frame
from models.layout import load_direction
from models.tags import RUDIMENTS
from solvers.contact import ActiveSetError
from solvers.joint_pose import Loading, PoseError, PoseSolvers, load_pose
from solvers.linear import KrylovError
from solvers.prolongators import SharedHierarchy
from solvers.warm_start import ContactState


class GrowthError(RuntimeError):
    """The joint cannot grow on; the message says where and why. Raised on every
    rank alike."""


class JointSolvers(PoseSolvers, Protocol):
    """The numbers of the solvers a growing joint uses (a run's RunConfig.solver)."""

    growth: EigenstrainParameters  # the growth solve


class JointRun(Protocol):
    """What the growth model reads of a run (a RunConfig)."""

    joint: models.Joint  # in the start pose
    loading: Loading
    solver: JointSolvers
    growth: GrowthParameters

    def joint_at(self, pose: str) -> models.Joint:
        """The joint in the pose named `pose`."""


class LoadPhase(Protocol):
    """The phase of a growth step (a run's config.Phase)."""

    kind: str  # "static", "dynamic" or "biological"
    poses: tuple[str, ...]


def density_field(
    jm: models.JointMesh, frames0: dict, params: DensityParameters
) -> dolfinx.fem.Function:
    """The chondrocyte density Cd of both rudiments in their current shape, a P1 field.

    Args:
        jm: the joint's mesh.
        frames0: the rudiments' initial frames (their axes).
        params: the density law.
    """
    W = dolfinx.fem.functionspace(jm.mesh, ("Lagrange", 1))
    cd = dolfinx.fem.Function(W, name="Cd")
    for body in RUDIMENTS:
        f = grown_frame(jm.mesh, jm.cell_tags, jm.facet_tags, body, frames0[body])
        set_density(cd, jm.cell_tags, int(body), f.apex, f.axis, f.length_mm, params)
    return cd


def stimulated_nodes(
    jm: models.JointMesh, W: dolfinx.fem.FunctionSpace, frames0: dict, band_mm: float
) -> np.ndarray | None:
    """Whether each node of W (ghosts included) is farther than `band_mm` from
    the clamped and the loaded end, each taken as the flat disc of the body's
    far end (its centre now, its axis and radius as built); None if band_mm is 0.
    """
    if band_mm <= 0:
        return None
    gdim = jm.mesh.geometry.dim
    x = W.tabulate_dof_coordinates()[:, :gdim]
    far = np.ones(len(x), dtype=bool)
    for body in RUDIMENTS:
        centre = far_end_centre(jm.mesh, jm.facet_tags, body)
        axis, radius = frames0[body].axis, frames0[body].radius_mm
        along = (x - centre) @ axis
        across = np.linalg.norm((x - centre) - np.outer(along, axis), axis=1)
        far &= np.hypot(along, np.maximum(across - radius, 0.0)) > band_mm
    return far


def calibrated_weight(
    cd: dolfinx.fem.Function,
    sigmas: list,
    regime: LoadRegime,
    cell_tags: dolfinx.mesh.MeshTags,
    law: GrowthLawParameters,
    stimulated: np.ndarray | None,
) -> float:
    """The weight w that gives both rudiments together the biological share
    law.biological_share: with B = int |eps_b| and M = int |eps_m| at w = 1 (the run's
    reading of the stimulus, on the nodes that take it), the share is
    B / (B + w M). The floor of inhibition = "stops" is left out: it would
    make the share depend on w, and the run's two readings should share one w.

    Raises:
        GrowthError: on every rank, where the stimulus is nil.
    """
    unit_law = dataclasses.replace(law, weight_per_MPa=1.0, inhibition="resorbs")
    unit = growth_rates(cd, sigmas, regime, unit_law, stimulated)
    mesh = cd.function_space.mesh
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=cell_tags)(tuple(int(b) for b in RUDIMENTS))
    B, M = (
        mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(abs(f) * dx)), op=MPI.SUM)
        for f in (unit.biological, unit.mechanical)
    )
    if not M > 0:
        raise GrowthError(
            "growth.biological_share cannot be met: the first loaded step has no mechanical "
            "stimulus"
        )
    share = law.biological_share
    return B * (1 - share) / (share * M)


@dataclass
class Evaluation:
    """The growth rates of one shape: its poses solved, the density, and the rates
    per unit growth time [1/step]."""

    poses: dict
    cd: dolfinx.fem.Function
    rates: GrowthRates
    contact_s: float


class GrowingJoint:
    """The joint's shape during one sub-step, with the operations that
    growth/integrator.py steps it by (integrator.GrowingShape): its rates
    evaluated (the poses solved, each from its state in `warm`, which the solves
    then update; the first evaluation is the sub-step's start, later ones
    "heun"'s predictors), its growth by a nodal strain increment (grow, warp,
    realign), and its nodes kept and put back.

    Args:
        jm: the joint's mesh, grown in place.
        run: the run.
        phase: the growth step's phase.
        frames0: the rudiments' initial frames.
        rest_approach_mm: how far the realigned distal rudiment stands from touching.
        weight_per_MPa: w as the run has set it so far; None: not yet calibrated
            (or the run's own growth.weight_per_MPa, where it gives no share).
        warm: {pose: the state its last solve ended in}, updated by every evaluation.
        where: names the sub-step in errors.
    """

    def __init__(
        self,
        jm: models.JointMesh,
        run: JointRun,
        phase: LoadPhase,
        frames0: dict,
        rest_approach_mm: float,
        weight_per_MPa: float | None,
        warm: dict[str, ContactState],
        where: str,
    ):
        self.jm, self.run, self.phase, self.frames0 = jm, run, phase, frames0
        self.rest_approach_mm, self.weight_per_MPa = rest_approach_mm, weight_per_MPa
        self.warm, self.where = warm, where
        self.evaluations: list[Evaluation] = []
        self.quality: float | None = None  # the worst mean ratio after the last growth
        self._grown = None

    def evaluate(self) -> Evaluation:
        """The rates of the shape now: its poses solved, each from its state in `warm`
        where it has one, the density and the law's rates per unit growth time; on the
        first loaded evaluation of a run whose share is given, the weight that gives it.

        Raises:
            GrowthError: on every rank, naming the sub-step, from a pose that fails.
        """
        label = f"{self.where} predictor" if self.evaluations else self.where
        run, law = self.run, self.run.growth.law
        poses = {}
        shared = SharedHierarchy() if run.solver.contact.share_prolongators else None
        try:
            for name in self.phase.poses:
                poses[name] = load_pose(
                    self.jm,
                    run.joint,
                    run.joint_at(name),
                    run.loading,
                    run.solver,
                    f"{label} pose {name}",
                    self.warm.get(name),
                    shared=shared,
                )
        except (PoseError, ActiveSetError, KrylovError) as error:
            # Raised on every rank alike (the solvers' tests are on reduced values): the
            # run can stop cleanly, with the steps already written kept.
            raise GrowthError(str(error)) from error
        finally:
            if shared is not None:
                shared.destroy()
        cd = density_field(self.jm, self.frames0, run.growth.density)
        W = cd.function_space
        sigmas = []
        for p in poses.values():
            s = dolfinx.fem.Function(W)
            s.x.array[:] = p.sigma_h
            sigmas.append(s)
        stimulated = stimulated_nodes(self.jm, W, self.frames0, law.support_band_mm)
        regime = LoadRegime.DYNAMIC if self.phase.kind == "dynamic" else LoadRegime.STATIC
        if sigmas and law.biological_share is not None and self.weight_per_MPa is None:
            self.weight_per_MPa = calibrated_weight(
                cd, sigmas, regime, self.jm.cell_tags, law, stimulated
            )
        weight = law.weight_per_MPa if self.weight_per_MPa is None else self.weight_per_MPa
        rates = growth_rates(
            cd, sigmas, regime, dataclasses.replace(law, weight_per_MPa=weight), stimulated
        )
        e = Evaluation(poses, cd, rates, sum(p.timings["solve_s"] for p in poses.values()))
        self.warm.update((n, p.contact_state) for n, p in e.poses.items() if p.contact_state)
        if self._grown is None:
            self._grown = grown_dofs(e.cd.function_space, self.jm.cell_tags)
        self.evaluations.append(e)
        return e

    @staticmethod
    def rate(evaluation: Evaluation) -> np.ndarray:
        """The nodal growth-strain rate of an evaluation [1/step]."""
        return evaluation.rates.strain.x.array

    def advance(self, increment: np.ndarray) -> None:
        """Grow by a nodal strain increment; may raise RetryShorter (inverted cells).

        Raises:
            GrowthError: on every rank, naming the sub-step, if the growth solve fails.
        """
        strain = dolfinx.fem.Function(self.evaluations[0].cd.function_space)
        strain.x.array[:] = increment
        try:
            self.quality = grow(
                self.jm,
                strain,
                self.run.solver.growth,
                load_direction(self.run.joint),
                self.rest_approach_mm,
            )
        except KrylovError as error:
            raise GrowthError(f"{self.where}: growth solve: {error}") from error

    def keep(self) -> np.ndarray:
        return self.jm.mesh.geometry.x.copy()

    def restore(self, x: np.ndarray) -> None:
        self.jm.mesh.geometry.x[:] = x

    def largest(self, values: np.ndarray) -> float:
        """The largest |value| over the grown nodes, on every rank."""
        return largest(values, self._grown, self.jm.mesh.comm)
