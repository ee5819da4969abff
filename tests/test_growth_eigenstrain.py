"""Growth eigenstrain on free bodies: closed forms, no support, independence."""

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from growth.eigenstrain import EigenstrainParameters, GrowthProblem, growth_stress
from test_growth_meshes import SPACING, blocks

PARAMS = EigenstrainParameters()
MESH_SIZE = {2: 6, 3: 3}


def growth_strain(mesh, tags, per_body):
    """P1 growth strain, per_body[b](x) on the nodes of body b (x: (3, n) points)."""
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    eps_g = dolfinx.fem.Function(V)
    x = V.tabulate_dof_coordinates().T
    for body, f in per_body.items():
        dofs = dolfinx.fem.locate_dofs_topological(V, mesh.topology.dim, tags.find(body))
        eps_g.x.array[dofs] = f(x[:, dofs])
    return eps_g


def body_nodes(u, tags, body):
    """Owned nodes of a body: their coordinates (n, gdim) and displacements (n, gdim)."""
    V = u.function_space
    gdim = V.mesh.geometry.dim
    dofs = dolfinx.fem.locate_dofs_topological(V, V.mesh.topology.dim, tags.find(body))
    dofs = dofs[dofs < V.dofmap.index_map.size_local]
    return V.tabulate_dof_coordinates()[dofs, :gdim], u.x.array.reshape(-1, gdim)[dofs]


def rigid_fit(comm, x, d):
    """(max |rigid part|, max |d - rigid part|) over all ranks, with the rigid
    part of d its least-squares fit by a rigid motion."""
    n, gdim = x.shape
    # Rigid motion at a node: B(x) c, with B (gdim, modes).
    if gdim == 2:
        B = np.zeros((n, 2, 3))
        B[:, 0, 0] = B[:, 1, 1] = 1
        B[:, 0, 2], B[:, 1, 2] = -x[:, 1], x[:, 0]
    else:
        B = np.zeros((n, 3, 6))
        B[:, :, :3] = np.eye(3)
        for k, (i, j) in enumerate([(0, 1), (1, 2), (2, 0)]):
            B[:, i, 3 + k], B[:, j, 3 + k] = -x[:, j], x[:, i]
    BtB = comm.allreduce(np.einsum("nim,nik->mk", B, B), op=MPI.SUM)
    Btd = comm.allreduce(np.einsum("nim,ni->m", B, d), op=MPI.SUM)
    rigid = B @ np.linalg.solve(BtB, Btd)
    return tuple(comm.allreduce(np.abs(f).max(initial=0.0), op=MPI.MAX) for f in (rigid, d - rigid))


def integral(mesh, expr):
    return mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(expr)), op=MPI.SUM)


def relative_stress(u, eps_g, tags, body, eg_scale):
    """L2 norm of sigma on a body over that of C : (eg_scale I)."""
    mesh = u.function_space.mesh
    gdim = mesh.geometry.dim
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=tags)(body)
    s = growth_stress(u, eps_g, PARAMS.material)
    material = PARAMS.material
    reference = (gdim * material.lmbda_MPa + 2 * material.mu_MPa) * eg_scale * np.sqrt(gdim)
    return np.sqrt(integral(mesh, ufl.inner(s, s) * dx) / integral(mesh, 1.0 * dx)) / reference


@pytest.mark.parametrize("dim", [2, 3])
def test_uniform_growth_is_a_stress_free_uniform_expansion(comm, dim):
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim])
    eg = {1: 0.01, 2: 0.03}  # two bodies, each expanding about its own point
    eps_g = growth_strain(
        mesh, tags, {b: (lambda x, e=e: np.full(x.shape[1], e)) for b, e in eg.items()}
    )
    problem = GrowthProblem(mesh, tags, eps_g)
    u = problem.solve()
    for body, e in eg.items():
        x, d = body_nodes(u, tags, body)
        misfit = rigid_fit(comm, x, d - e * x)[1]
        assert misfit < 1e-7 * e, f"body {body}: misfit {misfit:.2e}"
        assert relative_stress(u, eps_g, tags, body, e) < 1e-7


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_growth_is_compatible_and_stress_free(comm, dim):
    """eps_g = a + g.x is compatible: u = (a + g.x) x - |x|^2 g / 2 up to a rigid motion."""
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim])
    a, g = 0.01, np.array([0.02, -0.01, 0.015])[:dim]
    eps_g = growth_strain(mesh, tags, {1: lambda x: a + g @ x[:dim]})
    u = GrowthProblem(mesh, tags, eps_g, bodies=(1,)).solve()
    x, d = body_nodes(u, tags, 1)
    f = a + x @ g
    expected = f[:, None] * x - 0.5 * np.sum(x**2, axis=1)[:, None] * g
    assert rigid_fit(comm, x, d - expected)[1] < 1e-7 * a
    assert relative_stress(u, eps_g, tags, 1, a) < 1e-7


