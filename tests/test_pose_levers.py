"""benchmarks/pose_levers.py measures a pose on the hierarchy of another shape or pose
by the contact solver's multigrid of a given hierarchy (ContactSolver.use_hierarchy,
which a run's shared poses use): on the pose's own hierarchy that multigrid must
solve the pose as the shipped GAMG does, with the elastic coarse operators kept or
with PETSc's Galerkin products of the whole operator, or the variants would measure
the replica, not the hierarchy's origin. And its table gives each variant's share of
the cold time."""

import pytest

from benchmarks.pose_levers import Posed, hierarchy_of, markdown
from runs.zones import initial_mesh
from tests.test_capsule import configuration


@pytest.mark.parametrize("elastic", [True, False], ids=["elastic-kept", "whole-galerkin"])
def test_a_pose_on_its_own_hierarchy_solves_as_cold(comm, elastic):
    config = configuration(capsule=False, dim=3)
    posed = Posed(config, initial_mesh(config, comm))
    solver, direction = posed.solver("45")
    cold = posed.press(solver, direction)
    solver.destroy()
    hierarchy = hierarchy_of(posed, "45")
    if not elastic:
        for E in hierarchy.elastic:
            E.destroy()
        hierarchy.elastic = None
    solver, direction = posed.solver("45")
    solver.use_hierarchy(hierarchy)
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
