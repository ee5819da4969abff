"""Hertz contact of two deformable bodies: sphere on sphere and sphere on plane.

Hertz is a half-space theory: its approach is that of points far away, which a
finite body does not have. So the indentation is measured where the theory is
still accurate and the FE mesh is well resolved: between the two points on
the axis at depth d = 3a (a the Hertz contact radius) in each body, and
compared with the Hertz prediction of that approach, sum_i u_i(0) - u_i(d),
where u_i(z) is the axial displacement under the Hertz pressure from the
Boussinesq solution. The contact radius and peak pressure come from a least
squares fit of p^2 = p0^2 (1 - r^2/a^2) to the facet pressures: the facet
pressures scatter by ~10 % about the profile, the fit does not. The bodies are
hemispherical-ended cylinders and a block 2 mm wide and deep, so that down to
3a they are close to half-spaces (test_block_under_hertz_pressure).
"""

import numpy as np
import pytest
import ufl
from dolfinx import geometry
from dolfinx.fem.petsc import LinearProblem
from mpi4py import MPI
from scipy.integrate import quad
from scipy.optimize import brentq

from models.tags import Body, Surface
from solvers import loading
from solvers.contact import ContactSolver
from solvers.elasticity import Elasticity, Material, dirichlet, displacement_space
from tests import hertz_geometries

RADIUS_MM = 1.0
# delta / R = 0.5 % and 2 %, the ends of the range the solver is verified for. The mesh
# scales with the Hertz radius a ~ sqrt(R delta), so both resolve a by as many facets.
INDENTATIONS_MM = (0.005, 0.02)
DOWN = np.array([0.0, 0.0, -1.0])
# Hemispherical-ended cylinders and a block 2 mm deep and wide: with the hemisphere alone
# (1 mm deep) and a 1 mm block, the bodies are less than 7 a deep at 2 % and their
# approach exceeds a half-space's by 3-5 %, as the block alone under the exact Hertz
# pressure shows (+3 %, +0.7 % for the 2 mm block).
BODIES = {"sphere_on_sphere": {"shaft_mm": 1.0},
          "sphere_on_plane": {"shaft_mm": 1.0, "half_width_mm": 2.0, "depth_mm": 2.0}}


def _axial_hertz(force, depth, E, nu, E_star, R_star):
    """Axial displacement at depth under the Hertz pressure (Boussinesq integral)."""
    a = (3 * force * R_star / (4 * E_star)) ** (1 / 3)
    p0 = 3 * force / (2 * np.pi * a**2)
    mu = E / (2 * (1 + nu))

    def ring(r):
        s = np.hypot(r, depth)
        kernel = depth**2 / s**3 + 2 * (1 - nu) / s
        return p0 * np.sqrt(max(0.0, 1 - (r / a) ** 2)) * kernel * r / (2 * mu)

    return quad(ring, 0, a, limit=200)[0]


def _probe(mesh, u, points):
    """u at points, from whichever rank holds them."""
    tree = geometry.bb_tree(mesh, mesh.topology.dim)
    cells = geometry.compute_colliding_cells(mesh, geometry.compute_collisions_points(tree, points), points)
    values, found = np.zeros((len(points), 3)), np.zeros(len(points))
    for i in range(len(points)):
        if len(cells.links(i)):
            values[i], found[i] = u.eval(points[i], cells.links(i)[:1]), 1
    comm = mesh.comm
    return comm.allreduce(values, op=MPI.SUM) / comm.allreduce(found, op=MPI.SUM)[:, None]


def _fit(r, p, a_guess):
    """p0 and a from the facets inside 0.8 a (the rim is smeared over a facet)."""
    inner = (p > 0) & (r < 0.8 * a_guess)
    c1, c0 = np.polyfit(r[inner] ** 2, p[inner] ** 2, 1)
    return np.sqrt(c0), np.sqrt(-c0 / c1)


def _solve(comm, build, nu, indentation):
    scale = np.sqrt(indentation / INDENTATIONS_MM[0])
    mesh, cells, facets = build(comm=comm, dim=3, radius_mm=RADIUS_MM, h_contact_mm=0.01 * scale,
                                zone_mm=0.075 * scale, **BODIES[build.__name__])
    loading.bring_into_contact(mesh, cells, facets, Body.DISTAL, Surface.DISTAL_ARTICULAR,
                               Surface.PROXIMAL_ARTICULAR, DOWN)
    material = Material(1.1, nu)
    solver = ContactSolver(mesh, cells, facets, {Body.PROXIMAL: material, Body.DISTAL: material},
                           [(Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)],
                           Surface.PROXIMAL_FIXED, Surface.DISTAL_LOADED)
    return mesh, solver, solver.solve(indentation * DOWN, label=f"{build.__name__} nu={nu}")


