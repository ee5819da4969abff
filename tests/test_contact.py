"""Contact solver: flat on flat, equilibrium, bodies apart, 1 vs 2 ranks, errors."""

import numpy as np
import pytest
from mpi4py import MPI

from models.tags import Body, Surface
from solvers import loading, poses
from solvers.contact import (
    ActiveSetError,
    ContactParameters,
    ContactSolver,
    multiplier_errors,
)
from solvers.elasticity import CARTILAGE
from solvers.linear import KrylovError, LinearSolverParameters
from solvers.output import write_xdmf
from solvers.stress import extremes
from tests import hertz_geometries

INDENTATION_MM = 0.01
PAIRS = [(Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)]
MATERIALS = {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE}


def _down(dim):
    d = np.zeros(dim)
    d[-1] = -1.0
    return d


def _solver(mesh, cells, facets, touch=True, **kwargs):
    if touch:
        loading.bring_into_contact(
            mesh,
            cells,
            facets,
            Body.DISTAL,
            Surface.DISTAL_ARTICULAR,
            Surface.PROXIMAL_ARTICULAR,
            _down(mesh.geometry.dim),
        )
    return ContactSolver(
        mesh,
        cells,
        facets,
        MATERIALS,
        PAIRS,
        Surface.PROXIMAL_FIXED,
        Surface.DISTAL_LOADED,
        **kwargs,
    )


def _interior_values(field, mesh, half_width, axial_range):
    """Nodal values in the middle of the blocks: away from the clamped ends, from the lateral
    edges, and from the interface, where the pressure transfer between the non-matching facets
    by slave-side quadrature ripples sigma_h by ~2 % over one element."""
    W = field.function_space
    n = W.dofmap.index_map.size_local
    x = W.tabulate_dof_coordinates()[:n, : mesh.geometry.dim]
    axial = np.abs(x[:, -1])
    inside = (
        (axial >= axial_range[0])
        & (axial <= axial_range[1])
        & (np.abs(x[:, :-1]) < 0.6 * half_width).all(axis=1)
    )
    return np.concatenate(mesh.comm.allgather(field.x.array[:n][inside]))


@pytest.mark.parametrize("dim", [2, 3])
def test_flat_on_flat(comm, dim, shared_tmp_path):
    """Frictionless, so the blocks slide apart laterally: away from the clamped ends the state is
    uniaxial, sigma_h = sigma_axial / 3 in 3D and (1 + nu) sigma_axial / 3 in plane strain."""
    half_width, height = 0.5, 3.0
    mesh, cells, facets = hertz_geometries.flat_on_flat(comm, dim, half_width, height)
    solver = _solver(mesh, cells, facets)
    result = solver.solve(INDENTATION_MM * _down(dim), label=f"flat on flat {dim}D")
    area = (2 * half_width) ** (dim - 1)
    axial = -result.contact_force[-1] / area
    nu = CARTILAGE.nu
    expected = axial / 3 if dim == 3 else (1 + nu) * axial / 3
    values = _interior_values(result.sigma_h, mesh, half_width, axial_range=(0.1, 0.5 * height))
    spread = np.abs(values / expected - 1).max()
    print(
        f"\nflat {dim}D: sigma_h spread {spread:.2e}, "
        f"penetration {result.max_penetration_mm / INDENTATION_MM:.2e}"
    )
    assert spread < 0.01
    assert result.max_penetration_mm <= 0.01 * INDENTATION_MM
    assert abs(result.contact_force[:-1]).max() < 1e-6 * abs(result.contact_force[-1])
    write_xdmf(shared_tmp_path / f"flat{dim}.xdmf", result.u, result.sigma_h, cells, facets)
    assert (shared_tmp_path / f"flat{dim}.xdmf").exists()


@pytest.mark.parametrize(
    "build,dim,kwargs",
    [
        (hertz_geometries.flat_on_flat, 2, {}),
        (hertz_geometries.sphere_on_sphere, 2, {}),
        (hertz_geometries.sphere_on_plane, 3, {"h_contact_mm": 0.03}),
    ],
)
def test_equilibrium(comm, build, dim, kwargs):
    """The support reaction (from the elastic stresses) balances the contact force (from the
    pressures), to far better than the issue's 1 %: a settled state may keep slight tension
    on rim facets that would leave, and the reported force must count it."""
    mesh, cells, facets = build(comm, dim=dim, **kwargs)
    result = _solver(mesh, cells, facets).solve(INDENTATION_MM * _down(dim), label=build.__name__)
    imbalance = np.linalg.norm(result.reaction - result.contact_force) / np.linalg.norm(
        result.contact_force
    )
    print(f"\n{build.__name__} {dim}D: reaction - force {imbalance:.1e} of the force")
    assert result.contact_force[-1] > 0
    assert imbalance < 1e-4


