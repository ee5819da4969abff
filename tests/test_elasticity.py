"""Plain elasticity against closed forms (uniaxial compression of a block), and the
linear solvers against a direct solve."""

import numpy as np
import pytest
from dolfinx import fem, la, mesh
from dolfinx.fem import petsc
from petsc4py import PETSc

from models import ParameterError
from solvers import linear
from solvers.elasticity import Elasticity, Material, displacement_space, rigid_body_modes
from solvers.stress import HydrostaticStress, extremes

STRAIN = -0.01


def _block(comm, dim):
    if dim == 2:
        return mesh.create_rectangle(comm, [[0, 0], [1, 2]], [4, 8], mesh.CellType.triangle)
    return mesh.create_box(comm, [[0, 0, 0], [1, 1, 2]], [3, 3, 6], mesh.CellType.tetrahedron)


def _block_system(comm, dim, material, conditions, degree=2):
    """Elasticity on _block with the Dirichlet conditions(V, face) gives, face(axis, where)
    being the boundary facets at x[axis] = where: the system (A, b), its space and the law."""
    domain = _block(comm, dim)
    n_cells = domain.topology.index_map(dim).size_local
    tags = mesh.meshtags(
        domain, dim, np.arange(n_cells, dtype=np.int32), np.ones(n_cells, dtype=np.int32)
    )
    V = displacement_space(domain, degree)
    law = Elasticity(V, tags, {1: material})

    def face(axis, where):
        return mesh.locate_entities_boundary(domain, dim - 1, lambda x: np.isclose(x[axis], where))

    bcs = conditions(V, face)
    A = petsc.assemble_matrix(law.a, bcs=bcs)
    A.assemble()
    A.setNearNullSpace(rigid_body_modes(V)[0])
    b = la.create_petsc_vector(
        V.dofmap.index_map, V.dofmap.index_map_bs
    )  # ghosted, for the lifting
    b.set(0.0)
    petsc.apply_lifting(b, [law.a], [bcs])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    petsc.set_bc(b, bcs)
    return A, b, V, law


def _uniaxial(comm, dim, material):
    """Compress along the last axis by STRAIN with frictionless (sliding) ends and
    symmetry planes."""
    height = 2.0

    def conditions(V, face):
        # Each axis held normal to its plane at 0; the last one also displaced on top.
        # Lateral faces free.
        bcs = [
            fem.dirichletbc(
                0.0, fem.locate_dofs_topological(V.sub(a), dim - 1, face(a, 0.0)), V.sub(a)
            )
            for a in range(dim)
        ]
        top = fem.locate_dofs_topological(V.sub(dim - 1), dim - 1, face(dim - 1, height))
        return bcs + [fem.dirichletbc(STRAIN * height, top, V.sub(dim - 1))]

    A, b, V, law = _block_system(comm, dim, material, conditions)
    u = fem.Function(V)
    ksp = linear.create_ksp(
        comm, A, linear.LinearSolverParameters(rtol=1e-12, options_prefix="uniaxial_"), V
    )
    linear.solve(ksp, b, u.x.petsc_vec)
    u.x.scatter_forward()
    linear.destroy(ksp)
    return HydrostaticStress(law, u).project()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("nu", [0.49, 0.3])
def test_uniaxial_compression_hydrostatic_stress(comm, dim, nu):
    material = Material(1.1, nu)
    sigma_h = _uniaxial(comm, dim, material)
    E = material.E_MPa
    # 3D: sigma_zz = E eps, the rest zero.
    # Plane strain: sigma_yy = E/(1-nu^2) eps, sigma_zz = nu sigma_yy.
    axial = E * STRAIN if dim == 3 else E / (1 - nu**2) * STRAIN
    expected = axial / 3 if dim == 3 else (1 + nu) * axial / 3
    lo, hi = extremes(sigma_h)
    assert lo == pytest.approx(expected, rel=1e-6)
    assert hi == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("key,kwargs", [("nu", dict(nu=0.5)), ("E_MPa", dict(E_MPa=0.0))])
def test_material_validation_names_the_key(key, kwargs):
    with pytest.raises(ValueError, match=key):
        Material(**{"E_MPa": 1.0, "nu": 0.3, **kwargs})


def _sheared_block(comm, dim, degree=2):
    """A block clamped below and sheared on top at nu = 0.49: a displacement far from
    linear, so that the coarse level of a multigrid does not contain the solution.
    Returns the system (A, b) and its space."""
    shear = np.zeros(dim)
    shear[0] = 0.01

    def conditions(V, face):
        return [
            fem.dirichletbc(value, fem.locate_dofs_topological(V, dim - 1, face(dim - 1, where)), V)
            for where, value in ((0.0, np.zeros(dim)), (2.0, shear))
        ]

    A, b, V, _ = _block_system(comm, dim, Material(1.1, 0.49), conditions, degree)
    return A, b, V


