"""benchmarks/time_split.py: the pose profile's table says, per active-set pass,
which kind of solve it was and how the set moved."""

from benchmarks.time_split import markdown


def pass_record(krylov, accurate, changed, active, penetration):
    return {
        "krylov": krylov,
        "assembly_s": 0.1,
        "solve_s": 2.0,
        "accurate": accurate,
        "changed": changed,
        "active": active,
        "penetration_mm": penetration,
    }


def test_a_pose_only_profile_tables_each_pass_and_its_set():
    timings = {
        "solve_s": 10.0,
        "into_pose_s": 0.1,
        "pairing_s": 0.2,
        "elastic_assembly_s": 1.0,
        "assembly_s": 0.2,
        "postprocess_s": 0.1,
        "passes": [pass_record(38, False, 649, 1649, 0.0), pass_record(16, True, 2, 635, 3.1e-7)],
    }
    result = {
        "config": "hinge-3d-share80",
        "code": "c",
        "ranks": 2,
        "pose": {
            "pose": "45",
            "mesh": "step-0002.msh",
            "mesh_s": 0.5,
            "cells": 47010,
            "active_set_iterations": 2,
            "krylov_iterations": 54,
            "timings": timings,
            "petsc": {"KSPSolve": 8.0, "PCSetUp": 2.0},
        },
        "substeps": None,
    }
    text = markdown(result)
    assert "mesh step-0002.msh of 47010 cells" in text
    assert "| 1 | loose | 38 | 649 | 1649 | 0.0e+00 |" in text
    assert "| 2 | accurate | 16 | 2 | 635 | 3.1e-07 |" in text
    assert "sub-step" not in text
