"""Growth as an isotropic eigenstrain on the reference configuration.

    sigma = C : (eps(u) - eps_g I),   div sigma = 0,   sigma n = 0 on the boundary

solved in an unconstrained volume (paper section 2.4): no support at all. The
operator is then singular, its kernel the rigid motions of each body; the
right-hand side is orthogonal to them (eps of a rigid motion is zero), so CG
converges with the kernel attached to the matrix (MatSetNullSpace), and the
rigid part of the solution is projected out afterwards. The same modes are
GAMG's near-nullspace. Each grown body has its own modes, so bodies move
independently; cells of other bodies (the capsule) are neither assembled nor
free: their nodes are held at zero, which is exact because they do not grow
and share no nodes with the rudiments.

The singular system converges slowly under CG and algebraic multigrid at
nu = 0.49 (130 iterations at rtol 1e-10 for a 3D joint, 43 % of a sub-step:
docs/benchmarks.md). rigid_modes = "pinned" (the default) holds, per grown body,
a statically determinate set of dofs instead (all components at one vertex,
the components across the line to a second, in 3D one more at a third): the
reactions there vanish, since the right-hand side carries no net force or
moment, so the solution differs from the singular system's by a rigid
motion alone, which the same projection removes. The system is then
definite, and the contact solver's p-multigrid takes it (solvers/linear.py:
Chebyshev-smoothed quadratic level, factorised linear level), in 3D as well as
in 2D: 3-4 times faster than the singular solve under GAMG. "kernel" is the
singular solve with the kernel attached, as before. Where the linear level is
too large to factorise, -growth_mg_coarse_pc_type gamg.

2D is plane strain with the out-of-plane strain equal to eps_g, i.e. the
section thickens with the growth; then sigma = C2 : (eps(u) - eps_g I2) with the
plane-strain C2, and uniform growth is stress-free as in 3D.
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from models.parameters import CARTILAGE, Material
from models.tags import RUDIMENTS
from models.validation import check, choice, number, whole
from solvers import linear
from solvers.elasticity import stress


@dataclass(frozen=True)
class EigenstrainParameters:
    """material: the rudiments' elasticity (cartilage; nu = 0.49 locks P1,
    hence degree 2 by default).
    degree: Lagrange degree of the displacement, >= 1.
    rtol: relative residual tolerance of CG, in (0, 1).
    max_iterations: CG iteration limit, >= 1.
    rigid_modes: how the solve meets the free bodies' rigid motions: "pinned" (held
        at a few dofs, the tuned multigrid, the rigid part projected out) or
        "kernel" (the singular system, PETSc's default GAMG): the module docstring.
    """

    material: Material = CARTILAGE
    degree: int = 2
    rtol: float = 1e-10
    max_iterations: int = 1000
    rigid_modes: str = "pinned"

    def __post_init__(self):
        check("material", self.material, isinstance(self.material, Material), "a models.Material")
        whole("degree", self.degree, 1)
        number("rtol", self.rtol, 0.0, 1.0, low_open=True, high_open=True)
        whole("max_iterations", self.max_iterations, 1)
        choice("rigid_modes", self.rigid_modes, RIGID_MODES)


RIGID_MODES = ("pinned", "kernel")


# The growth solver's defaults; -growth_... options of the user win (solvers/linear.py).
OPTIONS_PREFIX = "growth_"
_OPTIONS = {
    "ksp_type": "cg",
    "pc_type": "gamg",
    # The coarsest level keeps the kernel: a shifted factorisation instead of a zero pivot.
    "mg_coarse_sub_pc_factor_shift_type": "nonzero",
}


def growth_stress(u, eps_g, material: Material):
    """sigma = C : (eps(u) - eps_g I) [MPa], UFL: the elastic law of solvers/elasticity.py
    on the strain less the isotropic growth strain."""
    e = ufl.sym(ufl.grad(u)) - eps_g * ufl.Identity(len(u))
    return stress(e, material.mu_MPa, material.lmbda_MPa)


def rigid_body_modes(V: dolfinx.fem.FunctionSpace, cell_tags, bodies) -> list[dolfinx.fem.Function]:
    """Orthonormal rigid motions of each body, each supported on that body's nodes.

    Args:
        V: the vector displacement space.
        cell_tags: the body tags.
        bodies: the tags of the bodies.

    Returns:
        gdim + rotations functions per body.
    """
    mesh = V.mesh
    gdim = mesh.geometry.dim
    x = V.tabulate_dof_coordinates()[:, :gdim]
    n_owned = V.dofmap.index_map.size_local
    mesh.topology.create_connectivity(cell_tags.dim, cell_tags.dim)
    modes = []
    for body in bodies:
        dofs = dolfinx.fem.locate_dofs_topological(V, cell_tags.dim, cell_tags.find(body))
        owned = dofs[dofs < n_owned]
        # Rotations about the body's centroid keep the modes well conditioned.
        count = mesh.comm.allreduce(len(owned), op=MPI.SUM)
        check(f"nodes of body {int(body)}", count, count > 0, "> 0")
        c = mesh.comm.allreduce(x[owned].sum(axis=0), op=MPI.SUM) / count
        r = x[dofs] - c
        zero = np.zeros(len(dofs))
        fields = [np.tile(e, (len(dofs), 1)) for e in np.eye(gdim)]
        if gdim == 2:
            fields.append(np.column_stack([-r[:, 1], r[:, 0]]))
        else:
            fields += [
                np.column_stack([-r[:, 1], r[:, 0], zero]),
                np.column_stack([zero, -r[:, 2], r[:, 1]]),
                np.column_stack([r[:, 2], zero, -r[:, 0]]),
            ]
        for field in fields:
            m = dolfinx.fem.Function(V)
            m.x.array.reshape(-1, gdim)[dofs] = field
            modes.append(m)
    dolfinx.la.orthonormalize([m.x for m in modes])
    return modes


def _pinned_points(mesh: dolfinx.mesh.Mesh, cell_tags, body: int) -> list:
    """A statically determinate set of dofs of one body, as (point, component): every
    component at the vertex p0 farthest from its centroid, the components other than
    the dominant one of p1 - p0 at the vertex p1 farthest from p0, and in 3D the
    component most normal to the plane of p0, p1 and the vertex p2 farthest from
    their line. Chosen among all the body's vertices, the same on any number of ranks
    (ties go to the smallest coordinates)."""
    comm, gdim, tdim = mesh.comm, mesh.geometry.dim, mesh.topology.dim
    nodes = np.unique(
        dolfinx.mesh.entities_to_geometry(mesh, tdim, cell_tags.find(body), False).ravel()
    )
    x = mesh.geometry.x[nodes[nodes < mesh.geometry.index_map().size_local], :gdim]
    count = comm.allreduce(len(x), op=MPI.SUM)
    centroid = comm.allreduce(x.sum(axis=0), op=MPI.SUM) / count

    def farthest(distance: np.ndarray) -> np.ndarray:
        at = np.flatnonzero(distance == distance.max()) if len(x) else []
        candidates = [c for part in comm.allgather([(distance[i], tuple(x[i])) for i in at])
                      for c in part]
        return np.array(min(candidates, key=lambda c: (-c[0], c[1]))[1])

    p0 = farthest(np.linalg.norm(x - centroid, axis=1))
    p1 = farthest(np.linalg.norm(x - p0, axis=1))
    d1 = p1 - p0
    along = int(np.argmax(np.abs(d1)))
    pins = [(p0, k) for k in range(gdim)] + [(p1, k) for k in range(gdim) if k != along]
    if gdim == 3:
        p2 = farthest(np.linalg.norm(np.cross(x - p0, d1), axis=1))
        pins.append((p2, int(np.argmax(np.abs(np.cross(d1, p2 - p0))))))
    return pins


def _pins(V: dolfinx.fem.FunctionSpace, cell_tags, bodies) -> list:
    """Zero conditions on the pinned dofs of each of `bodies` (_pinned_points)."""
    gdim = V.mesh.geometry.dim
    components = [V.sub(k).collapse()[0] for k in range(gdim)]
    bcs = []
    for body in bodies:
        for point, k in _pinned_points(V.mesh, cell_tags, body):
            dofs = dolfinx.fem.locate_dofs_geometrical(
                (V.sub(k), components[k]),
                lambda y, p=point: np.linalg.norm(y[:gdim].T - p, axis=1) < 1e-12,
            )
            bcs.append(dolfinx.fem.dirichletbc(PETSc.ScalarType(0), dofs[0], V.sub(k)))
    return bcs


class GrowthProblem:
    """The growth displacement of the bodies for a given growth strain.

    mesh, cell_tags: the joint mesh and its body tags, one tag on every local
    cell, ghosts included (as dolfinx.io.gmshio gives them); eps_g: the growth
    strain, a scalar field (P1 in the simulator), read on the grown bodies
    only; bodies: the tags of the grown bodies; params: the material and the
    solver's tolerances; prefix: the public PETSc options prefix of the
    solver, under which it can be tuned from the command line.
    """

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        cell_tags: dolfinx.mesh.MeshTags,
        eps_g: dolfinx.fem.Function,
        bodies=RUDIMENTS,
        params: EigenstrainParameters = EigenstrainParameters(),
        prefix: str = OPTIONS_PREFIX,
    ):
        gdim, tdim = mesh.geometry.dim, mesh.topology.dim
        self.V = dolfinx.fem.functionspace(mesh, ("Lagrange", params.degree, (gdim,)))
        self.u = dolfinx.fem.Function(self.V, name="growth_displacement")
        grown = tuple(int(b) for b in bodies)
        mesh.topology.create_connectivity(tdim, tdim)  # locate_dofs_topological on cells needs it

        dx = ufl.Measure("dx", domain=mesh, subdomain_data=cell_tags)(grown)
        u, v = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
        eps = ufl.sym(ufl.grad(v))
        F = ufl.inner(growth_stress(u, eps_g, params.material), eps) * dx
        a, L = dolfinx.fem.form(ufl.lhs(F)), dolfinx.fem.form(ufl.rhs(F))

        # Nodes of the other bodies are held at zero; they must share none with the grown ones.
        n_cells = (
            mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
        )
        tagged = np.unique(cell_tags.indices).size
        check("cells with a body tag", tagged, tagged == n_cells, f"all {n_cells} local cells")
        in_grown = np.isin(np.arange(n_cells), np.concatenate([cell_tags.find(b) for b in grown]))
        other = dolfinx.fem.locate_dofs_topological(self.V, tdim, np.flatnonzero(~in_grown))
        mine = dolfinx.fem.locate_dofs_topological(self.V, tdim, np.flatnonzero(in_grown))
        shared = mesh.comm.allreduce(np.intersect1d(other, mine).size, op=MPI.SUM)
        check("nodes shared by grown and other bodies", shared, shared == 0, "0")
        bcs = [dolfinx.fem.dirichletbc(np.zeros(gdim), other, self.V)]
        pinned = params.rigid_modes == "pinned"
        if pinned:
            bcs += _pins(self.V, cell_tags, grown)

        # Held nodes lie in no assembled cell: their diagonal must be added to the pattern.
        pattern = dolfinx.fem.create_sparsity_pattern(a)
        pattern.insert_diagonal(other)
        pattern.finalize()
        self.A = dolfinx.cpp.la.petsc.create_matrix(mesh.comm, pattern)
        dolfinx.fem.petsc.assemble_matrix(self.A, a, bcs=bcs)
        self.A.assemble()
        self.b = dolfinx.fem.petsc.assemble_vector(L)
        dolfinx.fem.petsc.apply_lifting(self.b, [a], [bcs])
        self.b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)

        # The PETSc vectors wrap the modes' arrays: keep the modes alive.
        self._modes = rigid_body_modes(self.V, cell_tags, grown)
        self.nullspace = PETSc.NullSpace().create(
            vectors=[m.x.petsc_vec for m in self._modes], comm=mesh.comm
        )
        self.A.setNearNullSpace(self.nullspace)
        # Exactly orthogonal in exact arithmetic; this removes the round-off (before the
        # held and pinned rows take their values).
        self.nullspace.remove(self.b)
        dolfinx.fem.petsc.set_bc(self.b, bcs)

        if pinned:
            self.ksp = linear.create_ksp(
                mesh.comm,
                self.A,
                linear.LinearSolverParameters(
                    # p-multigrid in 3D too: on a 3D hinge 44 iterations and 8.5 s against
                    # GAMG's 94-132 and 25-31 s, however tuned (docs/benchmarks.md).
                    method="pmg" if params.degree >= 2 else "gamg",
                    rtol=params.rtol,
                    max_iterations=params.max_iterations,
                    options_prefix=prefix,
                ),
                self.V,
            )
        else:
            self.A.setNullSpace(self.nullspace)
            self.ksp = PETSc.KSP().create(mesh.comm)
            linear.set_options(
                self.ksp,
                prefix,
                dict(_OPTIONS, ksp_rtol=params.rtol, ksp_max_it=params.max_iterations),
            )
            self.ksp.setOperators(self.A)
            self.ksp.setFromOptions()

    def destroy(self) -> None:
        """Free the PETSc objects now (in parallel petsc4py defers it)."""
        linear.destroy(self.ksp)
        for obj in (self.A, self.b, self.nullspace):
            obj.destroy()

    def solve(self) -> dolfinx.fem.Function:
        """The growth displacement [mm], with no rigid part (Euclidean dof inner product)."""
        linear.solve(self.ksp, self.b, self.u.x.petsc_vec)
        self.nullspace.remove(self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        return self.u