def test_hinge_pose_force_balances_reaction(comm):
    """The same on a joint: curved master, partly touching facets, whose pressure acts
    along the mean normal of their points in contact, not of the whole facet."""
    row = poses.solve_pose(poses.joint_of("hinge", 45.0, 0.0, mesh_size_mm=0.125), comm)
    print(f"\nhinge 45: force {row['force_mN']:.4f} mN, reaction {row['reaction_mN']:.4f} mN")
    assert row["force_mN"] > 0
    assert abs(row["force_mN"] / row["reaction_mN"] - 1) < 1e-4


def test_bodies_apart(comm):
    """Load smaller than the gap: no contact, the distal block moves rigidly, no stress anywhere."""
    mesh, cells, facets = hertz_geometries.flat_on_flat(comm, dim=3, gap_mm=0.05)
    result = _solver(mesh, cells, facets, touch=False).solve(0.5 * 0.05 * _down(3), label="apart")
    assert np.all(result.contact_force == 0.0)
    assert result.contact_area_mm2 == 0.0
    lo, hi = extremes(result.sigma_h)
    assert max(abs(lo), abs(hi)) < 1e-10 * CARTILAGE.E_MPa


@pytest.mark.parametrize("dim", [2, 3])
def test_a_contact_zone_smaller_than_a_facet_is_seen(comm, dim):
    """A sphere (cylinder in 2D) of radius 1 mm pressed 5 um into a block, both
    meshed at 0.2 mm: the contact zone (radius ~0.07 mm) lies inside one or two
    facets. The bodies must still not pass through each other: the deepest
    penetration of any slave quadrature point stays a small part of the
    indentation (a mean gap over the whole facet let them pass by all of it: the
    set of points, active_set "points", is what sees such a zone)."""
    indentation = 0.005
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=dim, h_contact_mm=0.2, h_far_mm=0.2
    )
    solver = _solver(
        mesh, cells, facets, parameters=ContactParameters(active_set="points", warm_start=False)
    )
    result = solver.solve(indentation * _down(dim), label=f"coarse sphere on plane {dim}D")
    penetration = comm.allreduce(float(np.max(-solver.gaps(), initial=0.0)), op=MPI.MAX)
    solver.destroy()
    assert result.unseen_penetration_mm <= penetration
    print(
        f"\n{dim}D: force {result.contact_force[-1]:.3e} N, "
        f"deepest penetration {penetration / indentation:.2%}"
    )
    assert result.contact_force[-1] > 0  # on the slave (distal) body, pushing it back up
    assert penetration < 0.1 * indentation


@pytest.mark.parametrize("dim", [2, 3])
def test_a_set_of_facets_hands_a_zone_within_a_facet_to_the_set_of_points(comm, dim):
    """The same coarse sphere on the set of facets: no facet's whole mean gap closes, and
    the zone's points pass into the block (57 % of the indentation in 2D). Past
    max_point_penetration the solve goes on from there on the set of points, and ends
    where that set ends from the rigid guess: the bodies do not pass through each other."""
    indentation = 0.005
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=dim, h_contact_mm=0.2, h_far_mm=0.2
    )
    results = {}
    for mode in ("facets", "points"):
        parameters = ContactParameters(active_set=mode, warm_start=mode == "facets")
        solver = _solver(mesh, cells, facets, parameters=parameters)
        result = solver.solve(indentation * _down(dim), label=f"coarse {mode}")
        results[mode] = (result.on_points, float(result.contact_force[-1]))
        penetration = comm.allreduce(float(np.max(-solver.gaps(), initial=0.0)), op=MPI.MAX)
        solver.destroy()
        assert penetration < 0.1 * indentation
    assert results["facets"][0] and not results["points"][0]
    assert results["facets"][1] == pytest.approx(results["points"][1], rel=1e-3)


