"""The growth simulation end to end on fast 2D cases: outcomes, resume, errors."""

import dataclasses
import json
import pathlib
import signal
import tomllib

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

import models
from growth.density import CUBIC, DensityParameters
from growth.joint import density_field, stimulated_nodes
from models.parallel import StopRequested
from models.tags import RUDIMENTS
from runs import batch, checkpoint, output
from runs import config as run_config
from runs.metrics import is_timing
from runs.provenance import code_version
from runs.simulate import STOP_EXIT, RunError, run, stoppable
from runs.zones import initial_mesh
from solvers.joint_pose import PoseError, into_pose

# The tests' runs take the paper's whole steps (one sub-step each) on a coarse
# mesh, whose increments (0.14 at a share of 0.8) the shipped bound would refuse:
# they test the pipeline; docs/convergence-2d.md and docs/convergence-3d.md say what
# the step and mesh do.
# One explicit sub-step a step, one set of pose solves: the tests of everything but the
# adaptive steps take the cheapest stepping.
ONE_SUBSTEP = {"integrator": "fixed", "substeps": 1, "max_strain_increment": 0.25}
BODIES = ("proximal", "distal")


def configuration(kind="hinge", phases=None, poses=None, **geometry):
    data = {
        "name": f"test-{kind}",
        "geometry": {"kind": kind, "dim": 2, "capsule": False, "mesh": "coarse", **geometry},
        "poses": poses or {"45": {"sagittal_deg": 45.0}},
        "phases": phases or [{"kind": "biological", "steps": 3}],
        "growth": dict(ONE_SUBSTEP),
    }
    return run_config.parse(data)


def numbers(rows):
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


def _mean_density(R, L, power=1, k=DensityParameters().k_per_step):
    """The mean of Cd^power over a 2D rudiment (a half disc of radius R on a
    2R-wide shaft, L from tip to far end), xi = 1 at the tip."""
    from scipy.integrate import quad

    def width(s):
        return 2 * np.sqrt(max(R**2 - (R - s) ** 2, 0.0)) if s < R else 2 * R

    def cd(s):
        return k * np.polynomial.polynomial.polyval(1 - s / L, CUBIC)

    area = quad(width, 0, L, points=[R])[0]
    return quad(lambda s: cd(s) ** power * width(s), 0, L, points=[R])[0] / area


def _sagitta_um(curvature_per_mm, chord_mm):
    R = 1 / curvature_per_mm
    return 1e3 * (R - np.sqrt(R**2 - chord_mm**2 / 4))


def test_biological_growth_keeps_surfaces_convex_and_grows(comm, shared_tmp_path):
    """Biological growth alone: each step grows the section's area by the mean
    growth strain twice over (plane section, isotropic growth that thickens it:
    (1 + e)^2 for a uniform e), and the hemispherical ends stay spheres whose
    radius grows by the strain of the cap."""
    config = configuration()
    rows = run(config, shared_tmp_path / "bio", comm=comm)
    assert [int(r["step"]) for r in rows] == [0, 1, 2, 3]
    R, L = config.joint.rudiment.radius_mm, config.joint.rudiment.length_mm
    per_step = 1 + 2 * _mean_density(R, L) + _mean_density(R, L, power=2)
    k = DensityParameters().k_per_step
    cap = {
        xi: k * np.polynomial.polynomial.polyval(xi, CUBIC) for xi in (1.0, 1 - R / L)
    }  # tip, cap's base
    for body in ("proximal", "distal"):
        volumes = np.array([float(r[f"{body}_volume_mm3"]) for r in rows])
        # Cd ~ 0.011 a step: 1.1 % area a step; the bound is 1 % of that growth.
        assert volumes[1:] / volumes[0] - 1 == pytest.approx(
            per_step ** np.arange(1, 4) - 1, rel=1e-2
        )
        curvature = np.array([float(r[f"{body}_curvature_per_mm"]) for r in rows])
        depth = np.array([float(r[f"{body}_depth_um"]) for r in rows])
        # A hemisphere of R = 0.5 mm: 2 /mm, and 67 um below a chord of one radius.
        assert curvature[0] == pytest.approx(1 / R, rel=1e-3)
        assert depth[0] == pytest.approx(_sagitta_um(1 / R, R), rel=1e-3)
        # Convex, and still a circle: the depth is that of the measured curvature (3e-5 apart).
        assert depth == pytest.approx(_sagitta_um(curvature, R), rel=1e-3)
        # The cap's radius grows by its growth strain, between that of the tip and of
        # the cap's base.
        ratio = curvature[1:] / curvature[:-1]
        assert np.all(ratio > 1 / (1 + cap[1.0])) and np.all(ratio < 1 / (1 + cap[1 - R / L]))
        # No load: no mechanical growth at all.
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
    # What made the steps after the resume is kept beside what made the start.
    stack = json.loads((part / "versions.json").read_text())
    assert stack["code"] == code_version()
    assert [(r["from_time_steps"], r["code"], r["mpi_ranks"]) for r in stack["resumed"]] == [
        (1.0, code_version(), comm.size)
    ]
    assert "resumed" not in json.loads((shared_tmp_path / "whole" / "versions.json").read_text())
    # A finished run resumed runs nothing, and notes nothing.
    assert numbers(run(config, part, resume=True, comm=comm)) == numbers(whole)
    assert len(json.loads((part / "versions.json").read_text())["resumed"]) == 1


