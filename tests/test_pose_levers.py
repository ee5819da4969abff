"""benchmarks/pose_levers.py measures a pose on prolongators of another shape or pose
by the contact solver's multigrid of given prolongators (ContactSolver.use_prolongators,
which a run's shared poses use): on the pose's own prolongators that multigrid must
solve the pose as the shipped GAMG does, or the variants would measure the
replica, not the prolongators' origin. And its table gives each variant's share of
the cold time."""

import pytest

from benchmarks.pose_levers import Posed, markdown, prolongators_of
from runs.zones import initial_mesh
from tests.test_capsule import configuration


def test_a_pose_on_its_own_prolongators_solves_as_cold(comm):
    config = configuration(capsule=False, dim=3)
    posed = Posed(config, initial_mesh(config, comm))
    solver, direction = posed.solver("45")
    cold = posed.press(solver, direction)
    solver.destroy()
    prolongators = prolongators_of(posed, "45")
    solver, direction = posed.solver("45")
    solver.use_prolongators(prolongators)
    for P in prolongators:
        P.destroy()
    replica = posed.press(solver, direction)
    solver.destroy()
    print(f"\nKrylov per pass: cold {cold.krylov_iterations}, replica {replica.krylov_iterations}")
    # Where each rank owns one body GAMG aggregates the first set's operator, the
    # replica the operator without contact: the same solution, nearly the same work.
    assert replica.active_set_iterations == cold.active_set_iterations
    assert sum(replica.krylov_iterations) == pytest.approx(sum(cold.krylov_iterations), rel=0.15)
    tolerance = config.solver.contact.penetration_rtol
    assert replica.pair_forces[0] == pytest.approx(cold.pair_forces[0], rel=tolerance, abs=1e-12)


def test_the_table_gives_each_variant_its_share_of_the_cold_time():
    variant = {
        "variant": "settled-set",
        "active_set_iterations": 4,
        "krylov_iterations": 94,
        "pose_s": 13.5,
        "time_of_cold": 0.63,
        "sigma_h_apart_of_peak": 0.0042,
    }
    text = markdown({"code": "c", "ranks": 2, "cases": [{"case": "h", "variants": [variant]}]})
    assert "| h | settled-set | 4 | 94 | 13.5 | 0.63 | 0.42 % |" in text