@pytest.mark.parametrize("dim", [2, 3])
def test_touch_offset_closes_the_first_paired_gap(comm, dim):
    """After the geometric first touch (a vertex on a facet), the slave points of a
    coarse mesh are still apart; moving the loaded body rigidly by touch_offset
    closes the first of their gaps, and no more."""
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=dim, h_contact_mm=0.2, h_far_mm=0.2
    )
    solver = _solver(mesh, cells, facets)
    d = _down(dim)
    offset = solver.touch_offset(d)
    solver._rigid_guess(offset * d, 1.0)
    first = comm.allreduce(float(solver.gaps().min(initial=np.inf)), op=MPI.MIN)
    solver.destroy()
    assert offset > 1e-4  # the pole of the coarse sphere is a vertex, the points lie off it
    assert abs(first) < 1e-3 * offset


def _hertz_2d(comm, unsettled_rtol):
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=2, h_contact_mm=0.01, zone_mm=0.1
    )
    linear = LinearSolverParameters(rtol=1e-12, options_prefix="ranks_")
    parameters = ContactParameters(unsettled_rtol=unsettled_rtol)
    result = _solver(mesh, cells, facets, parameters=parameters, linear_parameters=linear).solve(
        INDENTATION_MM * _down(2)
    )
    lo, hi = extremes(result.sigma_h)
    return result.contact_force[-1], max(abs(lo), abs(hi))


# Accurate solves throughout, and the default loose first iterations: the loose solves
# only move the set, so the ranks' different preconditioners must not show in the result.
@pytest.mark.parametrize("unsettled_rtol", [1e-12, ContactParameters().unsettled_rtol])
def test_one_and_two_ranks_agree(comm, unsettled_rtol):
    """A COMM_WORLD solve on 2 ranks against a COMM_SELF solve of the same mesh on rank 0."""
    if comm.size == 1:
        pytest.skip("needs mpirun -n 2")
    parallel = _hertz_2d(comm, unsettled_rtol)
    serial = _hertz_2d(MPI.COMM_SELF, unsettled_rtol) if comm.rank == 0 else None
    serial = comm.bcast(serial, root=0)
    print(
        f"\n1 vs 2 ranks: force {parallel[0] / serial[0] - 1:.1e}, "
        f"peak |sigma_h| {parallel[1] / serial[1] - 1:.1e}"
    )
    assert parallel[0] == pytest.approx(serial[0], rel=1e-6)
    assert parallel[1] == pytest.approx(serial[1], rel=1e-6)


def test_loose_first_iterations_reach_the_accurate_state(comm):
    """The first active-set iterations solve loosely (unsettled_rtol) with the penalty
    alone; accurate solves and the multiplier updates follow once the set has settled.
    That ends within the contact tolerance of accurate solves throughout: the paths stop
    their multiplier updates at different iterations, so force and stress agree to the
    allowed penetration (penetration_rtol), not to the Krylov tolerance."""
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=2, h_contact_mm=0.01, zone_mm=0.1
    )
    solver = _solver(mesh, cells, facets)
    states = []
    for rtol in (ContactParameters().unsettled_rtol, 1e-9):
        solver.parameters = ContactParameters(unsettled_rtol=rtol)
        result = solver.solve(INDENTATION_MM * _down(2))
        states.append(
            (
                result.contact_force[-1],
                max(abs(v) for v in extremes(result.sigma_h)),
                comm.allreduce(int(result.active.sum()), op=MPI.SUM),
                result.krylov_iterations,
            )
        )
    solver.destroy()
    (loose_force, loose_peak, loose_points, loose_its), (force, peak, points, its) = states
    print(
        f"\nKrylov iterations: loose first {loose_its}, accurate throughout {its}; "
        f"points in contact {loose_points} and {points}; "
        f"force {loose_force / force - 1:.1e}, peak {loose_peak / peak - 1:.1e}"
    )
    tolerance = ContactParameters().penetration_rtol
    assert abs(loose_points - points) <= 0.02 * points
    assert loose_force == pytest.approx(force, rel=tolerance)
    assert loose_peak == pytest.approx(peak, rel=tolerance)
    assert sum(loose_its) < sum(its)


