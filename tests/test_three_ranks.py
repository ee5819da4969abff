"""More ranks than 2: a coarse 3D hinge on 3 ranks gives the numbers of 2.

The suite's own 1-against-2 test (test_simulate.py) is 2D; the 3D runs are
the ones a user takes to a cluster, where a partition into 3 cuts the contact
zone, the stimulus filter and the growth solve along other faces. Each run is
`python3 -m runs.simulate` in a child process (`mpirun -n 2` and `-n 3`, the
third rank oversubscribed on a 2-core machine: env/run allows it), so this
test runs in the serial pass of the suite only, as test_bad_input.py's do.

The tolerance is the contact solve's own, penetration_rtol (1e-4): the
augmented-Lagrangian updates stop once the penetration is within that
fraction of the indentation, and the force, sigma_h and all that grows from
them are fixed to that fraction, wherever in it each partition's solve
stops (measured: 4.5e-6 apart in the force; test_simulate's 2D 1-against-2
holds to 1e-6, but in 3D GAMG aggregates with the partition, and each solve
stops elsewhere within its tolerance). A point that joins the contact on one
partition and not on the other moves the force by up to the active set's
tolerance (2e-3 of the load) and fails the test.
"""

import csv
import pathlib
import subprocess
import sys

import pytest
from mpi4py import MPI

from runs.metrics import is_timing
from solvers.contact import ContactParameters

ROOT = pathlib.Path(__file__).resolve().parent.parent
TIMEOUT_S = 900
RTOL = ContactParameters().penetration_rtol

# The shipped 3D reading (runs/hinge-3d-share80.toml) on the coarse mesh, one static step:
# contact, stress recovery, the stimulus filter, the calibration of w, growth and warp.
RUN = """name = "hinge-3d-ranks"
[geometry]
kind = "hinge"
dim = 3
capsule = false
mesh = "coarse"
start_pose = "45"
[poses]
45 = { sagittal_deg = 45.0 }
[[phases]]
kind = "static"
steps = 1
poses = ["45"]
[growth]
biological_share = 0.8
stimulus_length_mm = 0.1
integrator = "fixed"
substeps = 1
max_strain_increment = 0.1
"""


def grown(folder: pathlib.Path, ranks: int) -> list[dict]:
    """metrics.csv of the run on `ranks` ranks, without its times."""
    command = ["mpirun", "-n", str(ranks), sys.executable, "-m", "runs.simulate"]
    command += [str(folder.parent / "run.toml"), "--out", str(folder)]
    try:
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as error:
        pytest.fail(f"{' '.join(command)} hung for {TIMEOUT_S} s: {error.stdout!r}")
    assert done.returncode == 0, done.stdout + done.stderr
    with open(folder / "hinge-3d-ranks" / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if not is_timing(k)} for r in csv.DictReader(f)]


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own mpirun: serial pass only")
def test_three_ranks_give_the_numbers_of_two_on_a_coarse_3d_hinge(tmp_path):
    (tmp_path / "run.toml").write_text(RUN)
    two, three = grown(tmp_path / "two", 2), grown(tmp_path / "three", 3)
    assert len(two) == len(three) == 2  # the start and the grown step
    compared = 0
    for a, b in zip(two, three):
        for key, value in a.items():
            if key in ("phase", "remeshed") or value == "" or key.endswith("iterations"):
                continue
            assert float(b[key]) == pytest.approx(float(value), rel=RTOL, abs=1e-12), key
            compared += 1
    assert compared > 40  # forces, peaks, volumes, curvatures, w, quality
