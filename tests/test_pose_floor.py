"""The floor of a pose (solvers/joint_pose.py, benchmarks/pose_floor.py): timing it
leaves the pose as it was, and its table says each case's ratio; a whole run's
benchmark (benchmarks/simulation.py) measures its own after the run, and the
table of runs gives the run's time in floors."""

import json

import numpy as np

from benchmarks import tables
from benchmarks.pose_floor import markdown
from benchmarks.simulation import floor
from runs.simulate import run
from runs.zones import initial_mesh
from solvers.joint_pose import load_pose
from tests.test_capsule import configuration


def test_the_floor_is_one_cold_solve_and_leaves_the_pose_as_it_was(comm):
    config = configuration(capsule=False)
    jm = initial_mesh(config, comm)
    args = (jm, config.joint, config.joint_at("45"), config.loading, config.solver, "45")
    plain, timed = load_pose(*args), load_pose(*args, floor=True)
    assert np.array_equal(plain.sigma_h, timed.sigma_h)
    assert (plain.force_mN, plain.krylov_iterations) == (timed.force_mN, timed.krylov_iterations)
    assert "floor_s" not in plain.timings
    assert 0 < timed.timings["floor_s"] < timed.timings["solve_s"] + timed.timings["floor_s"]
    assert timed.timings["floor_krylov_iterations"] > 0


def test_the_table_gives_each_case_its_ratio():
    case = {
        "case": "hinge-45-step2",
        "cells": 47010,
        "pose_s": 94.3,
        "active_set_iterations": 17,
        "krylov_iterations": 342,
        "floor_s": 12.6,
        "floor_krylov_iterations": 40,
        "ratio": 94.3 / 12.6,
    }
    text = markdown({"code": "c", "ranks": 2, "cases": [case]})
    assert "| hinge-45-step2 | 47010 | 94.3 | 17 | 342 | 12.6 | 40 | 7.5 |" in text


def test_a_run_is_timed_against_the_floor_of_its_last_shape(comm, shared_tmp_path):
    config = configuration(capsule=False)
    folder = shared_tmp_path / "run"
    run(config, folder, comm=comm)
    yardstick = floor(config, folder, config.steps, comm)
    # The last step is dynamic: its phase's first pose, solved again on the last shape.
    assert (yardstick["pose"], yardstick["after_step"]) == ("45", 2)
    assert yardstick["active_set_iterations"] >= 1
    assert 0 < yardstick["floor_krylov_iterations"] <= yardstick["krylov_iterations"]


def test_the_table_of_runs_gives_the_total_in_floors(tmp_path):
    result = {
        "config": "ball_and_socket-3d-share80",
        "ranks": 2,
        "mesh": "MeshSize(size_mm=0.0625, contact_facets=8)",
        "steps": 10,
        "steps_run": 10,
        "total_s": 1700.0,
        "totals": {
            "contact_s": 1600.0,
            "growth_s": 90.0,
            "remesh_s": 0.0,
            "output_s": 10.0,
            "wall_s": 1700.0,
        },
        "contact_s_per_pose": 1600.0 / 43,
        "floor": {"floor_s": 17.0},
        "in_floors": {"total": 100.0},
        "per_step": [],
        "code": "c",
    }
    (tmp_path / "simulation-ball_and_socket-3d-share80-2ranks.json").write_text(json.dumps(result))
    assert "| 37.21 s | 17.00 s (100) | c |" in tables.simulations(tmp_path)
