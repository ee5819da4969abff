"""The paper's findings on the shipped 2D runs (docs/model.md section 5).

The runs with the paper's biological share (0.8) are judged, at the shipped
mesh and growth sub-steps, which docs/convergence-2d.md shows converged for
these verdicts; docs/results.md reports the same table. Where a run
disagrees with the paper the test is a strict xfail: it documents the
disagreement, and fails once the model starts to agree, so that the docs
get updated.
"""

import pathlib

import pytest
from mpi4py import MPI

from runs import config as run_config
from runs.measures.outcomes import assess
from runs.simulate import run

RUNS = [
    "biological-2d",
    "hinge-2d-share80",
    "ball_and_socket-2d-share80",
    "paralysis-2d-share80",
    "paralysis-2d-minus60-share80",
]

pytestmark = pytest.mark.skipif(
    MPI.COMM_WORLD.size == 1,
    reason="2D runs judged once, on 2 ranks as the runs are made; 1 against 2 ranks is "
    "test_simulate's",
)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    comm = MPI.COMM_WORLD
    folder = str(tmp_path_factory.mktemp("paper-2d")) if comm.rank == 0 else None
    folder = pathlib.Path(comm.bcast(folder, root=0))
    rows = {name: run(run_config.load(name), folder / name, comm=comm) for name in RUNS}
    assert all(int(r[-1]["step"]) == run_config.load(name).steps for name, r in rows.items())
    return {(o.run, o.statement): o for o in assess(rows, dim=2, suffix="-share80")}


# A verdict counts only with a margin past what the mesh and the sub-step move
# it by (docs/convergence-2d.md: 0.5 um for a depth; a ratio to 0.005).
MARGIN = {"um": 0.5, "1": 0.005}


def check(outcomes, run_name, statement):
    outcome = outcomes[(run_name, statement)]
    assert outcome.margin > MARGIN[outcome.unit], f"{run_name}: {statement}: {outcome.measured}"


def _disagrees(reason):
    return pytest.mark.xfail(
        strict=True, reason=f"disagrees with the paper: {reason} (docs/results.md)"
    )


@pytest.mark.parametrize(
    "run_name, statement",
    [
        ("biological-2d", "both joint surfaces stay convex"),
        ("hinge-2d-share80", "more proximal growth posteriorly than anteriorly"),
        ("paralysis-2d-share80", "both surfaces flatter than biological-only"),
        ("ball_and_socket-2d-share80", "the distal head stays convex"),
        pytest.param(
            "hinge-2d-share80",
            "distal surface slightly concave at the midline",
            marks=_disagrees(
                "the distal cap, loaded at its apex in every pose, keeps a convex midline"
            ),
        ),
        pytest.param(
            "ball_and_socket-2d-share80",
            "the flat proximal surface turns concave",
            marks=_disagrees("the plate's centre, compressed most in the neutral pose, bulges"),
        ),
        pytest.param(
            "paralysis-2d-minus60-share80",
            "both surfaces flatter than biological-only",
            marks=_disagrees("at -60 degrees only the distal surface flattens"),
        ),
    ],
)
def test_the_papers_findings(outcomes, run_name, statement):
    check(outcomes, run_name, statement)
