"""The environment's scripts on paths that the cached root hides from CI.

CI and every development machine already hold the built root, so env/setup's
first build never runs there. These tests run env/setup's own file on a cache
folder of their own, with the slow build (mmdebstrap) replaced by a stub that
makes an empty root, so that the cold path, the rebuild of a new package list
and the clean-up of older roots are exercised in every `make test`. env/run's
choice of what to share with the environment is checked through its
JOINT_ENV_PRINT mode; env/check-outside runs a real simulation outside the
checkout through it (docs/verification.md, the environment).

Inside env/run's sandbox (serially and on 2 ranks) the tests below check what a
run may change: the root not at all, HOME (/root), a folder beside the root, yes.
In the serial pass a stop sent to `env/run mpirun` (its process group, as a
scheduler sends it) is checked to reach the ranks as SIGUSR1/SIGUSR2, which they
outlive; through env/run's JOINT_ENV=host path, the one that can be entered from
inside the sandbox, which supervises an MPI command as the sandbox path does.
"""

import errno
import os
import pathlib
import shutil
import signal
import subprocess
import textwrap
import time

import pytest
from mpi4py import MPI

ENV = pathlib.Path(__file__).resolve().parent.parent / "env"

serial = pytest.mark.skipif(
    MPI.COMM_WORLD.size > 1, reason="runs shell scripts: once, in the serial pass"
)
# Inside env/run's sandbox: it names what it shares (JOINT_ENV_SHARED), and the
# host's own dolfinx (JOINT_ENV=host) has no sandbox.
in_sandbox = pytest.mark.skipif(
    os.environ.get("JOINT_ENV") == "host" or "JOINT_ENV_SHARED" not in os.environ,
    reason="checks env/run's sandbox: run through env/run",
)

STUB = """#!/bin/sh
# mmdebstrap's stand-in: an empty root in the last argument, one line a call.
for last in "$@"; do :; done
mkdir -p "$last/usr/bin"
echo "$last" >> "$STUB_LOG"
sleep "${STUB_SECONDS:-0}"
"""


@pytest.fixture
def sandbox(tmp_path):
    """A copy of env/'s set-up files, a cache folder and a PATH with the stub
    build first; returns a function that runs the copy's env/setup."""
    env = tmp_path / "env"
    env.mkdir()
    for name in ("setup", "root.sh", "packages.txt"):
        shutil.copy2(ENV / name, env / name)
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in ("mmdebstrap", "bwrap"):
        (bin_dir / tool).write_text(STUB)
        (bin_dir / tool).chmod(0o755)
    variables = {
        **{k: v for k, v in os.environ.items() if k not in ("JOINT_ENV", "JOINT_ENV_ROOT")},
        "PATH": f"{bin_dir}:{os.environ['PATH']}",
        "XDG_CACHE_HOME": str(tmp_path / "cache"),
        "STUB_LOG": str(tmp_path / "builds.log"),
    }

    def setup(**extra):
        return subprocess.run(
            ["bash", str(env / "setup")],
            env={**variables, **extra},
            capture_output=True,
            text=True,
            timeout=60,
        )

    setup.env, setup.roots = env, tmp_path / "cache" / "joint-morphogenesis"
    setup.variables = variables
    setup.builds = lambda: (tmp_path / "builds.log").read_text().split()
    return setup


def roots(folder: pathlib.Path) -> list[str]:
    return sorted(p.name for p in folder.glob("trixie*"))


@serial
def test_first_build_on_an_empty_cache_succeeds_then_is_reused(sandbox):
    first = sandbox()
    assert first.returncode == 0, first.stderr
    (built,) = roots(sandbox.roots)
    assert (sandbox.roots / built / ".joint-env-stamp").is_file()
    again = sandbox()
    assert again.returncode == 0, again.stderr
    assert len(sandbox.builds()) == 1  # the second call found the root ready


@serial
def test_a_new_package_list_keeps_the_root_before_and_removes_older_ones(sandbox):
    names = []
    for extra in ("", "python3-tqdm\n", "python3-rich\n"):
        with open(sandbox.env / "packages.txt", "a") as f:
            f.write(extra)
        done = sandbox()
        assert done.returncode == 0, done.stderr
        names.append(roots(sandbox.roots))
    assert [len(n) for n in names] == [1, 2, 2]
    # The first list's root went when the third was built; the second's stays.
    assert names[0][0] not in names[2] and set(names[1]) - set(names[0]) <= set(names[2])
    assert "removing the root of an older package list" in done.stderr


@serial
def test_an_interrupted_build_is_removed_and_built_again(sandbox):
    assert sandbox().returncode == 0
    (built,) = roots(sandbox.roots)
    root = sandbox.roots / built
    (root / ".joint-env-stamp").unlink()  # as a build stopped before its end leaves it
    (sandbox.roots / f"{built}.partial").mkdir()
    done = sandbox()
    assert done.returncode == 0, done.stderr
    assert "stale or incomplete" in done.stderr
    assert roots(sandbox.roots) == [built] and len(sandbox.builds()) == 2


