"""The floor of a pose (solvers/joint_pose.py, benchmarks/pose_floor.py): timing it
leaves the pose as it was, and its table says each case's ratio."""

import numpy as np

from benchmarks.pose_floor import markdown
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
