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
# delta / R = 0.5 % and 2 %, the ends of the range the solver is verified for.
INDENTATIONS_MM = (0.005, 0.02)
# The mesh scales with sqrt(R delta), the Hertz radius of sphere on plane, which it
# resolves by 7 facets (sphere on sphere, a smaller by sqrt(2), by 5). The force converges
# slowly with them. Sphere on sphere at 2 % and nu = 0.49 needs more: -5.13 % with 5
# facets, -4.98 % with 7, -4.68 % with 10 in a fine zone of 1.5 a (-3.71 % with the zone a).
FACETS_PER_RADIUS = 7
REFINED = {"sphere_on_sphere": {"facets_per_radius": 10, "zone_radii": 1.5}}
DOWN = np.array([0.0, 0.0, -1.0])
# The whole matrix runs once, on 2 ranks, where it is fastest; serially one case checks
# the 1-rank path against the closed form (1 against 2 ranks is test_simulate's and
# test_capsule's). Two passes of the matrix were 10 of the suite's 30 minutes.
SERIAL_CASE = "sphere_on_sphere-nu0.49-0.5%"
ON_TWO_RANKS = pytest.mark.skipif(
    MPI.COMM_WORLD.size == 1, reason="the Hertz matrix runs on 2 ranks; serially one case"
)
# Hemispherical-ended cylinders and a block 2 mm deep and wide: with the hemisphere alone
# (1 mm deep) and a 1 mm block, the bodies are less than 7 a deep at 2 % and their
# approach exceeds a half-space's by 3-5 %, as the block alone under the exact Hertz
# pressure shows (+3 %, +0.7 % for the 2 mm block).
BODIES = {
    "sphere_on_sphere": {"shaft_mm": 1.0},
    "sphere_on_plane": {"shaft_mm": 1.0, "half_width_mm": 2.0, "depth_mm": 2.0},
}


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
    cells = geometry.compute_colliding_cells(
        mesh, geometry.compute_collisions_points(tree, points), points
    )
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


def _mesh(
    comm, build, indentation, facets_per_radius=FACETS_PER_RADIUS, zone_radii=1.06, R_star=RADIUS_MM
):
    """The bodies, meshed at a / facets_per_radius within zone_radii a of the contact
    point, a = sqrt(R_star delta)."""
    a = np.sqrt(R_star * indentation)
    return build(
        comm=comm,
        dim=3,
        radius_mm=RADIUS_MM,
        h_contact_mm=a / facets_per_radius,
        zone_mm=zone_radii * a,
        **BODIES[build.__name__],
    )


def _solve(comm, build, R_star, nu, indentation, refined):
    mesh, cells, facets = (
        _mesh(comm, build, indentation, R_star=R_star, **REFINED[build.__name__])
        if refined
        else _mesh(comm, build, indentation)
    )
    loading.bring_into_contact(
        mesh, cells, facets, Body.DISTAL, Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR, DOWN
    )
    material = Material(1.1, nu)
    solver = ContactSolver(
        mesh,
        cells,
        facets,
        {Body.PROXIMAL: material, Body.DISTAL: material},
        [(Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)],
        Surface.PROXIMAL_FIXED,
        Surface.DISTAL_LOADED,
    )
    return mesh, solver, solver.solve(indentation * DOWN, label=f"{build.__name__} nu={nu}")


def _cases():
    """Both geometries, two Poisson ratios, both indentations; sphere on sphere at 2 % and
    nu = 0.49 on the refined mesh (see REFINED).

    Its deficit has two parts, measured: the domes are no half-spaces at a = 0.1 R (each,
    under the exact Hertz pressure and without contact, compresses to depth 3a by 1.7 %
    more than Boussinesq's, worth -2.5 % of force); the rest is discretisation, shrinking
    with h."""
    cases = []
    for build, R_star in (
        (hertz_geometries.sphere_on_sphere, RADIUS_MM / 2),
        (hertz_geometries.sphere_on_plane, RADIUS_MM),
    ):
        for nu in (0.49, 0.3):
            for indentation in INDENTATIONS_MM:
                refined = build.__name__ in REFINED and nu == 0.49 and indentation > 0.01
                name = f"{build.__name__}-nu{nu}-{indentation / RADIUS_MM:.1%}" + (
                    "-refined" if refined else ""
                )
                cases.append(
                    pytest.param(
                        build,
                        R_star,
                        nu,
                        indentation,
                        refined,
                        id=name,
                        marks=() if name == SERIAL_CASE else ON_TWO_RANKS,
                    )
                )
    return cases


