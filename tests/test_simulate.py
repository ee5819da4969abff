"""The growth simulation end to end on fast 2D cases: outcomes, resume, errors."""

import dataclasses
import functools
import pathlib

import pytest

from runs import config as run_config
from runs import simulate
from runs.config import ConfigError
from runs.simulate import RunError, run
from solvers.contact import ContactSolver
from solvers.linear import LinearSolverParameters

TIMING = ("contact_s", "growth_s", "remesh_s", "output_s", "wall_s")


def configuration(kind="hinge", phases=None, poses=None, **geometry):
    data = {
        "name": f"test-{kind}",
        "geometry": {"kind": kind, "dim": 2, "capsule": False, "mesh": "coarse", **geometry},
        "poses": poses or {"45": {"sagittal_deg": 45.0}},
        "phases": phases or [{"kind": "biological", "steps": 3}],
    }
    return run_config.parse(data)


def numbers(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def test_biological_growth_keeps_surfaces_convex_and_grows(comm, shared_tmp_path):
    rows = run(configuration(), shared_tmp_path / "bio", comm=comm)
    assert [int(r["step"]) for r in rows] == [0, 1, 2, 3]
    for body in ("proximal", "distal"):
        volumes = [float(r[f"{body}_volume_mm3"]) for r in rows]
        assert all(b > a for a, b in zip(volumes, volumes[1:]))
        # Cd <= 1.01 k per step with k = 11e-3: at most 1.1 % linear strain a step.
        assert volumes[-1] / volumes[0] < (1 + 3 * 0.0112) ** 2
        assert all(float(r[f"{body}_curvature_per_mm"]) > 0 for r in rows)
        assert all(float(r[f"{body}_biological_share"]) == 1.0 for r in rows[1:])


def test_resume_equals_an_uninterrupted_run(comm, shared_tmp_path):
    config = configuration()
    whole = run(config, shared_tmp_path / "whole", comm=comm)
    part = shared_tmp_path / "part"
    first = run(config, part, stop_after=1, comm=comm)
    assert len(first) == 2
    with pytest.raises(RunError, match="--resume"):
        run(config, part, comm=comm)
    resumed = run(config, part, resume=True, comm=comm)
    assert numbers(resumed) == numbers(whole)


def test_rows_past_the_state_are_recomputed(comm, shared_tmp_path):
    """A run stopped after writing a step's metrics but before its state."""
    import json

    config = configuration()
    out = shared_tmp_path / "stopped"
    whole = run(config, out, comm=comm)
    comm.barrier()
    if comm.rank == 0:
        state = json.loads((out / "state.json").read_text())
        state.update(completed_steps=2, mesh="checkpoint/step-0002.msh")
        (out / "state.json").write_text(json.dumps(state))
    comm.barrier()
    assert numbers(run(config, out, resume=True, comm=comm)) == numbers(whole)


def test_capsule_in_the_mechanics_is_refused(comm, shared_tmp_path):
    with pytest.raises(ConfigError, match=r"^geometry\.capsule = true .* allowed false"):
        run(configuration(capsule=True), shared_tmp_path / "capsule", comm=comm)


HINGE_POSES = {"45": {"sagittal_deg": 45.0}, "90": {"sagittal_deg": 90.0}, "120": {"sagittal_deg": 120.0}}
HINGE_PHASES = [{"kind": "static", "steps": 1, "poses": ["45"]},
                {"kind": "dynamic", "steps": 1, "poses": ["45", "90", "120"]}]


def hinge_configuration(**growth):
    data = {"name": "test-hinge", "geometry": {"kind": "hinge", "dim": 2, "capsule": False, "mesh": "coarse"},
            "poses": HINGE_POSES, "phases": HINGE_PHASES, "growth": growth}
    return run_config.parse(data)


def test_biological_share_sets_the_weight(comm, shared_tmp_path):
    rows = run(hinge_configuration(biological_share=0.8), shared_tmp_path / "share", comm=comm)
    static = rows[1]
    assert float(static["weight_per_MPa"]) > 1.0
    shares = [float(static[f"{b}_biological_share"]) for b in ("proximal", "distal")]
    # Set for both rudiments together: each near the target, bracketing it.
    assert min(shares) <= 0.8 + 1e-9 and max(shares) >= 0.8 - 1e-9
    assert all(0.6 < s < 0.95 for s in shares)
    assert rows[2]["weight_per_MPa"] == static["weight_per_MPa"]
    for pose in ("45", "90", "120"):
        assert float(rows[2][f"pose_{pose}_force_mN"]) > 0


def test_same_numbers_on_one_and_two_ranks(comm, shared_tmp_path):
    """Within an `mpirun -n 2` run: the whole hinge pipeline on both ranks
    against the same on rank 0 alone."""
    from mpi4py import MPI

    if comm.size == 1:
        pytest.skip("compares against a 2-rank run")
    config = hinge_configuration(biological_share=0.8)
    together = run(config, shared_tmp_path / "two", comm=comm)
    alone = run(config, shared_tmp_path / "one", comm=MPI.COMM_SELF) if comm.rank == 0 else None
    alone = comm.bcast(alone, root=0)
    for a, b in zip(numbers(together), numbers(alone)):
        for key, value in a.items():
            if key in ("phase", "remeshed") or value == "" or key.endswith("iterations"):
                continue
            assert float(value) == pytest.approx(float(b[key]), rel=1e-6, abs=1e-12), key


def test_killed_run_resumes_to_the_same_numbers(comm, tmp_path):
    """SIGKILL mid-run, then --resume: nothing half-written, the same numbers."""
    import signal
    import subprocess
    import sys
    import time

    if comm.size > 1:
        pytest.skip("kills a serial child run")
    toml = tmp_path / "killed.toml"
    toml.write_text('name = "killed"\n[geometry]\nkind = "hinge"\ndim = 2\ncapsule = false\nmesh = "coarse"\n'
                    '[poses]\n45 = { sagittal_deg = 45.0 }\n[[phases]]\nkind = "static"\nsteps = 4\nposes = ["45"]\n'
                    '[growth]\nbiological_share = 0.8\n')
    config = run_config.load(toml)
    whole = run(config, tmp_path / "whole" / "killed", comm=comm)

    child = subprocess.Popen([sys.executable, "-m", "runs.simulate", str(toml), "--out", str(tmp_path / "runs")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = tmp_path / "runs" / "killed" / "state.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and child.poll() is None:
        if state.is_file() and '"completed_steps": 2' in state.read_text():
            break
        time.sleep(0.05)
    time.sleep(0.3)  # somewhere inside step 3
    child.send_signal(signal.SIGKILL)
    child.wait()
    resumed = run(config, tmp_path / "runs" / "killed", resume=True, comm=comm)
    assert numbers(resumed) == numbers(whole)


def test_a_pose_without_contact_stops_the_run(comm, shared_tmp_path, monkeypatch):
    """A pose whose contact solve finds no contact (here forced: the first touch is
    placed 20 um too early, so the 10 um indentation leaves the bodies apart) stops
    the run with the reason instead of growing a shape from a stress-free state."""
    monkeypatch.setattr(ContactSolver, "touch_offset", lambda self, direction: -0.020)
    with pytest.raises(RunError, match=r"too-coarse step 1 pose axial: no contact found .* refine the mesh"):
        run(_one_static_step("too-coarse"), shared_tmp_path / "coarse", comm=comm)


def _one_static_step(name):
    """A coarse 2D paralysis run of one static step in one pose: fails fast where it fails."""
    return run_config.parse({
        "name": name, "geometry": {"kind": "paralysis", "dim": 2, "capsule": False, "mesh": "coarse"},
        "poses": {"axial": {"sagittal_deg": 0.0}}, "phases": [{"kind": "static", "steps": 1, "poses": ["axial"]}]})


@pytest.mark.parametrize("solve", ["contact", "growth"])
def test_a_failed_linear_solve_stops_the_run_naming_where_and_the_residual(comm, shared_tmp_path, monkeypatch,
                                                                          solve):
    """A Krylov solve that hits its cap (forced: 2 iterations) stops the run with a RunError
    naming the step, the solve (pose and active-set iteration, or growth) and the residual."""
    if solve == "contact":
        capped = functools.partial(ContactSolver, linear_parameters=LinearSolverParameters(max_iterations=2))
        monkeypatch.setattr(simulate, "ContactSolver", capped)
        where = r"capped step 1 pose axial.*active-set iteration 1: "
    else:
        monkeypatch.setattr(simulate, "EigenstrainParameters",
                            functools.partial(simulate.EigenstrainParameters, max_iterations=2))
        where = r"capped step 1: growth solve: "
    with pytest.raises(RunError, match=where + r".*DIVERGED_MAX_IT after 2 iterations.*residual \d"):
        run(_one_static_step("capped"), shared_tmp_path / f"capped-{solve}", comm=comm)


def test_substeps_of_biological_growth_add_up_to_the_step(comm, shared_tmp_path):
    """Biological growth is stress-free up to the nonuniformity of Cd: two half
    sub-steps grow the rudiments as one whole step, to the second order of the
    strain (1.1 % a step: volumes within 1e-3)."""
    whole = run(configuration(phases=[{"kind": "biological", "steps": 2}]), shared_tmp_path / "n1", comm=comm)
    halves = configuration(phases=[{"kind": "biological", "steps": 2}])
    halves = dataclasses.replace(halves, growth=dataclasses.replace(halves.growth, substeps=2))
    split = run(halves, shared_tmp_path / "n2", comm=comm)
    assert [(int(r["step"]), int(r["substep"])) for r in split] == [(0, 0), (1, 1), (1, 2), (2, 1), (2, 2)]
    assert [float(r["time_steps"]) for r in split] == [0.0, 0.5, 1.0, 1.5, 2.0]
    for body in ("proximal", "distal"):
        v1, v2 = float(whole[-1][f"{body}_volume_mm3"]), float(split[-1][f"{body}_volume_mm3"])
        v0 = float(whole[0][f"{body}_volume_mm3"])
        assert v2 / v0 - 1 == pytest.approx(v1 / v0 - 1, rel=1e-2)
        assert abs(v2 - v1) / v0 < 1e-3
        # Each half grows by about half the strain of a whole step.
        assert float(split[1]["max_strain_increment"]) == pytest.approx(
            float(whole[1]["max_strain_increment"]) / 2, rel=1e-2)


def test_resume_inside_a_step_equals_an_uninterrupted_run(comm, shared_tmp_path):
    """A run stopped after the first of two sub-steps of step 2 resumes there."""
    import json

    config = configuration(phases=[{"kind": "biological", "steps": 2}])
    config = dataclasses.replace(config, growth=dataclasses.replace(config.growth, substeps=2))
    out = shared_tmp_path / "mid-step"
    whole = run(config, out, comm=comm)
    comm.barrier()
    if comm.rank == 0:
        state = json.loads((out / "state.json").read_text())
        assert state["mesh"] == "checkpoint/step-0002.msh" and (out / "checkpoint" / "step-0002.1.msh").is_file()
        state.update(completed_steps=1, completed_substeps=1, mesh="checkpoint/step-0002.1.msh")
        (out / "state.json").write_text(json.dumps(state))
    comm.barrier()
    assert numbers(run(config, out, resume=True, comm=comm)) == numbers(whole)


def test_a_too_large_growth_increment_stops_the_run_naming_the_substeps(comm, shared_tmp_path):
    """The bound below the static step's largest increment: the run stops before it
    grows, naming the step, the increment and the substeps that would keep it under."""
    config = _one_static_step("bounded")
    config = dataclasses.replace(config, growth=dataclasses.replace(config.growth, max_strain_increment=0.004))
    with pytest.raises(RunError, match=r"bounded step 1: the largest nodal growth-strain increment is "
                                       r"0\.0\d+, above growth\.max_strain_increment = 0\.004; "
                                       r"growth\.substeps = [3-9] \(now 1\)"):
        run(config, shared_tmp_path / "bounded", comm=comm)
    assert not (shared_tmp_path / "bounded" / "checkpoint" / "step-0001.msh").exists()
