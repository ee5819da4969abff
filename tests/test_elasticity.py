"""Plain elasticity against closed forms: uniaxial compression of a block."""

import numpy as np
import pytest
import ufl
from dolfinx import fem, mesh
from dolfinx.fem import petsc
from petsc4py import PETSc

from solvers import linear
from solvers.elasticity import Elasticity, Material, displacement_space, rigid_body_modes
from solvers.stress import HydrostaticStress, extremes

STRAIN = -0.01


def _block(comm, dim):
    if dim == 2:
        return mesh.create_rectangle(comm, [[0, 0], [1, 2]], [4, 8], mesh.CellType.triangle)
    return mesh.create_box(comm, [[0, 0, 0], [1, 1, 2]], [3, 3, 6], mesh.CellType.tetrahedron)


def _uniaxial(comm, dim, material):
    """Compress along the last axis by STRAIN with frictionless (sliding) ends and symmetry planes."""
    domain = _block(comm, dim)
    tags = mesh.meshtags(domain, dim, np.arange(domain.topology.index_map(dim).size_local, dtype=np.int32),
                         np.ones(domain.topology.index_map(dim).size_local, dtype=np.int32))
    V = displacement_space(domain)
    law = Elasticity(V, tags, {1: material})
    height = 2.0
    bcs = []
    for axis in range(dim):
        for where, value in ((0.0, 0.0), (height, STRAIN * height)):
            if axis < dim - 1 and where > 0:
                continue  # lateral faces free
            facets = mesh.locate_entities_boundary(domain, dim - 1, lambda x, a=axis, w=where: np.isclose(x[a], w))
            Vi = V.sub(axis)
            dofs = fem.locate_dofs_topological(Vi, dim - 1, facets)
            bcs.append(fem.dirichletbc(value if axis == dim - 1 else 0.0, dofs, Vi))
    A = petsc.assemble_matrix(law.a, bcs=bcs)
    A.assemble()
    nullspace, modes = rigid_body_modes(V)
    A.setNearNullSpace(nullspace)
    L = fem.form(ufl.inner(fem.Constant(domain, np.zeros(dim)), ufl.TestFunction(V)) * ufl.dx)
    b = petsc.assemble_vector(L)
    petsc.apply_lifting(b, [law.a], [bcs])
    b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    petsc.set_bc(b, bcs)
    u = fem.Function(V)
    ksp = linear.create_ksp(comm, A, linear.LinearSolverParameters(rtol=1e-12, options_prefix="uniaxial_"))
    linear.solve(ksp, b, u.x.petsc_vec)
    u.x.scatter_forward()
    return HydrostaticStress(law, u).project()


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("nu", [0.49, 0.3])
def test_uniaxial_compression_hydrostatic_stress(comm, dim, nu):
    material = Material(1.1, nu)
    sigma_h = _uniaxial(comm, dim, material)
    E = material.E_MPa
    # 3D: sigma_zz = E eps, the rest zero. Plane strain: sigma_yy = E/(1-nu^2) eps, sigma_zz = nu sigma_yy.
    axial = E * STRAIN if dim == 3 else E / (1 - nu**2) * STRAIN
    expected = axial / 3 if dim == 3 else (1 + nu) * axial / 3
    lo, hi = extremes(sigma_h)
    assert lo == pytest.approx(expected, rel=1e-6)
    assert hi == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("key,kwargs", [("nu", dict(nu=0.5)), ("E_MPa", dict(E_MPa=0.0))])
def test_material_validation_names_the_key(key, kwargs):
    with pytest.raises(ValueError, match=key):
        Material(**{"E_MPa": 1.0, "nu": 0.3, **kwargs})