def _cases():
    """Both geometries, two Poisson ratios, both indentations.

    Sphere on sphere at delta / R = 2 % and nu = 0.49 is 5.1 % below Hertz, a strict
    xfail so that a fix shows. Two parts, measured: the domes themselves are no
    half-spaces at a = 0.1 R (each under the exact Hertz pressure, without contact,
    compresses to depth 3a by 1.7 % more than Boussinesq's, worth -2.5 % of force), and
    the contact discretisation (one pressure per slave facet, a/h = 5) leaves the slave
    pole 0.6-0.9 % of the local approach inside the master. Resolving a by 7 facets
    instead of 5 gives -5.0 %, turning the spheres' mesh poles away from the contact
    -5.2 %."""
    cases = []
    for build, R_star in ((hertz_geometries.sphere_on_sphere, RADIUS_MM / 2), (hertz_geometries.sphere_on_plane, RADIUS_MM)):
        for nu in (0.49, 0.3):
            for indentation in INDENTATIONS_MM:
                marks = ([pytest.mark.xfail(strict=True, reason="force 5.1 % below Hertz at 2 %, nu = 0.49")]
                         if build is hertz_geometries.sphere_on_sphere and nu == 0.49 and indentation > 0.01
                         else [])
                cases.append(pytest.param(build, R_star, nu, indentation, marks=marks,
                                          id=f"{build.__name__}-nu{nu}-{indentation / RADIUS_MM:.1%}"))
    return cases


@pytest.mark.slow
@pytest.mark.parametrize("build,R_star,nu,indentation", _cases())
def test_hertz(comm, build, R_star, nu, indentation):
    mesh, solver, result = _solve(comm, build, nu, indentation)
    E = 1.1
    E_star = 1 / (2 * (1 - nu**2) / E)
    force = result.contact_force[2]
    a_hertz = (3 * force * R_star / (4 * E_star)) ** (1 / 3)
    p0_hertz = 3 * force / (2 * np.pi * a_hertz**2)

    depth = 3 * a_hertz
    u = _probe(mesh, result.u, np.array([[0, 0, -depth], [0, 0, depth]]))
    approach = u[0, 2] - u[1, 2]

    def predicted(f):
        return 2 * (_axial_hertz(f, 0.0, E, nu, E_star, R_star) - _axial_hertz(f, depth, E, nu, E_star, R_star))

    force_hertz = brentq(lambda f: predicted(f) - approach, 1e-3 * force, 1e3 * force)

    r = np.concatenate(comm.allgather(np.linalg.norm(solver.pairs.centre[:, :2], axis=1)))
    p = np.concatenate(comm.allgather(result.pressure_mpa))
    p0_fit, a_fit = _fit(r, p, a_hertz)
    errors = {"force": force / force_hertz - 1, "radius": a_fit / a_hertz - 1, "peak": p0_fit / p0_hertz - 1,
              "raw peak": result.peak_pressure_mpa / p0_hertz - 1}
    print(f"\n{build.__name__} nu={nu} delta/R={indentation / RADIUS_MM:.1%}: " + ", ".join(f"{k} {v:+.2%}" for k, v in errors.items()))
    assert abs(errors["force"]) < 0.05
    assert abs(errors["radius"]) < 0.10
    assert abs(errors["peak"]) < 0.10


@pytest.mark.slow
def test_block_under_hertz_pressure(comm):
    """The half-space side of the check, without contact: the block of the 2 % sphere-on-
    plane case, under the exact Hertz pressure, compresses between its surface and depth
    3a as the Boussinesq half-space does (measured +0.8 %; +3.3 % for a 1 mm block, which
    is why the bodies are 2 mm deep)."""
    nu, indentation = 0.49, INDENTATIONS_MM[1]
    scale = np.sqrt(indentation / INDENTATIONS_MM[0])
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm=comm, dim=3, radius_mm=RADIUS_MM, h_contact_mm=0.01 * scale, zone_mm=0.075 * scale,
        **BODIES["sphere_on_plane"])
    E = 1.1
    E_star = 1 / (2 * (1 - nu**2) / E)
    a = np.sqrt(RADIUS_MM * indentation)
    force = 4 * E_star * a**3 / (3 * RADIUS_MM)
    p0 = 3 * force / (2 * np.pi * a**2)

    material = Material(E, nu)
    V = displacement_space(mesh)
    elasticity = Elasticity(V, cells, {Body.PROXIMAL: material, Body.DISTAL: material})
    x = ufl.SpatialCoordinate(mesh)
    p = p0 * ufl.sqrt(ufl.max_value(0, 1 - (x[0] ** 2 + x[1] ** 2) / a**2))
    ds = ufl.Measure("ds", mesh, subdomain_data=facets, metadata={"quadrature_degree": 8})
    v = ufl.TestFunction(V)
    load = -p * v[2] * ds(int(Surface.PROXIMAL_ARTICULAR))
    # The distal body is unloaded; clamping its end only keeps the system regular.
    bcs = [dirichlet(V, facets, tag, np.zeros(3)) for tag in (Surface.PROXIMAL_FIXED, Surface.DISTAL_LOADED)]
    problem = LinearProblem(ufl.inner(elasticity.sigma(ufl.TrialFunction(V)), elasticity.epsilon(v)) * ufl.dx,
                            load, bcs=bcs,
                            petsc_options={"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": 1e-10})
    u = problem.solve()

    depth = 3 * a
    w = _probe(mesh, u, np.array([[0, 0, -1e-6], [0, 0, -depth]]))[:, 2]
    boussinesq = _axial_hertz(force, 0.0, E, nu, E_star, RADIUS_MM) - _axial_hertz(force, depth, E, nu, E_star, RADIUS_MM)
    error = (w[1] - w[0]) / boussinesq - 1
    print(f"\nblock under Hertz pressure: w(0) - w(3a) {error:+.2%} off Boussinesq")
    assert abs(error) < 0.015
