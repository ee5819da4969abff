"""Warm starts of the contact solve (solvers/warm_start.py): the keys name each dof
and each contact row once, on any number of ranks; a solve started from a nearby
problem's state ends where a cold one does."""

import numpy as np
import pytest
from mpi4py import MPI

from solvers import warm_start
from solvers.contact import ContactParameters
from solvers.elasticity import displacement_space
from solvers.linear import LinearSolverParameters
from tests import hertz_geometries
from tests.test_contact import INDENTATION_MM, _down, _solver

WARM = ContactParameters(warm_start=True)


def _mesh(comm):
    return hertz_geometries.sphere_on_plane(comm, dim=2, h_contact_mm=0.01, zone_mm=0.1)


def test_match_finds_equal_rows():
    known = np.array([[3, 1], [2, 2], [5, -1]])
    wanted = np.array([[2, 2], [4, 4], [5, -1], [3, 1]])
    assert warm_start.match(known, wanted).tolist() == [1, -1, 2, 0]
    assert warm_start.match(known[:0], wanted).tolist() == [-1] * 4


@pytest.mark.parametrize("degree", [1, 2])
def test_keys_name_each_block_dof_once(comm, degree):
    """Every owned block dof has a key of its own over all ranks: vertex dofs their
    vertex's input id, edge dofs their edge's two ids; and the keys are those of the
    same mesh on one rank."""
    mesh, _, _ = _mesh(comm)
    V = displacement_space(mesh, degree)
    n = V.dofmap.index_map.size_local
    keys = warm_start.block_dof_keys(V)
    every = np.concatenate(comm.allgather(keys[:n]))
    assert len(np.unique(every, axis=0)) == len(every) == V.dofmap.index_map.size_global
    on_vertex = every[:, -1] == -1 if degree > 1 else np.ones(len(every), bool)
    assert np.count_nonzero(on_vertex) == mesh.geometry.index_map().size_global
    if degree > 1:
        assert np.all(every[~on_vertex, 0] < every[~on_vertex, 1])
    if comm.size > 1:
        serial_mesh, _, _ = _mesh(MPI.COMM_SELF)
        serial = warm_start.block_dof_keys(displacement_space(serial_mesh, degree))
        assert np.array_equal(np.unique(serial, axis=0), np.unique(every, axis=0))


def test_degree_3_keeps_no_displacement(comm):
    """P3 has two dofs on an edge, whose order would follow the distribution."""
    mesh, _, _ = _mesh(comm)
    assert warm_start.block_dof_keys(displacement_space(mesh, 3)) is None


def _solve(comm, indentation_mm, warm=None, parameters=WARM):
    mesh, cells, facets = _mesh(comm)
    solver = _solver(
        mesh,
        cells,
        facets,
        parameters=parameters,
        linear_parameters=LinearSolverParameters(options_prefix="warm_"),
    )
    try:
        result = solver.solve(indentation_mm * _down(2), warm=warm)
        return {
            "force": float(result.contact_force[-1]),
            "sigma_h": result.sigma_h.x.array.copy(),
            "passes": result.active_set_iterations,
            "krylov": sum(result.krylov_iterations),
            "warm": result.warm,
            "state": warm_start.gathered(result.state, comm),
        }
    finally:
        solver.destroy()


def _peak(comm, sigma_h):
    return comm.allreduce(float(np.max(np.abs(sigma_h), initial=0.0)), op=MPI.MAX)


def _largest(comm, values):
    return comm.allreduce(float(np.max(np.abs(values), initial=0.0)), op=MPI.MAX)


