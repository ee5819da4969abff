"""The growth of one sub-step (docs/model.md section 4, items 2-5): from the
chondrocyte density and the poses' sigma_h to the grown, realigned mesh.

It comes in two halves, because a run writes the sub-step's fields between
them, on the mesh the rates were computed on:

1. `rates_within_bound`: the growth rates per node (growth/law.py), and the
   largest nodal growth-strain increment, which must stay under a bound: the
   eigenstrain is a small-strain, linear one, and the rates are frozen over
   the sub-step, so a large increment gives a shape that depends on how the
   step was cut;
2. `grow`: the growth displacement of the free rudiments for that strain
   (growth/eigenstrain.py), the mesh moved by it (growth/warp.py), the
   rudiments put back in their loading place (growth/realign.py), and the
   worst mean-ratio quality of the cells against their orientation before the
   warp, which must stay positive.

Whether to remesh, and the run's own words for what stops it, are the
driver's (runs/simulate.py): here a stop is a GrowthStepError carrying its
numbers, raised on every rank alike.
"""

from __future__ import annotations

import dolfinx
import numpy as np
from mpi4py import MPI

import models
from growth.eigenstrain import EigenstrainParameters, GrowthProblem
from growth.law import GrowthLawParameters, GrowthRates, Phase, growth_rates
from growth.realign import realign
from growth.warp import mean_ratio, orientation, warp
from models.tags import RUDIMENTS


class GrowthStepError(RuntimeError):
    """A sub-step that cannot grow; raised on every rank alike."""


class IncrementAboveBound(GrowthStepError):
    """The largest nodal growth-strain increment `increment` is above `bound`."""

    def __init__(self, increment: float, bound: float):
        super().__init__(
            f"the largest nodal growth-strain increment is {increment:.3g}, above {bound}"
        )
        self.increment, self.bound = increment, bound


class InvertedCells(GrowthStepError):
    """The warp turned `inverted` cells inside out."""

    def __init__(self, inverted: int):
        super().__init__(f"the growth inverted {inverted} cells")
        self.inverted = inverted


def largest_increment(strain: dolfinx.fem.Function, cell_tags: dolfinx.mesh.MeshTags) -> float:
    """max |eps_g| over the rudiments' nodes, on every rank."""
    mesh = strain.function_space.mesh
    dofs = np.unique(
        np.concatenate(
            [strain.function_space.dofmap.list[cell_tags.find(int(b))].ravel() for b in RUDIMENTS]
        )
    )
    local = float(np.abs(strain.x.array[dofs]).max(initial=0.0))
    return mesh.comm.allreduce(local, op=MPI.MAX)


def rates_within_bound(
    cd: dolfinx.fem.Function,
    sigmas: list,
    phase: Phase,
    law: GrowthLawParameters,
    stimulated: np.ndarray | None,
    cell_tags: dolfinx.mesh.MeshTags,
    max_increment: float,
) -> tuple[GrowthRates, float]:
    """The sub-step's growth rates, and its largest nodal growth-strain increment.

    Args:
        cd: the chondrocyte density, P1.
        sigmas: the sigma_h of the sub-step's poses in the space of cd (none: unloaded).
        phase: static or dynamic.
        law: the weight, the growth time of the sub-step and the reading of the stimulus.
        stimulated: per node of cd's space, whether it takes the stimulus; None: every node.
        cell_tags: the bodies' tags, for the rudiments' nodes.
        max_increment: the bound on the increment.

    Returns:
        The rates (growth_rates) and the increment, max |eps_g| over the rudiments.

    Raises:
        IncrementAboveBound: on every rank, if the increment is above `max_increment`.
    """
    rates = growth_rates(cd, sigmas, phase, law, stimulated)
    increment = largest_increment(rates.strain, cell_tags)
    if increment > max_increment:
        raise IncrementAboveBound(increment, max_increment)
    return rates, increment


def grow(
    jm: models.JointMesh,
    strain: dolfinx.fem.Function,
    params: EigenstrainParameters,
    rest_direction: np.ndarray,
    rest_approach_mm: float,
) -> float:
    """Grow the rudiments of `jm` by `strain`, in place, and realign them (collective).

    Args:
        jm: the joint's mesh, rudiments only, in the start pose; its geometry is moved.
        strain: the growth strain eps_g, P1 (GrowthRates.strain).
        params: the eigenstrain problem's material and solver.
        rest_direction: the load direction of the rest pose, along which the distal
            rudiment is put back.
        rest_approach_mm: how far it then stands from touching the proximal one.

    Returns:
        The worst mean-ratio quality of the grown mesh's cells, on every rank.

    Raises:
        solvers.linear.KrylovError: on every rank, if the growth solve fails.
        InvertedCells: on every rank, if the warp inverted any cell.
    """
    mesh = jm.mesh
    problem = GrowthProblem(mesh, jm.cell_tags, strain, bodies=RUDIMENTS, params=params)
    try:
        u = problem.solve()
    finally:
        problem.destroy()
    reference = mesh.geometry.x.copy()
    reference_orientation = orientation(mesh)
    warp(mesh, u)
    realign(mesh, jm.cell_tags, jm.facet_tags, reference, rest_direction, rest_approach_mm)
    quality_now = mean_ratio(mesh, reference_orientation)
    worst = mesh.comm.allreduce(float(quality_now.min(initial=1.0)), op=MPI.MIN)
    if worst <= 0:
        inverted = mesh.comm.allreduce(int(np.count_nonzero(quality_now <= 0)), op=MPI.SUM)
        raise InvertedCells(inverted)
    return worst
