"""Bad input from the command line, as a new user gives it: each stops the run
with a named error (`error: ...` on stdout) and exit code 2, serially and on
2 ranks, never an MPI abort or a hang.

Each case runs `python3 -m runs.simulate` in a child process (under `mpirun -n
2` for 2 ranks), so these tests run in the serial pass of the suite only: an
`mpirun` inside the 2-rank pass would nest.
"""

import pathlib
import re
import subprocess
import sys

import pytest

from runs.config import config_text, load

ROOT = pathlib.Path(__file__).resolve().parent.parent
TIMEOUT_S = 180  # a hang fails the test instead of the suite

RUN = """name = "{name}"
[geometry]
kind = "paralysis"
dim = {dim}
capsule = false
mesh = {mesh}
{rudiment}
[poses]
axial = {{ sagittal_deg = 0.0 }}
[[phases]]
kind = "static"
steps = 1
poses = ["axial"]
"""


def toml(name="bad", dim="2", mesh='"coarse"', rudiment=""):
    return RUN.format(name=name, dim=dim, mesh=mesh, rudiment=rudiment)


def simulate(args, ranks, cwd):
    """Run the simulator in a child process: (exit code, stdout, stderr)."""
    command = [sys.executable, "-m", "runs.simulate", *map(str, args)]
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    try:
        done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as error:
        pytest.fail(
            f"{' '.join(command)} hung for {TIMEOUT_S} s: {error.stdout!r} {error.stderr!r}"
        )
    return done.returncode, done.stdout, done.stderr


def interrupted_run(folder, text, checkpoint_bytes):
    """A run folder as a stopped run leaves it, the checkpoint it resumes from
    replaced by `checkpoint_bytes` (None: missing). Its config.toml is what the
    run of bad.toml (beside `folder`) records."""
    run = folder / "bad"
    (run / "checkpoint").mkdir(parents=True)
    (run / "config.toml").write_text(config_text(load(folder.parent / "bad.toml")))
    (run / "state.json").write_text(
        '{"completed_steps": 0, "completed_substeps": 0, '
        '"mesh": "checkpoint/step-0000.msh", "rest_approach_mm": 0.2}\n'
    )
    if checkpoint_bytes is not None:
        (run / "checkpoint" / "step-0000.msh").write_bytes(checkpoint_bytes)


# (case, TOML text, how to lay the output folder out, extra arguments, the message expected)
CASES = [
    (
        "float-dim",
        toml(dim="2.0"),
        None,
        [],
        r"geometry\.dim = 2\.0 is out of range: allowed 2 or 3",
    ),
    (
        "bool-radius",
        toml(rudiment="rudiment = { radius_mm = true }"),
        None,
        [],
        r"geometry\.rudiment\.radius_mm = True is out of range: allowed a number > 0",
    ),
    (
        "parent-name",
        toml(name=".."),
        None,
        [],
        r"name = '\.\.' is out of range: allowed a plain folder name",
    ),
    (
        "text-far-ratio",
        toml(mesh='{ size_mm = 0.15, far_ratio = "x" }'),
        None,
        [],
        r"geometry\.mesh\.far_ratio = 'x' is out of range: allowed a number >= 1",
    ),
    (
        "missing-checkpoint",
        toml(),
        lambda out, text: interrupted_run(out, text, None),
        ["--resume"],
        r"bad step 1: cannot start from the last completed step: "
        r"checkpoint .*step-0000\.msh: no such file",
    ),
    (
        "unreadable-checkpoint",
        toml(),
        lambda out, text: interrupted_run(out, text, b"not a mesh\n"),
        ["--resume"],
        r"bad step 1: cannot start from the last completed step: checkpoint .*step-0000\.msh: ",
    ),
    (
        "folder-is-a-file",
        toml(),
        lambda out, text: (out / "bad").write_text("in the way\n"),
        [],
        r"cannot create the run's folders in .*bad: ",
    ),
]


@pytest.mark.parametrize("ranks", [1, 2])
@pytest.mark.parametrize("case, text, layout, extra, message", CASES, ids=[c[0] for c in CASES])
def test_bad_input_stops_with_a_named_error(
    comm, tmp_path, ranks, case, text, layout, extra, message
):
    if comm.size > 1:
        pytest.skip("starts its own serial and 2-rank runs")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    if layout is not None:
        layout(out, text)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stdout, stderr = simulate([path, "--out", out, *extra], ranks, ROOT)
    assert "MPI_ABORT" not in stdout + stderr and "Traceback" not in stdout + stderr, (
        stdout + stderr
    )
    assert code == 2, stdout + stderr
    errors = [line for line in stdout.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and re.match(r"error: " + message, errors[0]), stdout
    # Nothing written beside --out (a name of ".." once wrote the run into its parent).
    assert sorted(p.name for p in tmp_path.iterdir()) == before
