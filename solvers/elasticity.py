"""Linear isotropic elasticity of several bodies in one mesh.

Quadratic displacement: at nu = 0.49 (lambda/mu ~ 49) linear tetrahedra lock,
P2 does not noticeably. In 2D the state is plane strain, so the out-of-plane
stress lambda div(u) enters tr(sigma).
"""

import numpy as np
import ufl
from dolfinx import fem, la
from petsc4py import PETSc

# One definition of the materials, with the geometry's defaults.
from models.parameters import CAPSULE_TISSUE as CAPSULE  # noqa: F401
from models.parameters import CARTILAGE, Material  # noqa: F401


def displacement_space(mesh, degree=2):
    return fem.functionspace(mesh, ("Lagrange", degree, (mesh.geometry.dim,)))


def cellwise(mesh, cell_tags, materials, value):
    """DG0 field of value(material) over the cells tagged with each material's tag."""
    Q = fem.functionspace(mesh, ("DG", 0))
    field = fem.Function(Q)
    for tag, material in materials.items():
        field.x.array[cell_tags.find(int(tag))] = value(material)
    field.x.scatter_forward()
    return field


class Elasticity:
    """Constitutive law and bilinear form of all bodies in the mesh."""

    def __init__(self, V, cell_tags, materials):
        self.V = V
        mesh = V.mesh
        self.lmbda = cellwise(mesh, cell_tags, materials, lambda m: m.lmbda_MPa)
        self.mu = cellwise(mesh, cell_tags, materials, lambda m: m.mu_MPa)
        self.young = cellwise(mesh, cell_tags, materials, lambda m: m.E_MPa)
        u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
        self.bilinear = ufl.inner(self.sigma(u), self.epsilon(v)) * ufl.dx  # UFL, for dolfinx's own solvers
        self.a = fem.form(self.bilinear)

    @staticmethod
    def epsilon(u):
        return ufl.sym(ufl.grad(u))

    def sigma(self, u):
        eps = self.epsilon(u)
        return 2 * self.mu * eps + self.lmbda * ufl.tr(eps) * ufl.Identity(len(u))

    def hydrostatic(self, u):
        """tr(sigma)/3, tension positive; (3 lambda + 2 mu)/3 div u in 3D and plane strain alike."""
        return (self.lmbda + 2 * self.mu / 3) * ufl.div(u)

    def internal_force(self, u):
        """The form of K u, for reactions: its value at a clamped dof is the support force."""
        return fem.form(ufl.inner(self.sigma(u), self.epsilon(ufl.TestFunction(self.V))) * ufl.dx)


def rigid_body_modes(V):
    """Translations and infinitesimal rotations at the dof coordinates, orthonormalised.

    Restricted to any aggregate of one body they are that body's rigid modes,
    which is what GAMG needs, so one set serves all disconnected bodies.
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
    vecs = [PETSc.Vec().createWithArray(m.array[: n_local * bs], bsize=bs, comm=V.mesh.comm) for m in modes]
    return PETSc.NullSpace().create(vectors=vecs, comm=V.mesh.comm), modes


def dirichlet(V, facet_tags, tag, value):
    """Displacement `value` (a gdim vector) on all facets with `tag`."""
    fdim = V.mesh.topology.dim - 1
    dofs = fem.locate_dofs_topological(V, fdim, facet_tags.find(int(tag)))
    return fem.dirichletbc(np.asarray(value, dtype=PETSc.ScalarType), dofs, V)