def test_a_run_stopped_between_sub_steps_resumes_to_the_same_numbers(comm, shared_tmp_path):
    """stop_after in growth time: half a step of two sub-steps stops after the first
    sub-step; the resumed run is the uninterrupted one."""
    config = configuration()
    config = dataclasses.replace(config, growth=config.growth.replace(substeps=2))
    whole = run(config, shared_tmp_path / "whole", comm=comm)
    part = shared_tmp_path / "part"
    first = run(config, part, stop_after=0.5, comm=comm)
    assert [(r["step"], r["substep"]) for r in first] == [("0", "0"), ("1", "1")]
    assert numbers(run(config, part, resume=True, comm=comm)) == numbers(whole)


def test_rows_past_the_state_are_recomputed(comm, shared_tmp_path):
    """A run stopped after writing a step's metrics but before its state."""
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


HINGE_POSES = {
    "45": {"sagittal_deg": 45.0},
    "90": {"sagittal_deg": 90.0},
    "120": {"sagittal_deg": 120.0},
}
HINGE_PHASES = [
    {"kind": "static", "steps": 1, "poses": ["45"]},
    {"kind": "dynamic", "steps": 1, "poses": ["45", "90", "120"]},
]


def hinge_configuration(**growth):
    data = {
        "name": "test-hinge",
        "geometry": {"kind": "hinge", "dim": 2, "capsule": False, "mesh": "coarse"},
        "poses": HINGE_POSES,
        "phases": HINGE_PHASES,
        "growth": {**ONE_SUBSTEP, **growth},
    }
    return run_config.parse(data)


def test_biological_share_sets_the_weight(comm, shared_tmp_path):
    """The weight set on the first loaded step gives both rudiments together the
    biological share 0.8: with B_b = int_b |eps_b| and each rudiment's share
    s_b = B_b / (B_b + w M_b), the combined share sum B / sum (B_b / s_b)."""
    config = hinge_configuration(biological_share=0.8)
    out = shared_tmp_path / "share"
    rows = run(config, out, comm=comm)
    static = rows[1]
    assert float(static["weight_per_MPa"]) > 1.0
    shares = {b: float(static[f"{b.name.lower()}_biological_share"]) for b in RUDIMENTS}
    # eps_b = Cd on the mesh the first step grew from (its checkpoint).
    jm = checkpoint.load(config.joint, out / "checkpoint" / "step-0000.msh", comm)
    cd = density_field(jm, models.layout(config.joint), DensityParameters())
    dx = ufl.Measure("dx", domain=jm.mesh, subdomain_data=jm.cell_tags)
    B = {
        b: comm.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(abs(cd) * dx(int(b)))), op=MPI.SUM
        )
        for b in RUDIMENTS
    }
    combined = sum(B.values()) / sum(B[b] / shares[b] for b in RUDIMENTS)
    # To the 10 digits of metrics.csv; the rudiments' own shares differ from it.
    assert combined == pytest.approx(0.8, abs=1e-8)
    assert min(shares.values()) < 0.8 - 1e-3 and max(shares.values()) > 0.8 + 1e-3
    assert rows[2]["weight_per_MPa"] == static["weight_per_MPa"]
    for pose in ("45", "90", "120"):
        assert float(rows[2][f"pose_{pose}_force_mN"]) > 0