def quadratic(x):
    return 0.01 + 0.03 * x[1] ** 2 + 0.02 * x[0] * x[1]


def moments(x, f):
    """Moments x × f of nodal forces f at points x, (n, 1) in 2D, (n, 3) in 3D."""
    if x.shape[1] == 2:
        return (x[:, 0] * f[:, 1] - x[:, 1] * f[:, 0])[:, None]
    return np.cross(x, f)


@pytest.mark.parametrize("dim", [2, 3])
def test_non_uniform_growth_has_no_support(comm, dim):
    """An incompatible eps_g stresses the bodies, yet nothing holds them. The
    nodal reactions r = A u - b, assembled without any constraint, are what a
    support would exert: they vanish at every node, so their net force and
    moment on each body vanish; the boundary traction has zero net force; the
    solution has no rigid part."""
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim])
    eps_g = growth_strain(mesh, tags, {1: quadratic, 2: quadratic})
    u = GrowthProblem(mesh, tags, eps_g).solve()
    assert relative_stress(u, eps_g, tags, 1, 0.01) > 1e-3  # really incompatible

    V = u.function_space
    v = ufl.TestFunction(V)
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=tags)((1, 2))
    sigma = growth_stress(u, eps_g, PARAMS.material)

    def nodal(form):
        vec = dolfinx.fem.Function(V)
        dolfinx.fem.petsc.assemble_vector(vec.x.petsc_vec, dolfinx.fem.form(form))
        vec.x.scatter_reverse(dolfinx.la.InsertMode.add)
        vec.x.scatter_forward()
        return vec

    reaction = nodal(ufl.inner(sigma, ufl.sym(ufl.grad(v))) * dx)
    # C : (eps_g I) = (dim lambda + 2 mu) eps_g I, tested against eps(v)
    load = nodal(
        (dim * PARAMS.material.lmbda_MPa + 2 * PARAMS.material.mu_MPa) * eps_g * ufl.div(v) * dx
    )
    for body in (1, 2):
        x, r = body_nodes(reaction, tags, body)
        b = body_nodes(load, tags, body)[1]
        c = np.array([0.5 + SPACING * (body - 1), 0.5, 0.5][:dim])
        total = comm.allreduce(np.abs(b).sum(), op=MPI.SUM)  # the eigenstrain's nodal forces
        worst = comm.allreduce(np.abs(r).max(initial=0.0), op=MPI.MAX)
        force = comm.allreduce(r.sum(axis=0), op=MPI.SUM)
        moment = comm.allreduce(moments(x - c, r).sum(axis=0), op=MPI.SUM)
        assert worst < 1e-8 * comm.allreduce(np.abs(b).max(initial=0.0), op=MPI.MAX)
        assert np.abs(force).max() < 1e-9 * total and np.abs(moment).max() < 1e-9 * total

        chi = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("DG", 0)))
        chi.x.array[tags.find(body)] = 1.0
        t = sigma * ufl.FacetNormal(mesh)
        traction = [integral(mesh, chi * t[i] * ufl.ds) for i in range(dim)]
        assert np.abs(traction).max() < 1e-6 * integral(
            mesh, chi * ufl.sqrt(ufl.dot(t, t)) * ufl.ds
        )

        rigid, deformation = rigid_fit(comm, *body_nodes(u, tags, body))
        assert rigid < 1e-10 * deformation


