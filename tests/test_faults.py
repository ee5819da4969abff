"""Faults a long run meets: a write that fails, a damaged checkpoint, a stop asked for.

Each is met on a small 2D hinge (a static step, then two dynamic ones, one
sub-step a step, the coarse mesh), and each must leave nothing lost: the run
says what happened in one line, and `--resume` gives the numbers of an
uninterrupted run, digit for digit. The stop is sent from outside to a 2-rank
run through env/run, as a scheduler sends it, so that test runs in the serial
pass of the suite only (its mpirun would nest in the 2-rank pass).
"""

import errno
import os
import pathlib
import signal
import subprocess
import sys
import time

import dolfinx
import gmsh
import pytest
from mpi4py import MPI

from runs import checkpoint, output
from runs import simulate as simulate_module
from runs.config import load
from runs.metrics import is_timing, read_metrics
from runs.simulate import RunError, main, run

ROOT = pathlib.Path(__file__).resolve().parent.parent
FULL = os.strerror(errno.ENOSPC)
RUN = """name = "faulty"
[geometry]
kind = "hinge"
dim = 2
capsule = false
mesh = "coarse"
[poses]
45 = { sagittal_deg = 45.0 }
90 = { sagittal_deg = 90.0 }
[[phases]]
kind = "static"
steps = 1
poses = ["45"]
[[phases]]
kind = "dynamic"
steps = 2
poses = ["45", "90"]
[growth]
integrator = "fixed"
substeps = 1
max_strain_increment = 0.25
"""


def numbers(rows):
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """The run's file, and its uninterrupted run's rows (the same path on every rank)."""
    comm = MPI.COMM_WORLD
    made = str(tmp_path_factory.mktemp("faults")) if comm.rank == 0 else None
    folder = pathlib.Path(comm.bcast(made))
    path = folder / "faulty.toml"
    if comm.rank == 0:
        path.write_text(RUN)
    comm.barrier()
    whole = run(load(path), folder / "whole", comm=comm)
    return path, folder, numbers(whole)


@pytest.fixture
def quiet(monkeypatch):
    """main() without its signal handlers, which would outlive the test in pytest."""
    monkeypatch.setattr(simulate_module, "listen_for_stop", lambda: None)


# A write that fails at step 2, as a full disk fails it: the kind, where the fault is
# put, and the file the message must name.
def _fail_fields(monkeypatch):
    """HDF5's way: its part of a collective write fails on the last rank alone (the
    others' parts fitted), which prints its diagnostics on standard error."""
    original = output.write_fields

    def write_fields(path, *args, **kwargs):
        if path.name == "step-0002":
            xdmf_write = dolfinx.io.XDMFFile.write_function

            def failing(self, *a, **k):
                xdmf_write(self, *a, **k)  # collective: every rank takes part
                if MPI.COMM_WORLD.rank == MPI.COMM_WORLD.size - 1:
                    os.write(2, f"mca_fbtl_posix_pwritev: error in (p)write(v):{FULL}\n".encode())
                    os.write(2, b"HDF5-DIAG: Error detected in HDF5 (1.14.5)\n")
                    raise RuntimeError("Failed to write HDF5 local dataset into hyperslab.")

            monkeypatch.setattr(dolfinx.io.XDMFFile, "write_function", failing)
        return original(path, *args, **kwargs)

    monkeypatch.setattr(output, "write_fields", write_fields)
    return "fields/step-0002"


def _full(name):
    raise OSError(errno.ENOSPC, FULL, name)


def _fail_profiles(monkeypatch):
    original = output.write_profiles
    monkeypatch.setattr(
        output,
        "write_profiles",
        lambda path, rows: _full(path) if path.name == "step-0002.csv" else original(path, rows),
    )
    return "profiles/step-0002.csv"


def _fail_checkpoint(monkeypatch):
    original = gmsh.write
    monkeypatch.setattr(
        gmsh, "write", lambda name: _full(name) if "step-0002" in name else original(name)
    )
    return "checkpoint/step-0002.msh"


def _fail_metrics(monkeypatch):
    original = output.write_metrics

    def write_metrics(path, cols, rows):
        if int(rows[-1]["step"]) == 2:
            _full(path)
        original(path, cols, rows)

    monkeypatch.setattr(output, "write_metrics", write_metrics)
    return "metrics.csv"


def _fail_state(monkeypatch):
    original = checkpoint.write_text_atomically

    def write_text_atomically(path, text):
        if path.name == "state.json" and '"completed_steps": 2' in text:
            _full(path)
        original(path, text)

    monkeypatch.setattr(checkpoint, "write_text_atomically", write_text_atomically)
    return "state.json"


FAULTS = {
    "fields": _fail_fields,
    "profiles": _fail_profiles,
    "checkpoint": _fail_checkpoint,
    "metrics": _fail_metrics,
    "state": _fail_state,
}


