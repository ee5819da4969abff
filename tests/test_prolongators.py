"""The poses of one shape share their multigrid prolongators (solvers/prolongators.py).

The sharing rests on an identity: a rigid turn R of the distal rudiment turns its
stiffness into R K R^T on each of its nodes, so the prolongator turned on those
nodes' rows, P' = R P, gives the first pose's coarse operator, P'^T K' P' = P^T K P.
That is checked on the elastic operators of two poses of a coarse 3D hinge, with
the unturned prolongator as the control that must fail it. Then a pose solved on
another pose's turned prolongators must end where its own solve does.
"""

import dataclasses

import numpy as np
import pytest

from models.layout import pose_motion
from runs.zones import initial_mesh
from solvers import linear
from solvers.joint_pose import into_pose, load_pose, pose_solver
from solvers.prolongators import SharedHierarchy, turned
from tests.test_capsule import configuration


def _solver(config, jm, x0, pose):
    """A contact solver of the rudiments in `pose`, and its load direction."""
    jm.mesh.geometry.x[:] = x0
    direction = into_pose(jm, config.joint, config.joint_at(pose), pose)
    solver = pose_solver(jm, config.solver.contact, config.solver.linear)
    return solver, direction


def test_a_turned_prolongator_gives_the_first_poses_coarse_operator(comm):
    config = configuration(capsule=False, dim=3)
    jm = initial_mesh(config, comm)
    x0 = jm.mesh.geometry.x.copy()
    first, direction = _solver(config, jm, x0, "45")
    # Any GAMG hierarchy of the first pose's operator will do: the identity is linear algebra.
    load = config.loading.indentation_mm * direction
    open_set = np.zeros(first.pairs.gap0.shape, dtype=bool)
    first.solve_fixed_set(load, open_set, np.zeros(len(open_set)))
    *_, P = linear.hierarchy(first.ksp)
    C_first = first.A.ptap(P)
    other, _ = _solver(config, jm, x0, "90")
    R = pose_motion(config.joint_at("45"), config.joint_at("90"))[0]
    P_turned = turned(P, other.loaded_body_blocks, other.V.dofmap.index_map_bs, R)
    scale = C_first.norm()
    for prolongator, close in ((P_turned, True), (P, False)):
        difference = other.A.ptap(prolongator)
        difference.axpy(-1.0, C_first)
        apart = difference.norm() / scale
        print(f"\ncoarse operators apart ({'turned' if close else 'unturned'}): {apart:.2e}")
        assert (apart < 1e-10) == close
        difference.destroy()
    for obj in (P, P_turned, C_first):
        obj.destroy()
    first.destroy()
    other.destroy()
    jm.mesh.geometry.x[:] = x0


def test_a_pose_on_another_poses_prolongators_ends_where_its_own_solve_does(comm):
    config = configuration(capsule=False, dim=3)
    jm = initial_mesh(config, comm)
    args = (jm, config.joint)
    own = load_pose(*args, config.joint_at("90"), config.loading, config.solver, "90")
    shared = SharedHierarchy()
    load_pose(*args, config.joint_at("45"), config.loading, config.solver, "45", shared=shared)
    # The first pose keeps its prolongators where GAMG aggregated the bodies apart, which
    # it does where some rank owns cells of both rudiments.
    probe, _ = _solver(config, jm, jm.mesh.geometry.x.copy(), "45")
    aggregated_apart = probe._aggregate_apart
    probe.destroy()
    assert shared.empty != aggregated_apart
    if shared.empty:
        return
    on_shared = load_pose(
        *args, config.joint_at("90"), config.loading, config.solver, "90", shared=shared
    )
    shared.destroy()
    print(f"\nKrylov: own {own.krylov_iterations}, on the 45 pose's {on_shared.krylov_iterations}")
    tolerance = config.solver.contact.penetration_rtol
    assert on_shared.active_set_iterations == own.active_set_iterations
    assert on_shared.krylov_iterations == pytest.approx(own.krylov_iterations, rel=0.15)
    assert on_shared.force_mN == pytest.approx(own.force_mN, rel=tolerance)
    peak = np.max(np.abs(own.sigma_h))
    assert np.max(np.abs(on_shared.sigma_h - own.sigma_h)) < 1e-4 * peak


def _levels(A, prolongators):
    """The Galerkin products of A down the prolongators (coarsest first), coarsest first."""
    operators = []
    for P in reversed(prolongators):
        A = A.ptap(P)
        operators.append(A)
    return operators[::-1]


def _apart(A, B):
    """|A - B| / |B| (Frobenius)."""
    difference = A.duplicate(copy=True)
    difference.axpy(-1.0, B, structure=difference.Structure.DIFFERENT_NONZERO_PATTERN)
    apart = difference.norm() / B.norm()
    difference.destroy()
    return apart


def test_the_elastic_coarse_operators_plus_the_couplings_are_the_whole_operators(comm):
    config = configuration(capsule=False, dim=3)
    jm = initial_mesh(config, comm)
    solver, direction = _solver(config, jm, jm.mesh.geometry.x.copy(), "45")
    result = solver.solve_past_touch(direction, config.loading.indentation_mm, pairs=(0,))
    # The set-up of the settled set: its coarse operators are the split's, and K is the
    # whole operator they must be the Galerkin products of.
    solver.solve_fixed_set(result.load_displacement_mm, result.active, result.multiplier)
    hierarchy = solver.hierarchy()
    if hierarchy is None:
        solver.destroy()
        pytest.skip("each rank owns one body: GAMG aggregates the coupled operator itself")
    split = linear.coarse_operators(solver.ksp)
    whole = _levels(solver.K, hierarchy.prolongators)
    for level, (S, W, E) in enumerate(zip(split, whole, hierarchy.elastic)):
        apart, coupling = _apart(S, W), _apart(E, W)
        print(f"\nlevel {level}: split {apart:.1e} from whole; elastic alone {coupling:.1e}")
        assert apart < 1e-12
        assert coupling > 1e-4  # the coupling is in the operators: the check could fail
    for M in (*split, *whole):
        M.destroy()
    hierarchy.destroy()
    solver.destroy()


def test_a_pose_on_the_elastic_coarse_operators_ends_where_the_whole_galerkin_one_does(comm):
    config = configuration(capsule=False, dim=3)
    jm = initial_mesh(config, comm)
    args = (jm, config.joint, config.joint_at("90"), config.loading)
    whole_solver = dataclasses.replace(
        config.solver,
        contact=dataclasses.replace(config.solver.contact, elastic_coarse_operators=False),
    )
    split = load_pose(*args, config.solver, "90")
    whole = load_pose(*args, whole_solver, "90")
    print(f"\nKrylov: split {split.krylov_iterations}, whole {whole.krylov_iterations}")
    assert split.active_set_iterations == whole.active_set_iterations
    assert split.krylov_iterations == pytest.approx(whole.krylov_iterations, abs=2)
    assert split.force_mN == pytest.approx(whole.force_mN, rel=1e-6)
    peak = np.max(np.abs(whole.sigma_h))
    assert np.max(np.abs(split.sigma_h - whole.sigma_h)) < 1e-6 * peak