def test_a_warm_solve_ends_where_a_cold_one_does(comm):
    """From the state of the solve at 80 % of the indentation, the solve at the full
    indentation gives the cold solve's force and sigma_h to the contact tolerance
    (1e-4 of the load for the gap, a pressure error of about eps x that), in no more
    active-set passes and fewer Krylov iterations (a set of facets settles this cold
    solve in 4 passes already); with warm_start = false the state is ignored."""
    nearby = _solve(comm, 0.8 * INDENTATION_MM)
    cold = _solve(comm, INDENTATION_MM)
    warm = _solve(comm, INDENTATION_MM, warm=nearby["state"])
    ignored = _solve(
        comm, INDENTATION_MM, warm=nearby["state"], parameters=ContactParameters(warm_start=False)
    )
    peak = _peak(comm, cold["sigma_h"])
    difference = _largest(comm, warm["sigma_h"] - cold["sigma_h"]) / peak
    print(
        f"\nwarm against cold: force {warm['force'] / cold['force'] - 1:.1e}, sigma_h "
        f"{difference:.1e} of the peak; passes {warm['passes']} against {cold['passes']}, "
        f"Krylov {warm['krylov']} against {cold['krylov']}"
    )
    assert warm["warm"] and not cold["warm"] and not ignored["warm"]
    assert warm["force"] == pytest.approx(cold["force"], rel=1e-4)
    assert difference < 1e-3
    assert warm["passes"] <= cold["passes"] and warm["krylov"] < cold["krylov"]
    assert ignored["passes"] == cold["passes"] and ignored["force"] == cold["force"]


def _rows(state):
    """{row key: (active set, multiplier)} of a gathered state."""
    return {
        tuple(k): (tuple(a), m) for k, a, m in zip(state.row_keys, state.active, state.multiplier)
    }


def test_a_facet_set_settles_where_it_would_from_any_start(comm):
    """active_set = "facets": the problem of fixed multipliers is convex, so the state a
    solve settles on does not depend on where its passes start. From the rigid guess,
    from the state at 80 % of the indentation, and from a state that presses every
    paired facet with twice the largest multiplier, the solve ends on the same facets,
    with the cold force and sigma_h to the contact tolerance."""
    facets = ContactParameters(warm_start=True, active_set="facets")
    cold = _solve(comm, INDENTATION_MM, parameters=facets)
    nearby = _solve(comm, 0.8 * INDENTATION_MM, parameters=facets)["state"]
    state = cold["state"]
    pressing = warm_start.ContactState(
        state.dof_keys,
        state.u,
        state.row_keys,
        np.ones_like(state.active),
        np.full_like(state.multiplier, 2 * state.multiplier.max()),
    )
    peak = _peak(comm, cold["sigma_h"])
    for start in (nearby, pressing):
        warm = _solve(comm, INDENTATION_MM, warm=start, parameters=facets)
        ends, settled = _rows(warm["state"]), _rows(state)
        assert warm["warm"] and ends.keys() == settled.keys()
        assert all(ends[k][0] == settled[k][0] for k in ends)
        assert warm["force"] == pytest.approx(cold["force"], rel=1e-4)
        assert _largest(comm, warm["sigma_h"] - cold["sigma_h"]) < 1e-3 * peak


def test_a_state_from_two_ranks_starts_a_serial_solve(comm):
    """The state is named by input ids, not dof numbers: the state a 2-rank solve ended
    in is the serial solve's, key for key, to the solver's tolerance, and starts a
    serial solve that ends where the serial cold one does."""
    if comm.size == 1:
        pytest.skip("needs mpirun -n 2")
    parallel = _solve(comm, 0.8 * INDENTATION_MM)["state"]
    if comm.rank == 0:
        serial = _solve(MPI.COMM_SELF, 0.8 * INDENTATION_MM)["state"]
        blocks = warm_start.match(parallel.dof_keys, serial.dof_keys)
        rows = warm_start.match(parallel.row_keys, serial.row_keys)
        assert np.all(blocks >= 0) and len(blocks) == len(parallel.dof_keys)
        assert np.all(rows >= 0)
        scale = np.max(np.abs(serial.u))
        assert np.max(np.abs(parallel.u[blocks] - serial.u)) < 1e-5 * scale
        cold = _solve(MPI.COMM_SELF, INDENTATION_MM)
        warm = _solve(MPI.COMM_SELF, INDENTATION_MM, warm=parallel)
        assert warm["warm"] and warm["force"] == pytest.approx(cold["force"], rel=1e-4)
        assert np.max(np.abs(warm["sigma_h"] - cold["sigma_h"])) < 1e-3 * _peak(
            MPI.COMM_SELF, cold["sigma_h"]
        )
    comm.barrier()