@pytest.mark.parametrize("kind", FAULTS)
def test_a_failed_write_is_one_line_and_the_run_resumes(
    kind, case, quiet, monkeypatch, shared_tmp_path, capfd
):
    """A write that fails stops the run on every rank with exit code 2 and one line:
    the file, the reason, what is kept and the command that goes on; nothing that
    HDF5 printed reaches the terminal. The resume gives the uninterrupted run's
    numbers."""
    comm = MPI.COMM_WORLD
    path, _, whole = case
    out = shared_tmp_path
    capfd.readouterr()
    with monkeypatch.context() as patch:
        where = FAULTS[kind](patch)
        code = main([str(path), "--out", str(out)])
    printed, errors = capfd.readouterr()
    assert code == 2
    assert "HDF5" not in errors and FULL not in errors
    if comm.rank == 0:
        said = [line for line in printed.splitlines() if not line.startswith("[faulty")]
        assert len(said) == 1, said
        line = said[0]
        assert line.startswith(f"error: cannot write {out / 'faulty' / where}: {FULL}"), line
        assert "up to step 1 (t = 1 steps), the last completed" in line, line
        assert f"--out {out} --resume` goes on from there" in line, line
    if kind == "fields":
        log = (out / "faulty" / output.WRITE_LOG).read_text()
        assert "HDF5-DIAG" in log if comm.rank == comm.size - 1 else True
    assert not list((out / "faulty").rglob(".*partial*")), "a partial file was left behind"
    assert main([str(path), "--out", str(out), "--resume"]) == 0
    assert numbers(read_metrics(out / "faulty" / "metrics.csv")) == whole