@pytest.mark.parametrize("option", ["loose_multiplier_updates", "first_update_loose"])
def test_multipliers_from_loose_solves_end_at_the_accurate_state(comm, option):
    """loose_multiplier_updates: the multipliers follow the loose solves once the set has
    settled, and one accurate solve ends; first_update_loose: their first update comes
    from the loose solve that settled the set. Either state meets the same penetration
    bound, so force and peak stress agree with the default path to it, in fewer
    accurate solves (the passes at the tight tolerance)."""
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=2, h_contact_mm=0.01, zone_mm=0.1
    )
    solver = _solver(mesh, cells, facets)
    tight = solver.ksp.getTolerances()[0]
    states = []
    for loose in (False, True):
        # Against the path of accurate updates alone (loose_multiplier_updates off).
        solver.parameters = ContactParameters(**{"loose_multiplier_updates": False, option: loose})
        passes = []

        def rtol_of_the_pass(*_):
            passes.append(solver.ksp.getTolerances()[0])

        result = solver.solve(INDENTATION_MM * _down(2), monitor=rtol_of_the_pass)
        states.append(
            (
                result.contact_force[-1],
                max(abs(v) for v in extremes(result.sigma_h)),
                result.max_penetration_mm,
                sum(1 for rtol in passes if rtol == tight),
            )
        )
    solver.destroy()
    (force, peak, _, accurate), (loose_force, loose_peak, loose_gap, loose_accurate) = states
    print(
        f"\naccurate solves: {accurate} by default, {loose_accurate} with {option}; "
        f"force {loose_force / force - 1:.1e}, peak {loose_peak / peak - 1:.1e}"
    )
    tolerance = ContactParameters().penetration_rtol
    assert loose_gap <= tolerance * INDENTATION_MM
    assert loose_force == pytest.approx(force, rel=tolerance)
    assert loose_peak == pytest.approx(peak, rel=10 * tolerance)
    assert loose_accurate < accurate


def _coarse_basis_across_bodies(solver, cells):
    """How many columns of GAMG's finest prolongator have support in both bodies."""
    pc = solver.ksp.getPC()
    P = pc.getMGInterpolation(pc.getMGLevels() - 1)
    V, bs = solver.V, solver.V.dofmap.index_map_bs
    body = np.full(P.getLocalSize()[0], -1)
    n_owned = V.dofmap.index_map.size_local
    for b in MATERIALS:
        blocks = np.unique(V.dofmap.list[cells.find(int(b))])
        blocks = blocks[blocks < n_owned]
        body[(bs * blocks[:, None] + np.arange(bs)).ravel()] = int(b)
    indptr, columns, values = P.getValuesCSR()
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    keep = values != 0
    n = P.getSize()[1]
    lo, hi = np.full(n, np.iinfo(np.int64).max), np.full(n, -1)
    np.minimum.at(lo, columns[keep], body[rows[keep]])
    np.maximum.at(hi, columns[keep], body[rows[keep]])
    solver.comm.Allreduce(MPI.IN_PLACE, lo, op=MPI.MIN)
    solver.comm.Allreduce(MPI.IN_PLACE, hi, op=MPI.MAX)
    return int(np.count_nonzero((hi >= 0) & (lo != hi)))


def test_gamg_keeps_the_bodies_apart_in_its_coarse_space(comm):
    """Where bodies share a rank, GAMG aggregates the operator without the contact
    coupling: no coarse basis function of the finest prolongator spans both bodies (it
    would move them rigidly together where they press on each other). Aggregated with the
    coupling, on one rank, some do. The two give the same contact state."""

    def run(apart):
        mesh, cells, facets = hertz_geometries.sphere_on_plane(
            comm, dim=3, h_contact_mm=0.05, zone_mm=0.1
        )
        solver = _solver(
            mesh, cells, facets, parameters=ContactParameters(aggregate_bodies_apart=apart)
        )
        result = solver.solve(INDENTATION_MM * _down(3), label="sphere on plane")
        state = (
            result.contact_force[-1],
            _coarse_basis_across_bodies(solver, cells),
            result.krylov_iterations,
        )
        solver.destroy()
        return state

    force, across, its = run(apart=True)
    coupled_force, coupled_across, coupled_its = run(apart=False)
    print(
        f"\ncoarse basis functions across the bodies: {across} apart, "
        f"{coupled_across} with the coupling; "
        f"Krylov iterations {sum(its)} and {sum(coupled_its)}"
    )
    assert across == 0
    if comm.size == 1:
        assert coupled_across > 0
    assert force == pytest.approx(coupled_force, rel=ContactParameters().penetration_rtol)


