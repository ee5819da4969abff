"""The environment's scripts on paths that the cached root hides from CI.

CI and every development machine already hold the built root, so env/setup's
first build never runs there. These tests run env/setup's own file on a cache
folder of their own, with the slow build (mmdebstrap) replaced by a stub that
makes an empty root, so that the cold path, the rebuild of a new package list
and the clean-up of older roots are exercised in every `make test`. env/run's
choice of what to share with the environment is checked through its
JOINT_ENV_PRINT mode; env/check-outside runs a real simulation outside the
checkout through it (docs/verification.md, the environment).
"""

import os
import pathlib
import shutil
import subprocess

import pytest
from mpi4py import MPI

ENV = pathlib.Path(__file__).resolve().parent.parent / "env"

pytestmark = pytest.mark.skipif(
    MPI.COMM_WORLD.size > 1, reason="runs shell scripts: once, in the serial pass"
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


def test_first_build_on_an_empty_cache_succeeds_then_is_reused(sandbox):
    first = sandbox()
    assert first.returncode == 0, first.stderr
    (built,) = roots(sandbox.roots)
    assert (sandbox.roots / built / ".joint-env-stamp").is_file()
    again = sandbox()
    assert again.returncode == 0, again.stderr
    assert len(sandbox.builds()) == 1  # the second call found the root ready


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


def test_run_shares_the_working_directory(fake_root, tmp_path):
    assert shares(fake_root, cwd=tmp_path) == [str(ENV.parent), str(tmp_path)]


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