@pytest.mark.slow
@pytest.mark.parametrize("build,R_star,nu,indentation,refined", _cases())
def test_hertz(comm, build, R_star, nu, indentation, refined):
    mesh, solver, result = _solve(comm, build, R_star, nu, indentation, refined)
    E = 1.1
    E_star = 1 / (2 * (1 - nu**2) / E)
    force = result.contact_force[2]
    a_hertz = (3 * force * R_star / (4 * E_star)) ** (1 / 3)
    p0_hertz = 3 * force / (2 * np.pi * a_hertz**2)

    depth = 3 * a_hertz
    u = _probe(mesh, result.u, np.array([[0, 0, -depth], [0, 0, depth]]))
    approach = u[0, 2] - u[1, 2]

    def predicted(f):
        return 2 * (
            _axial_hertz(f, 0.0, E, nu, E_star, R_star)
            - _axial_hertz(f, depth, E, nu, E_star, R_star)
        )

    force_hertz = brentq(lambda f: predicted(f) - approach, 1e-3 * force, 1e3 * force)

    r = np.concatenate(comm.allgather(np.linalg.norm(solver.pairs.centre[:, :2], axis=1)))
    p = np.concatenate(comm.allgather(result.pressure_mpa))
    p0_fit, a_fit = _fit(r, p, a_hertz)
    errors = {
        "force": force / force_hertz - 1,
        "radius": a_fit / a_hertz - 1,
        "peak": p0_fit / p0_hertz - 1,
        "raw peak": result.peak_pressure_mpa / p0_hertz - 1,
    }
    print(
        f"\n{build.__name__} nu={nu} delta/R={indentation / RADIUS_MM:.1%}: "
        + ", ".join(f"{k} {v:+.2%}" for k, v in errors.items())
    )
    assert abs(errors["force"]) < 0.05
    assert abs(errors["radius"]) < 0.10
    assert abs(errors["peak"]) < 0.10


@pytest.mark.slow
@ON_TWO_RANKS
def test_block_under_hertz_pressure(comm):
    """The half-space side of the check, without contact: the block of the 2 % sphere-on-
    plane case, under the exact Hertz pressure, compresses between its surface and depth
    3a as the Boussinesq half-space does (measured +0.8 %; +3.3 % for a 1 mm block, which
    is why the bodies are 2 mm deep)."""
    nu, indentation = 0.49, INDENTATIONS_MM[1]
    mesh, cells, facets = _mesh(comm, hertz_geometries.sphere_on_plane, indentation)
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
    bcs = [
        dirichlet(V, facets, tag, np.zeros(3))
        for tag in (Surface.PROXIMAL_FIXED, Surface.DISTAL_LOADED)
    ]
    problem = LinearProblem(
        elasticity.bilinear,
        load,
        bcs=bcs,
        petsc_options={"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": 1e-10},
    )
    u = problem.solve()

    depth = 3 * a
    w = _probe(mesh, u, np.array([[0, 0, -1e-6], [0, 0, -depth]]))[:, 2]
    boussinesq = _axial_hertz(force, 0.0, E, nu, E_star, RADIUS_MM) - _axial_hertz(
        force, depth, E, nu, E_star, RADIUS_MM
    )
    error = (w[1] - w[0]) / boussinesq - 1
    print(f"\nblock under Hertz pressure: w(0) - w(3a) {error:+.2%} off Boussinesq")
    assert abs(error) < 0.015