def test_multipliers_converge_on_the_facets_that_hold_one():
    """The penetration bound is checked on the facets that hold a multiplier and keep
    their points; a rim facet that joined since the last update, or trades a point now,
    carries the penalty's pressure alone and is left to the set's load test. The case
    is the stall of a 3D hinge pose: the facet of the largest gap joined with no
    multiplier (then, a pass later, traded one of its points)."""
    G = np.array([-2e-7, -7e-6, 1e-6, -5e-6, 3e-3])
    pressed = np.array([True, True, True, True, False])
    multiplier = np.array([0.05, 0.0, 0.02, 0.03, 0.0])
    flips = np.zeros((5, 3), dtype=bool)
    gap, unsettled = multiplier_errors(G, pressed, flips, multiplier)
    assert gap == pytest.approx(5e-6)  # the held facets 0, 2 and 3, both signs
    assert unsettled.tolist() == [False, True, False, False, False]
    flips[3, 1] = True  # facet 3 trades a point: out of the check, into the load test
    gap, unsettled = multiplier_errors(G, pressed, flips, multiplier)
    assert gap == pytest.approx(1e-6)
    assert unsettled.tolist() == [False, True, False, True, False]
    # Before the first update no facet holds a multiplier: all wait for the load test,
    # which they fail together (their load is all the load).
    gap, unsettled = multiplier_errors(G, pressed, np.zeros_like(flips), np.zeros(5))
    assert gap == 0.0 and unsettled.tolist() == pressed.tolist()


def test_settled_state_meets_the_bound_where_multipliers_are_held(comm):
    """At the end of a 3D solve, the facets that hold a multiplier meet the penetration
    bound, and the pressed facets without one carry at most active_set_tolerance of
    the load."""
    mesh, cells, facets = hertz_geometries.sphere_on_plane(
        comm, dim=3, h_contact_mm=0.02, zone_mm=0.1
    )
    parameters = ContactParameters(penetration_rtol=1e-6)
    solver = _solver(mesh, cells, facets, parameters=parameters)
    result = solver.solve(INDENTATION_MM * _down(3))
    pressed = result.active.any(axis=1)
    held = pressed & (result.multiplier > 0)
    gaps = solver.pairs.mean(result.active, solver.gaps())[1]
    worst = comm.allreduce(float(np.max(np.abs(gaps[held]), initial=0.0)), op=MPI.MAX)
    weights = solver.pairs.weights * result.active
    load = np.sum(weights * np.maximum(result.pressure_mpa, 0.0)[:, None], axis=1)
    free, total = (comm.allreduce(float(np.sum(x)), op=MPI.SUM) for x in (load[~held], load))
    solver.destroy()
    print(f"\nlargest |gap| held {worst:.2e} mm, load without a multiplier {free / total:.2e}")
    assert worst <= parameters.penetration_rtol * INDENTATION_MM
    assert free <= parameters.active_set_tolerance * total


def test_active_set_cap_names_case_and_iteration(comm):
    mesh, cells, facets = hertz_geometries.sphere_on_sphere(comm, dim=2)
    solver = _solver(
        mesh,
        cells,
        facets,
        parameters=ContactParameters(max_active_set_iterations=1, initial_overlap_fraction=0.0),
    )
    with pytest.raises(ActiveSetError, match=r"'pose 7'.*iteration 1.*penetration"):
        solver.solve(INDENTATION_MM * _down(2), label="pose 7")


def test_krylov_cap_names_case_iteration_and_residual(comm):
    mesh, cells, facets = hertz_geometries.sphere_on_sphere(comm, dim=2)
    solver = _solver(
        mesh, cells, facets, linear_parameters=LinearSolverParameters(max_iterations=2)
    )
    with pytest.raises(
        KrylovError,
        match=r"'pose 8', active-set iteration 1: .*DIVERGED_MAX_IT after 2 "
        r"iterations.*residual \d\.\d{3}e[-+]\d\d",
    ):
        solver.solve(INDENTATION_MM * _down(2), label="pose 8")
    solver.destroy()


@pytest.mark.parametrize(
    "key,value",
    [
        ("penalty_factor", -1.0),
        ("max_active_set_iterations", 0),
        ("penetration_rtol", 2.0),
        ("search_radius_mm", 0.0),
        ("unsettled_rtol", 0.0),
        ("active_set", "edges"),
        ("max_point_penetration", 0.0),
    ],
)
def test_parameters_are_validated(key, value):
    with pytest.raises(ValueError, match=key):
        ContactParameters(**{key: value})


def test_a_set_of_points_is_not_started_warm():
    """A set of points settles where it started: a warm start would carry the last
    solve's set, so the pair is refused, naming warm_start and the set."""
    with pytest.raises(ValueError, match=r"warm_start.*active_set = \"points\""):
        ContactParameters(active_set="points", warm_start=True)
    assert not ContactParameters(active_set="points", warm_start=False).warm_start
