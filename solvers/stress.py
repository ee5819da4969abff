"""Hydrostatic stress as a smooth nodal P1 field (L2 projection).

The bodies share no nodes, so the projection onto P1 over the whole mesh is
the projection onto each body separately.
"""

from __future__ import annotations

import numpy as np
import ufl
from dolfinx import fem
from dolfinx.fem import petsc
from mpi4py import MPI
from petsc4py import PETSc

from models.parallel import owned


class HydrostaticStress:
    """sigma_h = tr(sigma)/3, tension positive, projected onto P1."""

    def __init__(self, elasticity, u: fem.Function, rtol: float = 1e-12):
        mesh = u.function_space.mesh
        self.W = fem.functionspace(mesh, ("Lagrange", 1))
        p, q = ufl.TrialFunction(self.W), ufl.TestFunction(self.W)
        self.field = fem.Function(self.W, name="sigma_h")
        self.M = petsc.assemble_matrix(fem.form(p * q * ufl.dx))
        self.M.assemble()
        self.L = fem.form(elasticity.hydrostatic(u) * q * ufl.dx)
        self.b = petsc.create_vector(self.L)
        # The P1 mass matrix has condition number O(1): Jacobi-CG needs ~30 iterations.
        self.ksp = PETSc.KSP().create(mesh.comm)
        self.ksp.setOperators(self.M)
        self.ksp.setType("cg")
        self.ksp.getPC().setType("jacobi")
        self.ksp.setTolerances(rtol=rtol)

    def destroy(self) -> None:
        for obj in (self.ksp, self.M, self.b):
            obj.destroy()

    def project(self) -> fem.Function:
        """sigma_h of the current u, at the P1 nodes (the same Function each call)."""
        with self.b.localForm() as local:
            local.set(0.0)
        petsc.assemble_vector(self.b, self.L)
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        self.ksp.solve(self.b, self.field.x.petsc_vec)
        self.field.x.scatter_forward()
        return self.field


def extremes(field: fem.Function, cells: np.ndarray | None = None) -> tuple[float, float]:
    """(min, max) of a nodal field over all ranks, optionally over the nodes of some cells."""
    W = field.function_space
    values = field.x.array[: W.dofmap.index_map.size_local]
    if cells is not None:
        values = field.x.array[owned(W.dofmap.list[cells].ravel(), W.dofmap.index_map)]
    comm = W.mesh.comm
    lo = comm.allreduce(values.min(initial=float("inf")), op=MPI.MIN)
    hi = comm.allreduce(values.max(initial=float("-inf")), op=MPI.MAX)
    return lo, hi
