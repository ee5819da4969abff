"""The stimulus a cell senses, averaged over a length: a Helmholtz filter.

With `growth.stimulus_length_mm` = l > 0 the nodal stimulus s (the mean over
the poses of sigma_h) is replaced by the s~ that solves, on each rudiment,

    s~ - l^2 div grad s~ = s,    grad s~ . n = 0 on its surface,

in weak form int (s~ v + l^2 grad s~ . grad v) = int s v over P1. A Fourier
mode of wavenumber k is damped by 1 / (1 + l^2 k^2): features much wider than
l pass, features narrower are averaged out, and the integral of s is kept
(v = 1). The paper takes sigma_h at the nodes of its own mesh, so whatever
its mesh averaged over is the length of its stimulus; in the 3D dynamic
phase a pressed spot grows, protrudes and draws the next press onto fewer
nodes, down to the mesh's size (docs/convergence-3d.md), and an explicit
length makes that size the model's, not the mesh's. The bodies share no
nodes, so one solve over the mesh filters each body on its own.
"""

from __future__ import annotations

import dolfinx
import ufl
from dolfinx import fem
from dolfinx.fem import petsc
from petsc4py import PETSc

from solvers import linear


def smoothed(
    field: dolfinx.fem.Function, length_mm: float, rtol: float = 1e-10
) -> dolfinx.fem.Function:
    """The field averaged over `length_mm` (a new Function on its space).

    Args:
        field: a nodal P1 field (the stimulus, MPa).
        length_mm: the filter length l [mm], > 0.
        rtol: the relative tolerance of the CG solve.

    Returns:
        s~, with the integral of `field`.

    Raises:
        linear.KrylovError: the solve stopped short of rtol, with its residual.
    """
    V = field.function_space
    s, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    ell2 = fem.Constant(V.mesh, PETSc.ScalarType(length_mm**2))
    A = petsc.assemble_matrix(
        fem.form((s * v + ell2 * ufl.inner(ufl.grad(s), ufl.grad(v))) * ufl.dx)
    )
    A.assemble()
    b = petsc.assemble_vector(fem.form(field * v * ufl.dx))
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    out = fem.Function(V, name=field.name)
    # M + l^2 K is SPD and, for l of a few elements, well conditioned: Jacobi-CG.
    ksp = PETSc.KSP().create(V.mesh.comm)
    try:
        ksp.setOperators(A)
        ksp.setType("cg")
        ksp.getPC().setType("jacobi")
        ksp.setTolerances(rtol=rtol, atol=0.0, max_it=2000)
        try:
            linear.solve(ksp, b, out.x.petsc_vec)
        except linear.KrylovError as error:
            raise linear.KrylovError(
                f"stimulus filter (growth.stimulus_length_mm = {length_mm:g}): {error}"
            ) from None
    finally:
        for obj in (ksp, A, b):
            obj.destroy()
    out.x.scatter_forward()
    return out