def test_inhibition_that_stops_keeps_the_weight_and_never_shrinks_a_rudiment(comm, shared_tmp_path):
    """growth.inhibition = "stops" in the hinge's static step at share 0.8: the weight
    is the one calibrated without the floor, and no node's growth strain is negative.
    A free body's stresses integrate to zero, so its volume grows by the integral of
    3 eps_g (to first order): it cannot shrink, and it grows more than where the
    compressed tip resorbs."""
    volumes = {}
    for inhibition in ("resorbs", "stops"):
        config = hinge_configuration(biological_share=0.8, inhibition=inhibition)
        rows = run(config, shared_tmp_path / f"inhibition-{inhibition}", stop_after=1, comm=comm)
        volumes[inhibition] = {b: [float(r[f"{b}_volume_mm3"]) for r in rows] for b in BODIES}
        volumes[inhibition]["w"] = rows[1]["weight_per_MPa"]
    assert volumes["stops"]["w"] == volumes["resorbs"]["w"]
    for body in BODIES:
        start, grown = volumes["stops"][body]
        assert grown > start
        assert grown > volumes["resorbs"][body][1]


@pytest.mark.parametrize("warm,rel", [(False, 1e-6), (True, 1e-5)])
def test_same_numbers_on_one_and_two_ranks(comm, shared_tmp_path, warm, rel):
    """Within an `mpirun -n 2` run: the whole hinge pipeline on both ranks
    against the same on rank 0 alone. Warm, each pose starts from its last end, which
    the ranks reach apart within the contact's tolerance, and the solve keeps that:
    the peak compression 4e-6 apart (1e-6 and less cold)."""
    from mpi4py import MPI

    if comm.size == 1:
        pytest.skip("compares against a 2-rank run")
    config = _with_contact(hinge_configuration(biological_share=0.8), warm_start=warm)
    together = run(config, shared_tmp_path / f"two-{warm}", comm=comm)
    one = shared_tmp_path / f"one-{warm}"
    alone = run(config, one, comm=MPI.COMM_SELF) if comm.rank == 0 else None
    alone = comm.bcast(alone, root=0)
    for a, b in zip(numbers(together), numbers(alone)):
        for key, value in a.items():
            if key in ("phase", "remeshed", "warm_start") or value == "":
                continue
            if key.endswith(("iterations", "_warm_start")):
                continue
            assert float(value) == pytest.approx(float(b[key]), rel=rel, abs=1e-12), key