@pytest.mark.parametrize("dim", [2, 3])
def test_pinned_rigid_modes_give_the_singular_solve_s_displacement(comm, dim):
    """rigid_modes = "pinned" (a statically determinate set of dofs held per body,
    the tuned multigrid, the rigid part projected out) against "kernel" (the
    singular system): the same displacement, to the solvers' tolerance (rtol 1e-10:
    measured 2.7e-9 and 6.4e-9 of the largest displacement in 2D and 3D); the test
    above finds no reaction at any node with the pins."""
    import dataclasses

    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim])
    eps_g = growth_strain(mesh, tags, {1: quadratic, 2: lambda x: 0.02 + 0.01 * x[0]})
    u = {}
    for way in ("pinned", "kernel"):
        problem = GrowthProblem(
            mesh, tags, eps_g, params=dataclasses.replace(PARAMS, rigid_modes=way)
        )
        u[way] = problem.solve().x.array.copy()
        problem.destroy()
    scale = comm.allreduce(np.abs(u["kernel"]).max(), op=MPI.MAX)
    gap = comm.allreduce(np.abs(u["pinned"] - u["kernel"]).max(), op=MPI.MAX)
    assert gap < 1e-7 * scale


@pytest.mark.parametrize("dim", [2, 3])
def test_bodies_grow_independently_and_the_capsule_not_at_all(comm, dim):
    """Proximal grows, distal does not, a capsule (tag 3) is given a growth
    strain that must be ignored: only the proximal block moves."""
    mesh, tags = blocks(comm, dim, n=MESH_SIZE[dim], count=3)
    eps_g = growth_strain(mesh, tags, {1: quadratic, 3: lambda x: np.full(x.shape[1], 0.05)})
    u = GrowthProblem(mesh, tags, eps_g).solve()
    alone_mesh, alone_tags = blocks(comm, dim, n=MESH_SIZE[dim], count=1)
    alone = GrowthProblem(
        alone_mesh, alone_tags, growth_strain(alone_mesh, alone_tags, {1: quadratic}), bodies=(1,)
    ).solve()
    u_max = comm.allreduce(np.abs(body_nodes(u, tags, 1)[1]).max(initial=0.0), op=MPI.MAX)
    for body in (2, 3):
        assert (
            comm.allreduce(np.abs(body_nodes(u, tags, body)[1]).max(initial=0.0), op=MPI.MAX)
            < 1e-10 * u_max
        )
    # The proximal block moves exactly as when it is alone.
    norms = [
        integral(m, ufl.inner(w, w) * ufl.Measure("dx", domain=m, subdomain_data=t)(1))
        for m, t, w in ((mesh, tags, u), (alone_mesh, alone_tags, alone))
    ]
    assert norms[0] == pytest.approx(norms[1], rel=1e-8)


def test_shared_nodes_are_refused(comm):
    """A capsule tag on part of a rudiment's connected mesh would couple them."""
    mesh = dolfinx.mesh.create_unit_square(comm, 4, 4)
    imap = mesh.topology.index_map(2)
    cells = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    left = dolfinx.mesh.compute_midpoints(mesh, 2, cells)[:, 0] < 0.5
    tags = dolfinx.mesh.meshtags(mesh, 2, cells, np.where(left, 1, 3).astype(np.int32))
    mesh.topology.create_connectivity(2, 2)
    eps_g = growth_strain(mesh, tags, {1: quadratic})
    with pytest.raises(ValueError, match="nodes shared by grown and other bodies"):
        GrowthProblem(mesh, tags, eps_g, bodies=(1,))


@pytest.mark.parametrize("ghosted", [True, False])
@pytest.mark.parametrize("dim", [2, 3])
def test_same_numbers_on_any_number_of_ranks(comm, dim, ghosted):
    """The world solve equals a serial solve of the same mesh on each rank, to
    the solver tolerance (at the default rtol 1e-10 they differ by up to 5e-8)."""
    results = []
    for c in (comm, MPI.COMM_SELF):
        mesh, tags = blocks(c, dim, n=MESH_SIZE[dim], ghosted=ghosted)
        eps_g = growth_strain(mesh, tags, {1: quadratic, 2: lambda x: 0.02 - 0.01 * x[0]})
        u = GrowthProblem(mesh, tags, eps_g, params=EigenstrainParameters(rtol=1e-12)).solve()
        dx = ufl.Measure("dx", domain=mesh, subdomain_data=tags)
        results.append(
            [
                integral(mesh, f)
                for f in (
                    ufl.inner(u, u) * dx(1),
                    ufl.inner(u, u) * dx(2),
                    u[0] * ufl.SpatialCoordinate(mesh)[1] * dx(1),
                )
            ]
        )
    assert results[0] == pytest.approx(results[1], rel=1e-8)