@serial
def test_two_first_calls_at_once_build_once(sandbox):
    calls = [
        subprocess.Popen(
            ["bash", str(sandbox.env / "setup")],
            env={**sandbox.variables, "STUB_SECONDS": "1"},
            stderr=subprocess.PIPE,
        )
        for _ in range(2)
    ]
    assert [c.wait(timeout=60) for c in calls] == [0, 0]
    assert len(sandbox.builds()) == 1


@pytest.fixture
def fake_root(tmp_path):
    """A root env/run accepts (its stamp), with the folders of a Debian root."""
    root = tmp_path / "root"
    for folder in ("usr/bin", "tmp", "root", "home"):
        (root / folder).mkdir(parents=True)
    (root / "usr/bin/python3").write_text("")
    (root / ".joint-env-stamp").write_text("fake")
    return root


def shares(root: pathlib.Path, *args: str, cwd: pathlib.Path) -> list[str]:
    """The host folders env/run would share for `args`, run from `cwd`."""
    done = subprocess.run(
        [str(ENV / "run"), "true", *args],
        env={**os.environ, "JOINT_ENV_ROOT": str(root), "JOINT_ENV_PRINT": "1", "JOINT_ENV": ""},
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@serial
def test_run_shares_the_folders_of_absolute_paths_outside_the_checkout(fake_root, tmp_path):
    study = tmp_path / "study"
    study.mkdir()
    (study / "a.toml").write_text("")
    checkout = str(ENV.parent)
    got = shares(
        fake_root,
        str(study / "a.toml"),  # a file: its folder
        f"--out={tmp_path / 'results' / 'new'}",  # not there yet: the nearest folder that is
        "/usr/bin/python3",  # the environment's own folder: never hidden by the host's
        "relative/path",
        cwd=ENV.parent,
    )
    assert got == [checkout, str(study), str(tmp_path)]


@serial
def test_a_folder_shared_once_is_shared_again(fake_root, tmp_path):
    """bwrap leaves an empty mount point in the root for each folder it shared (the
    first-run path: a fresh root, then a second call with the same --out). That
    folder is no folder of the environment's and is shared again; one with a file
    of the root below it, and the root's /tmp, are not."""
    study = tmp_path / "study"
    (study / "results").mkdir(parents=True)
    (fake_root / str(study).lstrip("/") / "results").mkdir(parents=True)  # bwrap's leftovers
    (fake_root / "usr/share").mkdir()
    checkout = str(ENV.parent)
    got = shares(fake_root, str(study), "/usr/share", "/usr/bin/python3", "/tmp", cwd=ENV.parent)
    assert got == [checkout, str(study), "/usr/share"]


@serial
def test_run_shares_the_working_directory(fake_root, tmp_path):
    assert shares(fake_root, cwd=tmp_path) == [str(ENV.parent), str(tmp_path)]


@serial
def test_paths_out_of_reach_are_named_and_scratch_folders_left_alone(monkeypatch):
    """runs/sandbox.py reads what env/run said it shares: a path named on its command
    line that it could not share is lost on exit; a scratch folder the command makes
    below its private /tmp is not refused; outside env/run nothing is."""
    from runs.sandbox import lost_on_exit, out_of_reach

    monkeypatch.delenv("JOINT_ENV_SHARED", raising=False)
    monkeypatch.delenv("JOINT_ENV_UNSHARED", raising=False)
    assert lost_on_exit("/tmp/results") is None and out_of_reach("/elsewhere/a.toml") is None
    monkeypatch.setenv("JOINT_ENV_SHARED", "/work/checkout:/home/me/study")
    monkeypatch.setenv("JOINT_ENV_UNSHARED", "/tmp/results")
    assert "named on env/run's command line but is not shared" in lost_on_exit("/tmp/results/a")
    assert lost_on_exit("/tmp/pytest-of-root/run") is None
    assert out_of_reach("/home/me/study/a.toml") is None
    assert "outside what env/run shares (/work/checkout, /home/me/study)" in out_of_reach(
        "/elsewhere/a.toml"
    )


@serial
def test_paths_below_root_are_the_home_folders_not_the_roots(fake_root, tmp_path):
    """In the environment /root is the home folder beside the root: a path below it
    is the environment's own where the home folder holds a file there, and a call
    that only prints what it shares makes no home folder."""
    if not pathlib.Path("/root/.cache").is_dir():
        pytest.skip("no /root/.cache here to name")
    checkout = str(ENV.parent)
    assert shares(fake_root, "/root/.cache", cwd=tmp_path) == [
        checkout,
        str(tmp_path),
        "/root/.cache",
    ]
    assert not (tmp_path / "home-root").exists()
    (tmp_path / "home-root" / ".cache").mkdir(parents=True)
    (tmp_path / "home-root" / ".cache" / "kept").write_text("")
    assert shares(fake_root, "/root/.cache", cwd=tmp_path) == [checkout, str(tmp_path)]


# -- Inside the sandbox: what a run may change ------------------------------------


@in_sandbox
@pytest.mark.parametrize("folder", ["/", "/usr", "/etc", "/var/tmp"])
def test_a_run_cannot_write_into_the_root(folder):
    path = pathlib.Path(folder) / f"joint-write-test-{os.getpid()}"
    with pytest.raises(OSError) as raised:
        path.open("w").close()
    assert raised.value.errno == errno.EROFS, raised.value


def mounts() -> dict[str, dict]:
    """The mounts of this process by mount point, the last (the visible) one of each."""
    seen = {}
    for line in pathlib.Path("/proc/self/mountinfo").read_text().splitlines():
        fields = line.split()
        seen[fields[4]] = {
            "id": fields[0],
            "source": fields[3],
            "device": fields[2],
            "options": fields[5].split(","),
        }
    return seen


@in_sandbox
def test_home_is_a_writable_folder_beside_the_root_and_keeps_what_is_written(comm):
    """HOME (/root, where the JIT, matplotlib's and Mesa's caches live) is a mount of
    its own, writable, of JOINT_ENV_HOME on the host, outside the read-only root."""
    assert os.environ["HOME"] == "/root"
    home = os.environ["JOINT_ENV_HOME"]
    seen = mounts()
    root, mine = seen["/"], seen["/root"]
    assert "ro" in root["options"] and "rw" in mine["options"]
    assert mine["id"] != root["id"]
    assert home.endswith(mine["source"])  # the host's path, below its file system's root
    if mine["device"] == root["device"]:
        assert not (mine["source"] + "/").startswith(root["source"].rstrip("/") + "/")
    cache = pathlib.Path.home() / ".cache"
    cache.mkdir(exist_ok=True)
    probe = cache / f"joint-env-test-{os.getpid()}-{comm.rank}"
    try:
        probe.write_text("kept")
        assert probe.read_text() == "kept"
    finally:
        probe.unlink(missing_ok=True)


# -- A stop asked for reaches the ranks -------------------------------------------

# Each rank says it is ready, then waits for a signal; once every rank has one it
# goes on for longer than prterun's kill delay, and rank 0 says which.
STOPPING = """
import os, signal, sys, time
from mpi4py import MPI

comm = MPI.COMM_WORLD
got = []
for number in (signal.SIGUSR1, signal.SIGUSR2, signal.SIGTERM, signal.SIGINT):
    signal.signal(number, lambda n, frame: got.append(signal.Signals(n).name))
open(os.path.join(sys.argv[1], f"ready-{comm.rank}"), "w").close()
while not comm.allreduce(1 if got else 0, op=MPI.MIN):
    time.sleep(0.1)
time.sleep(2.0)
names = comm.gather(got[0], root=0)
if comm.rank == 0:
    print("stopped cleanly on", " ".join(sorted(set(names))), flush=True)
sys.exit(3)
"""


def processes() -> list[tuple[int, int, int]]:
    """(pid, parent pid, session id) of every process."""
    found = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        found.append((int(stat.parent.name), int(fields[1]), int(fields[3])))
    return found


@serial
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun on the PATH")
@pytest.mark.parametrize("sent, passed_on", [("SIGTERM", "SIGUSR1"), ("SIGINT", "SIGUSR2")])
def test_a_stop_reaches_the_ranks_of_an_mpi_command_without_mpirun_killing_them(
    tmp_path, sent, passed_on
):
    """SIGTERM (SIGINT) to the process group of `env/run mpirun -n 2 ...`, as a
    scheduler (a terminal) sends it, reaches both ranks as SIGUSR1 (SIGUSR2); they
    go on for 2 s, longer than prterun gives ranks it passed SIGTERM to, print and
    exit 3, which is env/run's status. Through JOINT_ENV=host: it can be entered
    from inside the sandbox, and supervises an MPI command as the sandbox path does."""
    script = tmp_path / "stopping.py"
    script.write_text(textwrap.dedent(STOPPING))
    command = [str(ENV / "run"), "mpirun", "-n", "2", "python3", str(script), str(tmp_path)]
    call = subprocess.Popen(
        command,
        env={**os.environ, "JOINT_ENV": "host"},
        cwd=tmp_path,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    sessions = set()  # the MPI command's, which env/run starts in a session of its own
    try:
        deadline = time.monotonic() + 60
        while not all((tmp_path / f"ready-{rank}").exists() for rank in range(2)):
            assert call.poll() is None, call.communicate()[0]
            assert time.monotonic() < deadline, "the ranks did not start within 60 s"
            time.sleep(0.1)
        sessions = {sid for _, parent, sid in processes() if parent == call.pid}
        os.killpg(call.pid, getattr(signal, sent))
        out, _ = call.communicate(timeout=60)
        assert f"stopped cleanly on {passed_on}\n" in out, out
        assert call.returncode == 3, out  # prterun's status: the ranks' exit code
    finally:  # nothing left running, whatever failed
        for pid, _, sid in processes():
            if sid in sessions:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        if call.poll() is None:
            os.killpg(call.pid, signal.SIGKILL)
            call.wait(timeout=10)