def _solve(comm, system, method):
    A, b, V = system
    parameters = linear.LinearSolverParameters(
        method=method, rtol=1e-12, options_prefix=f"shear{V.mesh.geometry.dim}_{method}_"
    )
    ksp = linear.create_ksp(comm, A, parameters, V)
    x = A.createVecRight()
    its = linear.solve(ksp, b, x)
    linear.destroy(ksp)
    return x, its


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("method", ["pmg", "gamg", "auto"])
def test_iterative_methods_match_direct_solve(comm, dim, method):
    system = _sheared_block(comm, dim)
    direct, _ = _solve(comm, system, "mumps")
    u, its = _solve(comm, system, method)
    assert its > 1  # a real iterative solve, not a coarse level holding the whole solution
    u.axpy(-1.0, direct)
    assert u.norm() <= 1e-8 * direct.norm()


def test_pmg_needs_quadratic_space(comm):
    with pytest.raises(ValueError, match="degree >= 2"):
        _solve(comm, _sheared_block(comm, 2, degree=1), "pmg")


@pytest.mark.parametrize(
    "key, value",
    [
        ("method", "ilu"),
        ("rtol", 0.0),
        ("rtol", True),
        ("max_iterations", 0),
        ("max_iterations", 100.0),
        ("options_prefix", "-contact_"),
        ("extra_options", {"pc_type": None}),
    ],
)
def test_bad_parameters_name_key_and_range(key, value):
    with pytest.raises(ParameterError, match=rf"^{key}[.\w]* = .* is out of range: allowed "):
        linear.LinearSolverParameters(**{key: value})


def test_a_solver_does_not_inherit_the_defaults_of_another_method(comm):
    """ "auto" under one prefix is the p-multigrid in 2D and GAMG in 3D; a 3D solver made
    after a 2D one once ran the p-multigrid's options as a one-level multigrid."""
    A2, _, V2 = _sheared_block(comm, 2)
    A3, _, V3 = _sheared_block(comm, 3)
    parameters = linear.LinearSolverParameters(options_prefix="shared_")
    solvers = [linear.create_ksp(comm, A, parameters, V) for A, V in ((A2, V2), (A3, V3), (A2, V2))]
    types = [ksp.getPC().getType() for ksp in solvers]
    for ksp in solvers:
        linear.destroy(ksp)
    assert types == ["mg", "gamg", "mg"]


def _own_value(ksp, key, default=-1.0):
    return PETSc.Options().getReal(ksp.getOptionsPrefix() + key, default)


def test_a_users_option_set_after_a_solver_is_kept(comm):
    """A key create_ksp writes as a default, set by the user (under the public prefix,
    as on the command line), is the user's: kept, and used by the next solver; the
    solver made before keeps its own."""
    A, _, V = _sheared_block(comm, 3)
    parameters = linear.LinearSolverParameters(method="gamg", options_prefix="kept_")
    options = PETSc.Options()
    first = linear.create_ksp(comm, A, parameters, V)
    options["kept_pc_gamg_threshold"] = 0.05
    options["kept_ksp_type"] = "gmres"
    try:
        second = linear.create_ksp(comm, A, parameters, V)
        value = options.getReal("kept_pc_gamg_threshold", -1.0)
        thresholds = [_own_value(ksp, "pc_gamg_threshold") for ksp in (first, second)]
        types = [ksp.getType() for ksp in (first, second)]
        for ksp in (first, second):
            linear.destroy(ksp)
    finally:
        options.delValue("kept_pc_gamg_threshold")
        options.delValue("kept_ksp_type")
    assert value == 0.05
    assert thresholds == [0.02, 0.05]
    assert types == ["cg", "gmres"]


def test_a_solvers_options_are_its_own_and_go_with_it(comm):
    """Each solver's options live under a prefix of its own below the public one, and
    destroy() removes them: nothing is left in the options database."""
    A, _, V = _sheared_block(comm, 2)
    options = PETSc.Options()
    before = set(options.getAll())
    parameters = linear.LinearSolverParameters(options_prefix="scoped_")
    solvers = [linear.create_ksp(comm, A, parameters, V) for _ in range(2)]
    prefixes = [ksp.getOptionsPrefix() for ksp in solvers]
    assert prefixes[0] != prefixes[1] and all(p.startswith("scoped_") for p in prefixes)
    assert all(options.getString(p + "ksp_type") == "cg" for p in prefixes)
    for ksp in solvers:
        linear.destroy(ksp)
    assert set(options.getAll()) == before