def test_killed_run_resumes_to_the_same_numbers(comm, tmp_path):
    """SIGKILL mid-run, then --resume: nothing half-written, the same numbers, digit
    for digit. The child run and the uninterrupted one run in different processes, whose
    heaps differ: before solvers/linear.py kept PETSc's multi-vector products off BLAS
    gemv (whose summation follows memory alignment), one kill in five differed in the
    tenth digit here, and 19 of 20 in benchmarks/resume_kills.py."""
    import signal
    import subprocess
    import sys
    import time

    if comm.size > 1:
        pytest.skip("kills a serial child run")
    toml = tmp_path / "killed.toml"
    toml.write_text(
        'name = "killed"\n[geometry]\nkind = "hinge"\ndim = 2\ncapsule = false\nmesh = "coarse"\n'
        "[poses]\n45 = { sagittal_deg = 45.0 }\n"
        '[[phases]]\nkind = "static"\nsteps = 4\nposes = ["45"]\n'
        '[growth]\nbiological_share = 0.8\nintegrator = "fixed"\nsubsteps = 1\n'
        "max_strain_increment = 0.25\n"
    )
    config = run_config.load(toml)
    whole = run(config, tmp_path / "whole" / "killed", comm=comm)

    child = subprocess.Popen(
        [sys.executable, "-m", "runs.simulate", str(toml), "--out", str(tmp_path / "runs")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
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
    last = pathlib.Path("checkpoint") / "step-0004.msh"
    assert (tmp_path / "runs" / "killed" / last).read_bytes() == (
        tmp_path / "whole" / "killed" / last
    ).read_bytes()


def test_a_run_made_twice_in_one_process_writes_the_same_meshes(comm, shared_tmp_path):
    """The same loaded run twice in one process, its objects at other addresses the
    second time: byte-identical checkpoints at every step. Before solvers/linear.py set
    PETSc's multi-vector products to its own loops, the second run's first step already
    differed in the last bits of 308 of 309 nodes."""
    config = hinge_configuration(biological_share=0.8)
    folders = [shared_tmp_path / name for name in ("first", "second")]
    for folder in folders:
        run(config, folder, comm=comm)
    for step in range(config.steps + 1):
        name = pathlib.Path("checkpoint") / f"step-{step:04d}.msh"
        assert (folders[0] / name).read_bytes() == (folders[1] / name).read_bytes(), name


def test_adapted_sub_steps_resume_to_the_numbers_of_an_uninterrupted_run(comm, shared_tmp_path):
    """growth.integrator = "heun": sub-steps of the lengths the error control chose,
    each within growth.tolerance, ending on every step; a run stopped after its first
    step and resumed takes the same sub-steps and gives the same numbers and meshes."""
    config = hinge_configuration(biological_share=0.8, integrator="heun", tolerance=0.01)
    whole = run(config, shared_tmp_path / "whole", comm=comm)
    part = shared_tmp_path / "part"
    run(config, part, stop_after=1, comm=comm)
    resumed = run(config, part, resume=True, comm=comm)
    assert numbers(resumed) == numbers(whole)
    final = pathlib.Path("checkpoint") / "step-0002.msh"
    assert (part / final).read_bytes() == (shared_tmp_path / "whole" / final).read_bytes()
    substeps = whole[1:]
    assert all(float(r["error_estimate"]) <= 0.01 for r in substeps)
    assert any(int(r["rejected_substeps"]) > 0 for r in substeps)  # the first one, here
    ends = [float(r["time_steps"]) for r in substeps if r["time_steps"] in ("1", "2")]
    assert ends == [1.0, 2.0]
    # metrics.csv holds 10 digits: the lengths add up to the two steps to that.
    assert sum(float(r["dt_steps"]) for r in substeps) == pytest.approx(2.0, abs=1e-8)


def test_a_phase_grows_with_its_own_stepping(comm, shared_tmp_path):
    """A static phase in 2 fixed Euler sub-steps, the dynamic one by "heun": the
    static sub-steps are halves without an error estimate, and the dynamic phase
    starts from heun's first length (1/8 of a step), not from the fixed one's."""
    static = {**HINGE_PHASES[0], "growth": {"integrator": "fixed", "substeps": 2}}
    data = {
        "name": "test-hinge-phases",
        "geometry": {"kind": "hinge", "dim": 2, "capsule": False, "mesh": "coarse"},
        "poses": HINGE_POSES,
        "phases": [static, HINGE_PHASES[1]],
        "growth": {"biological_share": 0.8, "integrator": "heun", "substeps": 8},
    }
    rows = run(run_config.parse(data), shared_tmp_path / "phases", comm=comm)
    first, second = (
        [r for r in rows if r["step"] == str(step) and r["substep"] != "0"] for step in (1, 2)
    )
    assert [float(r["dt_steps"]) for r in first] == [0.5, 0.5]
    assert all(r["error_estimate"] == "" for r in first)
    assert float(second[0]["dt_steps"]) == pytest.approx(0.125)
    assert int(second[0]["rejected_substeps"]) == 0
    assert all(float(r["error_estimate"]) <= 0.01 for r in second)


def test_warm_poses_resume_from_the_checkpointed_states(comm, shared_tmp_path):
    """solver.contact.warm_start: each pose starts from the state its last solve ended
    in, kept beside each sub-step's checkpoint; a run stopped after a
    sub-step resumes with its poses warm from the file, to the numbers and meshes of
    the uninterrupted run, digit for digit, "heun"'s predictor poses included."""
    config = hinge_configuration(biological_share=0.8, integrator="heun", tolerance=0.01)
    config = _with_contact(config, warm_start=True)
    whole = run(config, shared_tmp_path / "whole", comm=comm)
    part = shared_tmp_path / "part"
    run(config, part, stop_after=0.5, comm=comm)
    state = checkpoint.read_state(part / "state.json")
    assert state["warm_start"].endswith(".warm.npz") and (part / state["warm_start"]).is_file()
    # Each sub-step keeps its own, beside its checkpoint and its state: a resume whose
    # last checkpoint is damaged goes on warm from the one before it.
    for kept in output.kept_states(part)[1:]:
        assert (part / kept["warm_start"]).is_file(), kept
    resumed = run(config, part, resume=True, comm=comm)
    assert numbers(resumed) == numbers(whole)
    final = pathlib.Path("checkpoint") / "step-0002.msh"
    assert (part / final).read_bytes() == (shared_tmp_path / "whole" / final).read_bytes()
    for pose in HINGE_POSES:
        # Cold the first time a pose is solved (the start of a sub-step's evaluation, or
        # the predictor before it), warm ever after.
        flags = [r[f"pose_{pose}_warm_start"] for r in whole[1:] if r[f"pose_{pose}_warm_start"]]
        assert set(flags[1:]) == {"1"}, (pose, flags)


def _with_contact(config, **contact):
    solver = dataclasses.replace(
        config.solver, contact=dataclasses.replace(config.solver.contact, **contact)
    )
    return dataclasses.replace(config, solver=solver)


def test_a_warm_run_ends_where_a_cold_one_does(comm, shared_tmp_path):
    """With the active set of facets (unique for given multipliers), a run whose poses
    start from their last states grows the shape a cold run grows, to the contact
    tolerance: every pose's force and every shape outcome within 1e-3, over the
    adaptive sub-steps whose poses warm starts serve. (With the set of points a warm
    run stayed on the sets it came from: the 2D hinge's distal curvature change moved
    by -23 %, docs/contact-solver.md.)"""
    config = hinge_configuration(biological_share=0.8, integrator="heun", tolerance=0.01)
    cold = run(_with_contact(config, warm_start=False), shared_tmp_path / "cold", comm=comm)
    warm = run(_with_contact(config, warm_start=True), shared_tmp_path / "warm", comm=comm)
    assert len(warm) == len(cold)
    served = [r for r in warm[1:] if "1" in {r[f"pose_{p}_warm_start"] for p in HINGE_POSES}]
    assert served
    outcomes = [
        k
        for k in cold[-1]
        if k.endswith(("_force_mN", "_curvature_per_mm", "_depth_um", "_mm3")) and cold[-1][k]
    ]
    for c, w in zip(cold[1:], warm[1:]):
        for k in outcomes:
            if c[k]:
                assert float(w[k]) == pytest.approx(float(c[k]), rel=1e-3, abs=1e-9), (c["step"], k)
    passes = [
        sum(int(r[f"pose_{p}_active_set_iterations"] or 0) for r in rows[1:] for p in HINGE_POSES)
        for rows in (cold, warm)
    ]
    assert passes[1] < passes[0]


def test_a_pose_without_contact_stops_the_run(comm, shared_tmp_path):
    """A pose whose contact solve finds no contact (here: a search radius too small
    for any contact point to pair, so the 10 um indentation passes unseen) stops the
    run with the reason instead of growing a shape from a stress-free state."""
    config = _one_static_step("too-coarse", solver={"contact": {"search_radius_mm": 1e-4}})
    with pytest.raises(
        RunError, match=r"too-coarse step 1 pose axial: no contact found .* refine the mesh"
    ):
        run(config, shared_tmp_path / "coarse", comm=comm)


def _one_static_step(name, solver=None):
    """A coarse 2D paralysis run of one static step in one pose: fails fast where it fails."""
    data = {
        "name": name,
        "geometry": {"kind": "paralysis", "dim": 2, "capsule": False, "mesh": "coarse"},
        "poses": {"axial": {"sagittal_deg": 0.0}},
        "phases": [{"kind": "static", "steps": 1, "poses": ["axial"]}],
        "growth": dict(ONE_SUBSTEP),
    }
    if solver is not None:
        data["solver"] = solver
    return run_config.parse(data)


@pytest.mark.parametrize("solve", ["contact", "growth"])
def test_a_failed_linear_solve_stops_the_run_naming_where_and_the_residual(
    comm, shared_tmp_path, solve
):
    """A Krylov solve that hits its cap (set in the run's [solver] table: 2 iterations) stops
    the run with a RunError naming the step, the solve (pose and active-set iteration, or
    growth) and the residual."""
    if solve == "contact":
        solver = {"linear": {"max_iterations": 2}}
        where = r"capped step 1 pose axial.*active-set iteration 1: "
    else:
        solver = {"growth": {"max_iterations": 2}}
        where = r"capped step 1: growth solve: "
    with pytest.raises(
        RunError, match=where + r".*DIVERGED_MAX_IT after 2 iterations.*residual \d"
    ):
        run(_one_static_step("capped", solver), shared_tmp_path / f"capped-{solve}", comm=comm)


def test_config_toml_records_the_solver_settings(tmp_path):
    """The run's file as written (its [solver] tables with it), the readings of the
    paper it took, and what was overridden of it afterwards, as comments."""
    path = tmp_path / "recorded.toml"
    path.write_text(
        '[geometry]\nkind = "paralysis"\ndim = 2\ncapsule = false\nmesh = "coarse"\n'
        "[poses]\naxial = { sagittal_deg = 0.0 }\n"
        '[[phases]]\nkind = "static"\nsteps = 1\nposes = ["axial"]\n'
        "[solver.linear]\nmax_iterations = 300\n"
    )
    config = run_config.load(path)
    assert config.solver.linear.max_iterations == 300
    recorded = run_config.config_text(config)
    assert recorded.startswith(path.read_text())
    # Every open reading of the paper, defaults included, as comments that load as nothing.
    for key, value in run_config.readings(config).items():
        if value is not None:
            assert f"#   {key} = " in recorded
    assert run_config.parse(tomllib.loads(recorded), path) == config
    quality = dataclasses.replace(config.solver.quality, remesh_below=0.3)
    changed = dataclasses.replace(
        config, solver=dataclasses.replace(config.solver, quality=quality)
    )
    text = run_config.config_text(changed)
    assert text.startswith(path.read_text())
    assert "# run with the solver overridden: Solvers(" in text and "remesh_below=0.3" in text


def test_substeps_of_biological_growth_add_up_to_the_step(comm, shared_tmp_path):
    """Biological growth is stress-free up to the nonuniformity of Cd: two half
    sub-steps grow the rudiments as one whole step, to the second order of the
    strain (1.1 % a step: volumes within 1e-3)."""
    whole = run(
        configuration(phases=[{"kind": "biological", "steps": 2}]),
        shared_tmp_path / "n1",
        comm=comm,
    )
    halves = configuration(phases=[{"kind": "biological", "steps": 2}])
    halves = dataclasses.replace(halves, growth=halves.growth.replace(substeps=2))
    split = run(halves, shared_tmp_path / "n2", comm=comm)
    assert [(int(r["step"]), int(r["substep"])) for r in split] == [
        (0, 0),
        (1, 1),
        (1, 2),
        (2, 1),
        (2, 2),
    ]
    assert [float(r["time_steps"]) for r in split] == [0.0, 0.5, 1.0, 1.5, 2.0]
    for body in ("proximal", "distal"):
        v1, v2 = float(whole[-1][f"{body}_volume_mm3"]), float(split[-1][f"{body}_volume_mm3"])
        v0 = float(whole[0][f"{body}_volume_mm3"])
        assert v2 / v0 - 1 == pytest.approx(v1 / v0 - 1, rel=1e-2)
        assert abs(v2 - v1) / v0 < 1e-3
        # Each half grows by about half the strain of a whole step.
        assert float(split[1]["max_strain_increment"]) == pytest.approx(
            float(whole[1]["max_strain_increment"]) / 2, rel=1e-2
        )


def test_resume_inside_a_step_equals_an_uninterrupted_run(comm, shared_tmp_path):
    """A run stopped after the first of two sub-steps of step 2 resumes there."""
    config = configuration(phases=[{"kind": "biological", "steps": 2}])
    config = dataclasses.replace(config, growth=config.growth.replace(substeps=2))
    out = shared_tmp_path / "mid-step"
    whole = run(config, out, comm=comm)
    comm.barrier()
    if comm.rank == 0:
        state = json.loads((out / "state.json").read_text())
        assert (
            state["mesh"] == "checkpoint/step-0002.msh"
            and (out / "checkpoint" / "step-0002.1.msh").is_file()
        )
        state.update(completed_steps=1, completed_substeps=1, mesh="checkpoint/step-0002.1.msh")
        (out / "state.json").write_text(json.dumps(state))
    comm.barrier()
    assert numbers(run(config, out, resume=True, comm=comm)) == numbers(whole)


def test_a_too_large_growth_increment_shortens_the_substep(comm, shared_tmp_path):
    """The bound below the static step's largest increment: each sub-step is shortened
    to the bound from the rates just taken (the first's increment is the bound), the
    lengths add up to the step, and a sweep reads the finished run back with the most
    sub-steps a step took."""
    config = _one_static_step("bounded")
    config = dataclasses.replace(config, growth=config.growth.replace(max_strain_increment=0.004))
    folder = shared_tmp_path / "bounded"
    rows, substeps = batch.run_or_read(config, folder, comm)
    steps = rows[1:]
    assert substeps == len(steps) >= 3
    increments = [float(r["max_strain_increment"]) for r in steps]
    # The first is cut to the bound; later ones may be cut further, to end on the step
    # without a sliver (integrator.within_step).
    assert increments[0] == pytest.approx(0.004, rel=1e-6)
    assert max(increments) <= 0.004 * (1 + 1e-6)
    assert sum(float(r["dt_steps"]) for r in steps) == pytest.approx(1.0, abs=1e-8)
    assert float(steps[-1]["time_steps"]) == 1.0 and int(steps[-1]["step"]) == 1
    again, same = batch.run_or_read(config, folder, comm)
    assert same == substeps and again == rows


def test_a_finished_run_is_kept_and_read_back_from_its_record(comm, shared_tmp_path):
    """A sweep of many sessions: the run's record (metrics, config, versions) is kept
    once it finishes, and a sweep whose folder is gone reads it back from there,
    running nothing."""
    config = _one_static_step("recorded")
    record = shared_tmp_path / "records" / "recorded.csv"
    rows, substeps = batch.run_or_read(config, shared_tmp_path / "first", comm, record)
    assert record.is_file()
    assert record.with_suffix(".toml").is_file() and record.with_suffix(".versions.json").is_file()
    gone = shared_tmp_path / "gone"
    again, same = batch.run_or_read(config, gone, comm, record)
    assert not (gone / "state.json").exists()
    assert same == substeps
    assert [r["distal_depth_um"] for r in again] == [r["distal_depth_um"] for r in rows]


def test_support_band_leaves_out_the_nodes_near_the_ends(comm):
    """growth.support_band_mm: in the aligned paralysis the ends are the planes
    z = far ends of the rudiments, so a node is left out iff it is within the band
    of its rudiment's far end along the axis (both rudiments span the ends' width)."""
    config = _one_static_step("band")
    jm = models.create_mesh(config.joint, comm)
    W = dolfinx.fem.functionspace(jm.mesh, ("Lagrange", 1))
    frames = models.layout(config.joint)
    band = 0.3
    stimulated = stimulated_nodes(jm, W, frames, band)
    y = W.tabulate_dof_coordinates()[:, 1]
    ends = [float(f.far_end[1]) for f in frames.values()]  # the proximal top, the distal bottom
    near = (y > max(ends) - band) | (y < min(ends) + band)
    assert np.array_equal(stimulated, ~near)
    assert near.any() or comm.size > 1
    assert stimulated_nodes(jm, W, frames, 0.0) is None


def test_a_pose_the_grown_shape_cannot_press_is_named(comm):
    """A pose pressable at the start whose rudiments the growth has turned apart (here:
    the distal one moved 5 mm across its load direction) stops the run by name."""
    from models.layout import load_direction
    from models.rigid import body_nodes, move
    from models.tags import Body

    config = configuration(poses=HINGE_POSES)
    jm = initial_mesh(config, comm)
    d = load_direction(config.joint_at("90"))
    across = 5.0 * np.array([-d[1], d[0]])
    move(jm.mesh, body_nodes(jm.mesh, jm.cell_tags, Body.DISTAL), shift=across)
    with pytest.raises(PoseError, match=r"^step 3 pose 90: pressed along .* no longer meets"):
        into_pose(jm, config.joint, config.joint_at("90"), "step 3 pose 90")


def test_a_study_stopped_exits_as_the_signal_and_says_the_same_command_goes_on(capsys):
    """runs.simulate.stoppable, the main of benchmarks/convergence.py and
    nodal_meshes.py: a stop raised in the study's run ends the process with the
    signal's exit code, its message on rank 0."""
    saved = {name: signal.getsignal(getattr(signal, name)) for name in STOP_EXIT}

    def study():
        raise StopRequested("SIGTERM")

    try:
        with pytest.raises(SystemExit) as stopped:
            stoppable(study, "study")
    finally:
        for name, handler in saved.items():
            signal.signal(getattr(signal, name), handler)
    assert stopped.value.code == STOP_EXIT["SIGTERM"] == 143
    printed = capsys.readouterr().out
    if MPI.COMM_WORLD.rank == 0:
        assert "[study] stopped on SIGTERM: the same command goes on from here" in printed
