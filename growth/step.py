"""The growth of one sub-step (docs/model.md section 4, items 3-5): the grown,
realigned mesh for a nodal growth strain.

`grow` takes the growth displacement of the free rudiments for the strain
(growth/eigenstrain.py), moves the mesh by it (growth/warp.py), puts the
rudiments back in their loading place (growth/realign.py), and measures the
worst mean-ratio quality of the cells against their orientation before the
warp, which must stay positive. Which strain a sub-step grows by, and how
long it is, is the time stepping's (growth/integrator.py); the bound on a
sub-step's increment is measured with `largest` over the rudiments' nodes.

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
from growth.integrator import RetryShorter
from growth.realign import realign
from growth.warp import mean_ratio, orientation, warp
from models.tags import RUDIMENTS


class GrowthStepError(RuntimeError):
    """A sub-step that cannot grow; raised on every rank alike."""


class InvertedCells(GrowthStepError, RetryShorter):
    """The warp turned `inverted` cells inside out: a shorter sub-step grows less."""

    def __init__(self, inverted: int):
        super().__init__(f"the growth inverted {inverted} cells")
        self.inverted = inverted


def grown_dofs(W: dolfinx.fem.FunctionSpace, cell_tags: dolfinx.mesh.MeshTags) -> np.ndarray:
    """The local dofs of W (ghosts included) in the rudiments' cells."""
    return np.unique(
        np.concatenate([W.dofmap.list[cell_tags.find(int(b))].ravel() for b in RUDIMENTS])
    )


def largest(values: np.ndarray, dofs: np.ndarray, comm: MPI.Comm) -> float:
    """max |values| over `dofs` of a nodal array, on every rank."""
    return comm.allreduce(float(np.abs(values[dofs]).max(initial=0.0)), op=MPI.MAX)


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
