"""Linear isotropic elasticity of several bodies in one mesh.

Quadratic displacement: at nu = 0.49 (lambda/mu ~ 49) linear tetrahedra lock,
P2 does not noticeably. In 2D the state is plane strain, so the out-of-plane
stress lambda div(u) enters tr(sigma).
"""

from __future__ import annotations

from typing import Callable

import dolfinx
import numpy as np
import ufl
from dolfinx import fem, la
from petsc4py import PETSc

# One definition of the materials, with the geometry's defaults.
from models.parameters import CAPSULE_TISSUE as CAPSULE  # noqa: F401
from models.parameters import CARTILAGE, Material  # noqa: F401


def stress(
    eps: ufl.core.expr.Expr, mu: float | ufl.core.expr.Expr, lmbda: float | ufl.core.expr.Expr
) -> ufl.core.expr.Expr:
    """The isotropic linear law, sigma = 2 mu eps + lmbda tr(eps) I, in UFL.

    The one definition of it: the contact problem (Elasticity) and the growth
    eigenstrain (growth/eigenstrain.py, eps = eps(u) - eps_g I) both use it.

    Args:
        eps: the elastic strain, a square UFL tensor.
        mu, lmbda: the Lame parameters (MPa): numbers, Constants or DG0 fields.

    Returns:
        sigma (MPa), UFL.
    """
    return 2 * mu * eps + lmbda * ufl.tr(eps) * ufl.Identity(eps.ufl_shape[0])


def displacement_space(mesh: dolfinx.mesh.Mesh, degree: int = 2) -> fem.FunctionSpace:
    """The vector Lagrange space of the displacement, of `degree`."""
    return fem.functionspace(mesh, ("Lagrange", degree, (mesh.geometry.dim,)))


def cellwise(
    mesh: dolfinx.mesh.Mesh,
    cell_tags: dolfinx.mesh.MeshTags,
    materials: dict,
    value: Callable[[Material], float],
) -> fem.Function:
    """DG0 field of value(material) over the cells tagged with each material's tag.

    Args:
        materials: {cell tag: Material}.
        value: Material -> float.
    """
    Q = fem.functionspace(mesh, ("DG", 0))
    field = fem.Function(Q)
    for tag, material in materials.items():
        field.x.array[cell_tags.find(int(tag))] = value(material)
    field.x.scatter_forward()
    return field


class Elasticity:
    """Constitutive law and bilinear form of all bodies in the mesh."""

    def __init__(self, V: fem.FunctionSpace, cell_tags: dolfinx.mesh.MeshTags, materials: dict):
        self.V = V
        mesh = V.mesh
        self.lmbda = cellwise(mesh, cell_tags, materials, lambda m: m.lmbda_MPa)
        self.mu = cellwise(mesh, cell_tags, materials, lambda m: m.mu_MPa)
        self.young = cellwise(mesh, cell_tags, materials, lambda m: m.E_MPa)
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        self.bilinear = (
            ufl.inner(self.sigma(u), self.epsilon(v)) * ufl.dx
        )  # UFL, for dolfinx's own solvers
        self.a = fem.form(self.bilinear)

    @staticmethod
    def epsilon(u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
        """The small strain sym(grad u)."""
        return ufl.sym(ufl.grad(u))

    def sigma(self, u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
        """The stress of the displacement u (the bodies' own law, solvers.elasticity.stress)."""
        return stress(self.epsilon(u), self.mu, self.lmbda)

    def hydrostatic(self, u: ufl.core.expr.Expr) -> ufl.core.expr.Expr:
        """tr(sigma)/3, tension positive; (3 lambda + 2 mu)/3 div u in 3D and plane strain alike."""
        return (self.lmbda + 2 * self.mu / 3) * ufl.div(u)

    def internal_force(self, u: fem.Function) -> fem.Form:
        """The form of K u, for reactions: its value at a clamped dof is the support force."""
        return fem.form(ufl.inner(self.sigma(u), self.epsilon(ufl.TestFunction(self.V))) * ufl.dx)


def rigid_body_modes(V: fem.FunctionSpace) -> tuple[PETSc.NullSpace, list]:
    """Translations and infinitesimal rotations at the dof coordinates, orthonormalised.

    Restricted to any aggregate of one body they are that body's rigid modes,
    which is what GAMG needs, so one set serves all disconnected bodies.

    Returns:
        The PETSc null space, and the dolfinx vectors whose arrays it wraps (keep them alive).
    """
    gdim = V.mesh.geometry.dim
    n_rot = 1 if gdim == 2 else 3
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    n_local = imap.size_local
    x = V.tabulate_dof_coordinates()[:n_local]
    modes = [la.vector(imap, bs=bs, dtype=PETSc.ScalarType) for _ in range(gdim + n_rot)]
    arrays = [m.array[: n_local * bs].reshape(n_local, bs) for m in modes]
    for i in range(gdim):
        arrays[i][:, i] = 1.0
    rotations = [(0, 1)] if gdim == 2 else [(0, 1), (1, 2), (2, 0)]
    for k, (i, j) in enumerate(rotations):
        arrays[gdim + k][:, i] = -x[:, j]
        arrays[gdim + k][:, j] = x[:, i]
    la.orthonormalize(modes)
    vecs = [
        PETSc.Vec().createWithArray(m.array[: n_local * bs], bsize=bs, comm=V.mesh.comm)
        for m in modes
    ]
    return PETSc.NullSpace().create(vectors=vecs, comm=V.mesh.comm), modes


def dirichlet(
    V: fem.FunctionSpace, facet_tags: dolfinx.mesh.MeshTags, tag: int, value: np.ndarray
) -> fem.DirichletBC:
    """Displacement `value` (a gdim vector) on all facets with `tag`."""
    fdim = V.mesh.topology.dim - 1
    dofs = fem.locate_dofs_topological(V, fdim, facet_tags.find(int(tag)))
    return fem.dirichletbc(np.asarray(value, dtype=PETSc.ScalarType), dofs, V)
