"""The paper's findings on the shipped 2D runs (docs/model.md section 5).

The runs with the paper's biological share (0.8) are judged; the README
reports the same table. Where a run disagrees with the paper the test is a
strict xfail: it documents the disagreement, and fails once the model
starts to agree, so that the README gets updated.
"""

import pytest
from mpi4py import MPI

from runs import config as run_config
from runs.outcomes import assess
from runs.simulate import run

RUNS = ["biological-2d", "hinge-2d-share80", "ball_and_socket-2d-share80", "paralysis-2d-share80",
        "paralysis-2d-minus60-share80"]

pytestmark = pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="2D runs judged once, serially; "
                                "1 against 2 ranks is test_simulate's")


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper-2d")
    rows = {name: run(run_config.load(name), folder / name, comm=MPI.COMM_SELF) for name in RUNS}
    assert all(len(r) == 11 for r in rows.values())
    return {(o.run, o.statement): o for o in assess(rows, dim=2, suffix="-share80")}


def check(outcomes, run_name, statement):
    outcome = outcomes[(run_name, statement)]
    assert outcome.holds, f"{run_name}: {statement}: {outcome.measured}"


def test_biological_growth_keeps_surfaces_convex(outcomes):
    check(outcomes, "biological-2d", "both joint surfaces stay convex")


def test_hinge_grows_more_posteriorly(outcomes):
    check(outcomes, "hinge-2d-share80", "more proximal growth posteriorly than anteriorly")


def test_paralysis_flattens_both_surfaces(outcomes):
    check(outcomes, "paralysis-2d-share80", "both surfaces flatter than biological-only")


@pytest.mark.xfail(strict=True, reason="disagrees with the paper: the distal cap, loaded at its apex in "
                   "every pose, grows more convex (README, Results)")
def test_hinge_distal_surface_flattens(outcomes):
    check(outcomes, "hinge-2d-share80", "distal surface flatter than biological-only, or concave")


@pytest.mark.xfail(strict=True, reason="disagrees with the paper: the plate's centre, compressed most in "
                   "the neutral pose, grows most and bulges (README, Results)")
def test_ball_and_socket_plate_turns_concave(outcomes):
    check(outcomes, "ball_and_socket-2d-share80", "the flat proximal surface turns concave")


@pytest.mark.xfail(strict=True, reason="disagrees with the paper: at -60 degrees only the distal surface "
                   "flattens (README, Results)")
def test_paralysis_at_minus_60_flattens_both_surfaces(outcomes):
    check(outcomes, "paralysis-2d-minus60-share80", "both surfaces flatter than biological-only")