@pytest.mark.parametrize("damage", [b"", b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n"])
def test_a_damaged_last_checkpoint_is_survived_from_the_one_before(
    damage, case, comm, shared_tmp_path, capsys
):
    """A resume whose last checkpoint cannot be read (emptied, or cut short) goes
    on from the sub-step before it, says which, and ends with the numbers and the
    mesh of the uninterrupted run."""
    path, folder, whole = case
    out = shared_tmp_path / "part"
    config = load(path)
    run(config, out, stop_after=2, comm=comm)
    last = out / checkpoint.read_state(out / "state.json")["mesh"]
    assert last.name == "step-0002.msh"
    comm.barrier()
    if comm.rank == 0:
        last.write_bytes(damage)
    comm.barrier()
    capsys.readouterr()
    resumed = run(config, out, resume=True, comm=comm)
    printed = capsys.readouterr().out
    if comm.rank == 0:
        assert f"checkpoint {last}: " in printed
        assert "going on from checkpoint/step-0001.msh (t = 1 steps)" in printed
    assert numbers(resumed) == whole
    final = pathlib.Path("checkpoint") / "step-0003.msh"
    assert (out / final).read_bytes() == (folder / "whole" / final).read_bytes()


def _damaged(path, out, comm, damage):
    """The run stopped after step 1, its files then damaged by damage(folder) on rank 0."""
    config = load(path)
    run(config, out, stop_after=1, comm=comm)
    comm.barrier()
    if comm.rank == 0:
        damage(out)
    comm.barrier()
    return config


def _unreadable_meshes(out):
    for name in ("step-0000.msh", "step-0001.msh"):
        (out / "checkpoint" / name).write_bytes(b"not a mesh\n")


def test_a_damaged_checkpoint_with_none_intact_before_it_is_refused(case, comm, shared_tmp_path):
    out = shared_tmp_path / "part"
    config = _damaged(case[0], out, comm, _unreadable_meshes)
    refused = r"faulty step 1: cannot start from the last completed step: checkpoint .*step-0000"
    with pytest.raises(RunError, match=refused):
        run(config, out, resume=True, comm=comm)


def test_a_damaged_state_is_refused_with_its_name(case, comm, shared_tmp_path):
    out = shared_tmp_path / "part"
    config = _damaged(
        case[0], out, comm, lambda out: (out / "state.json").write_text('{"completed_steps": 1')
    )
    with pytest.raises(checkpoint.CheckpointError, match=r"state\.json cannot be read"):
        run(config, out, resume=True, comm=comm)


# The stop asked for: a 2-rank run through env/run (its host path: the suite runs
# inside the environment already), as a scheduler starts and stops it.
TIMEOUT_S = 240


def _long(path):
    """The run with twelve dynamic steps: long enough to be stopped in (some 4 s)."""
    longer = path.with_name("faulty-long.toml")
    longer.write_text(path.read_text().replace("steps = 2\n", "steps = 12\n"))
    return longer


def _launch(path, out, *extra, ranks=2):
    command = ["env/run", "mpirun", "-n", str(ranks), sys.executable, "-m", "runs.simulate"]
    command += [str(path), "--out", str(out), *extra]
    env = dict(os.environ, JOINT_ENV="host")
    return subprocess.Popen(
        command,
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def _finish(process):
    try:
        printed, _ = process.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        printed, _ = process.communicate()
        pytest.fail(f"the run hung for {TIMEOUT_S} s: {printed}")
    return process.returncode, printed


def _time_done(state_path):
    try:
        state = checkpoint.read_state(state_path)
    except checkpoint.CheckpointError:  # read between the write and the rename
        return -1.0
    return -1.0 if state is None else state.get("time_steps", state["completed_steps"])


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own mpirun: serial pass only")
@pytest.mark.parametrize("ranks", [1, 2])
def test_a_stop_asked_for_is_a_clean_stop_that_resumes_digit_for_digit(ranks, case, tmp_path):
    """SIGTERM (and SIGINT) sent to the process group of `env/run mpirun -n R ...`
    while the run grows: the ranks drop the sub-step in progress, say what is kept
    and how to go on, and exit with 128 + the signal; the resume matches an
    uninterrupted run on as many ranks digit for digit."""
    path = _long(case[0])
    code, printed = _finish(_launch(path, tmp_path / "whole", ranks=ranks))
    assert code == 0, printed
    whole = numbers(read_metrics(tmp_path / "whole" / "faulty" / "metrics.csv"))
    # Where the stop comes: in the first sub-step (the run's start written), in the
    # dynamic phase's first solves, half way. Before its start is written a run has
    # nothing to keep.
    stopped = 0
    for n, (sig, after) in enumerate(
        [(signal.SIGTERM, 0.0), (signal.SIGTERM, 1.0), (signal.SIGINT, 6.0)]
    ):
        out = tmp_path / f"stopped-{n}"
        process = _launch(path, out, ranks=ranks)
        state = out / "faulty" / "state.json"
        started = time.monotonic()
        while _time_done(state) < after and process.poll() is None:
            assert time.monotonic() - started < TIMEOUT_S
            time.sleep(0.05)
        if process.poll() is not None:
            continue  # it ended before the stop: nothing to stop (a slow start, say)
        time.sleep(0.05)  # into the next sub-step's solves
        os.killpg(process.pid, sig)
        code, printed = _finish(process)
        if code == 0:
            continue  # the stop came after the last write
        assert code == 128 + sig, printed
        said = [line for line in printed.splitlines() if line.startswith("stopped on")]
        name = signal.Signals(sig).name
        assert len(said) == 1 and said[0].startswith(f"stopped on {name}"), printed
        assert f"--out {out} --resume` goes on from there" in said[0], said
        code, printed = _finish(_launch(path, out, "--resume", ranks=ranks))
        assert code == 0, printed
        assert numbers(read_metrics(out / "faulty" / "metrics.csv")) == whole
        stopped += 1
    assert stopped >= 2, "the runs ended before most stops: the test stopped too little"


# The Slurm scripts of runs/cluster/, run as Slurm runs them: from the checkout
# (SLURM_SUBMIT_DIR), on SLURM_NTASKS ranks, the stop signal sent to the script
# alone (`--signal=B:TERM@...`); no SLURM_JOB_ID, so nothing is requeued.
def _batch(script, *args, **slurm):
    env = dict(os.environ, JOINT_ENV="host", SLURM_SUBMIT_DIR=str(ROOT), SLURM_NTASKS="2")
    env.update(slurm)
    return subprocess.Popen(
        ["bash", str(ROOT / "runs" / "cluster" / script), *map(str, args)],
        cwd="/",
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own mpirun: serial pass only")
def test_the_slurm_run_script_runs_resumes_and_stops_on_its_signal(case, tmp_path):
    """runs/cluster/run.sbatch: its command line grows the run on 2 ranks; the batch
    signal stops it cleanly (exit 143); the same line goes on to the numbers of the
    run made whole, and once finished does nothing more."""
    path = _long(case[0])
    code, printed = _finish(_batch("run.sbatch", path, "--out", tmp_path / "whole"))
    assert code == 0, printed
    whole = numbers(read_metrics(tmp_path / "whole" / "faulty" / "metrics.csv"))
    assert int(whole[-1]["step"]) == 13
    out = tmp_path / "stopped"
    process = _batch("run.sbatch", path, "--out", out)
    started = time.monotonic()
    while _time_done(out / "faulty" / "state.json") < 2.0 and process.poll() is None:
        assert time.monotonic() - started < TIMEOUT_S
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)  # to the batch shell alone, as B: sends it
    code, printed = _finish(process)
    assert code == 143, printed
    assert "stopped on SIGTERM" in printed, printed
    for _ in range(2):
        code, printed = _finish(_batch("run.sbatch", path, "--out", out))
        assert code == 0, printed
        assert numbers(read_metrics(out / "faulty" / "metrics.csv")) == whole


@pytest.mark.skipif(MPI.COMM_WORLD.size > 1, reason="starts its own mpirun: serial pass only")
def test_the_slurm_study_script_takes_its_case_from_the_array_index(tmp_path):
    """runs/cluster/study.sbatch: job N of the array runs the study's N-th case (here
    read back only, with nothing finished: the tables are left as they are); an
    index past the study's cases stops the job, naming why."""
    args = ["--dim", "2", "--levels", "2", "--runs", "biological-2d", "--report-only"]
    args += ["--out", tmp_path / "out", "--results", tmp_path / "results"]
    code, printed = _finish(_batch("study.sbatch", *args, SLURM_ARRAY_TASK_ID="1"))
    assert code == 0, printed
    code, printed = _finish(_batch("study.sbatch", *args, SLURM_ARRAY_TASK_ID="99"))
    assert code != 0 and "no such case in the study" in printed, printed
