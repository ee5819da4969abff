"""Grow a joint step by step under a movement pattern (docs/model.md sections 2-4).

    env/run mpirun -n 2 python3 -m runs.simulate hinge-2d [--out out] [--resume]

The driver: it reads the last completed sub-step from disk, grows the next one
with the growth model (growth/joint.py: the poses solved, the rates, the
growth; growth/integrator.py: how long the sub-step is), remeshes when the
element quality falls too low, measures the shape (runs/metrics.py) and writes
the sub-step (runs/output.py), the state last.

The output folder holds config.toml and versions.json (what ran; a resume adds
what it ran with, from its time on), metrics.csv (one row a sub-step),
fields/, profiles/, checkpoint/ and state.json (runs/output.py). Each
sub-step starts from the checkpoint on disk, so `--resume` after an
interruption computes what an uninterrupted run does. The driver presents
nothing: a run's report, report.png included, is runs/report/ (`python3 -m
runs.report`), which `make main` and `make simulate` call once the runs are
done.

A bad configuration, a failed solve, a missing or unreadable checkpoint and a
Gmsh failure stop the run with `error: ...` and exit code 2 on every rank:
work done on rank 0 alone (Gmsh, the files) reports its failures to all ranks
(models/parallel.py), so none is left waiting.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import shlex
import sys
import time
import traceback
from dataclasses import dataclass
from typing import Callable

import numpy as np
from mpi4py import MPI

import models
from growth import integrator
from growth.joint import Evaluation, GrowingJoint, GrowthError
from growth.law import biological_share
from growth.realign import approach_distance
from growth.step import grown_dofs, largest
from models import MeshError, ParameterError
from models.layout import load_direction
from models.parallel import StopRequested, listen_for_stop, on_rank, stop_listening, stop_point
from models.tags import RUDIMENTS
from runs import checkpoint
from runs.atomic import WriteError, end_process, write_on_rank, write_text_atomically
from runs.config import RunConfig, config_text, load
from runs.metrics import (
    columns,
    pose_columns,
    read_metrics,
    shape_columns,
    write_metrics,
    write_profiles,
)
from runs.output import (
    SubstepFiles,
    at_geometry,
    keep_state,
    kept_states,
    step_name,
    substep_fields,
    write_substep,
)
from runs.provenance import versions
from runs.sandbox import lost_on_exit
from runs.zones import initial_mesh, remesh_run, rudiments_only
from solvers.warm_start import from_arrays


class RunError(RuntimeError):
    """The run cannot go on; the message says where and why."""


# What stops a run with `error: ...` and exit code 2: each is raised on every rank alike.
NAMED_ERRORS = (ParameterError, RunError, MeshError, checkpoint.CheckpointError, WriteError)


def _done(row: dict, state: dict) -> bool:
    """Whether the metrics row of a (sub-)step is one the state counts as done."""
    step, substep = int(row["step"]), int(row.get("substep") or 0)
    done = state["completed_steps"]
    return step <= done or (step == done + 1 and substep <= state.get("completed_substeps", 0))


def _make_folders(out: pathlib.Path) -> None:
    (out / "checkpoint").mkdir(parents=True, exist_ok=True)
    (out / "fields").mkdir(exist_ok=True)
    (out / "profiles").mkdir(exist_ok=True)


def _start(
    config: RunConfig, out: pathlib.Path, text: str, cols: list[str], comm: MPI.Comm
) -> dict:
    """The start of a new run in `out`: its first mesh, checkpointed, its shape
    measured, config.toml, versions.json and the first row; the state (collective)."""
    jm = initial_mesh(config, comm)
    rest_approach = approach_distance(jm.mesh, jm.facet_tags, load_direction(config.joint))
    checkpoint.save(jm, out / "checkpoint" / "step-0000.msh")
    frames0 = models.layout(config.joint)
    shape, profiles = shape_columns(jm, frames0, config.joint.rudiment.radius_mm)
    rows = [{"step": 0, "substep": 0, "time_steps": 0.0, "phase": "initial", **shape}]
    stack = versions()

    def write_start():
        write_profiles(out / "profiles" / "step-0000.csv", profiles)
        write_text_atomically(out / "config.toml", text)
        write_text_atomically(out / "versions.json", json.dumps(stack, indent=2) + "\n")
        write_metrics(out / "metrics.csv", cols, rows)

    write_on_rank(comm, out, write_start)
    state = {
        "completed_steps": 0,
        "completed_substeps": 0,
        "rest_approach_mm": rest_approach,
        "mesh": "checkpoint/step-0000.msh",
    }
    keep_state(out, state, comm)
    checkpoint.write_state(out / "state.json", state, comm)
    return state


@dataclass
class _Run:
    """What every sub-step of a run reads: the run, its folder, its metrics columns
    and the rudiments' initial frames."""

    config: RunConfig
    out: pathlib.Path
    cols: list[str]
    frames0: dict
    comm: MPI.Comm


@dataclass
class _Grown:
    """One sub-step grown: the mesh, the integrator's sub-step, the rates at its
    start and the shape they were taken on, where it ends, the weight w the run
    has now, and what it took."""

    step: int
    substep: int
    jm: models.JointMesh
    sub: integrator.Substep
    start: Evaluation
    start_x: np.ndarray
    quality: float
    t_end: float
    ends_step: bool
    where: str
    weight: float | None  # w [1/MPa], None: the run's own
    contact_s: float
    growth_s: float


def run(
    config: RunConfig,
    out: pathlib.Path,
    resume: bool = False,
    stop_after: float | None = None,
    comm: MPI.Comm = MPI.COMM_WORLD,
) -> list[dict]:
    """Run (or resume) `config` into the folder `out` (collective).

    Args:
        config: the simulation.
        out: its folder.
        resume: go on from the last completed (sub-)step of a run in `out`.
        stop_after: stop once this much growth time is done [steps]: after this
            step, or, between whole steps, after the sub-step that reaches it (None:
            run them all).
        comm: the ranks.

    Returns:
        The metrics rows.

    Raises:
        One of NAMED_ERRORS, the same on every rank.
    """
    out = pathlib.Path(out)
    the_run = _Run(config, out, columns(config), models.layout(config.joint), comm)
    last = config.steps if stop_after is None else min(config.steps, stop_after)
    state = _open(the_run, resume, last)
    # Rows past the last completed sub-step were written by a run stopped before
    # its state: they are recomputed.
    rows = [r for r in read_metrics(out / "metrics.csv") if _done(r, state)]
    warm = None  # the poses' last states: read with the first checkpoint
    while _time_done(state) < last - 1e-9:
        stop_point(comm)
        started = time.perf_counter()
        try:
            jm = checkpoint.load(rudiments_only(config.joint), out / state["mesh"], comm)
            if warm is None:
                # Each pose starts from the state its last solve ended in, kept with
                # the checkpoint.
                warm = _warm_of(out, state)
        except checkpoint.CheckpointError as error:
            state = _fall_back(the_run, state, error)
            rows = [r for r in rows if _done(r, state)]
            warm = None
            continue
        grown = _grow_substep(the_run, state, jm, warm)
        row = _substep_row(the_run, grown)
        jm, row["remesh_s"] = _remesh_if_worn(the_run, grown, warm)
        state = _save_substep(the_run, state, jm, grown, row, rows, warm, started)
    return read_metrics(out / "metrics.csv")


def _warm_of(out: pathlib.Path, state: dict) -> dict:
    """The poses' contact states that `state` keeps, by name (none without warm starts)."""
    if not state.get("warm_start"):
        return {}
    return from_arrays(checkpoint.load_arrays(out / state["warm_start"]))


def _fall_back(the_run: _Run, state: dict, error: checkpoint.CheckpointError) -> dict:
    """The state of the last completed sub-step before `state`'s, whose checkpoint
    could not be read (`error`): each sub-step keeps its state beside its checkpoint
    (runs/output.py), so a damaged last checkpoint costs the sub-steps since the one
    before it, and the run goes on from there as an uninterrupted one did.

    Raises:
        RunError: where no earlier sub-step kept its state.
    """
    out, comm = the_run.out, the_run.comm
    step = state["completed_steps"] + 1
    earlier = [s for s in kept_states(out) if _time_done(s) < _time_done(state) - 1e-9]
    if not earlier:
        raise RunError(
            f"{the_run.config.name} step {step}: cannot start from the last completed step: "
            f"{error} (--resume needs the files of the run as it left them)"
        ) from error
    before = max(earlier, key=_time_done)
    if comm.rank == 0:
        print(
            f"[{the_run.config.name}] {error}: going on from {before['mesh']} "
            f"(t = {_time_done(before):.6g} steps), the last intact sub-step before it",
            flush=True,
        )
    return before


def _open(the_run: _Run, resume: bool, last: float) -> dict:
    """The state of the run in the folder, started there if there is none: a run
    found is refused without `resume`, and resumed only with its own configuration;
    a run resumed short of `last` steps notes what it goes on with."""
    config, out, comm = the_run.config, the_run.out, the_run.comm
    state = checkpoint.read_state(out / "state.json")
    if state is not None and not resume:
        raise RunError(
            f"{out} holds a run ({state['completed_steps']} steps done): pass --resume to go on "
            "from its last completed step, or choose another --out"
        )
    text = config_text(config)
    recorded = out / "config.toml"
    if state is not None and (not recorded.is_file() or recorded.read_text() != text):
        raise RunError(
            f"{recorded} differs from {config.source}: a resumed run must use its own configuration"
        )
    folders = f"cannot create the run's folders in {out}"
    on_rank(comm, 0, lambda: _make_folders(out), RunError, folders)
    if state is None:
        state = _start(config, out, text, the_run.cols, comm)
    elif _time_done(state) < last - 1e-9:
        _note_resume(out, _time_done(state), comm)
    return state


def _time_done(state: dict) -> float:
    """The growth time a state has completed [steps]: its completed steps where it
    keeps no time."""
    return state.get("time_steps", state["completed_steps"])


def _note_resume(out: pathlib.Path, time_steps: float, comm: MPI.Comm) -> None:
    """Add to versions.json what the run is resumed with, and from when: its steps
    from here on may be made by other code than those before (collective)."""

    def write():
        path = out / "versions.json"
        # A folder that lost its start's record still keeps what resumed it.
        stack = json.loads(path.read_text()) if path.is_file() else {}
        entry = {"from_time_steps": time_steps, **versions()}
        stack["resumed"] = [*stack.get("resumed", []), entry]
        write_text_atomically(path, json.dumps(stack, indent=2) + "\n")

    write_on_rank(comm, out / "versions.json", write)


def _grow_substep(the_run: _Run, state: dict, jm: models.JointMesh, warm: dict) -> _Grown:
    """The next sub-step from the last completed one, whose mesh `jm` was read back
    from disk: its rates evaluated and the integrator's sub-step grown."""
    config = the_run.config
    step, substep = state["completed_steps"] + 1, state.get("completed_substeps", 0) + 1
    control = config.control_of_step(step)
    n = control.substeps
    t = state.get("time_steps", step - 1 + (substep - 1) / n)
    phase = config.phase_of_step(step)
    where = f"{config.name} step {step}"
    if control.integrator == "heun" or n > 1 or t > step - 1:
        where += f" sub-step {substep} (t = {t:.6g} steps)"

    joint = GrowingJoint(
        jm,
        config,
        phase,
        the_run.frames0,
        state["rest_approach_mm"],
        state.get("weight_per_MPa"),
        warm,
        where,
    )
    try:
        start = joint.evaluate()
        start_x = joint.keep()
        growth_started = time.perf_counter()
        next_dt = state.get("next_dt_steps", control.first_dt_steps)
        if substep == 1 and step > 1 and config.control_of_step(step - 1) != control:
            # The last phase's sub-steps followed rates of another stepping.
            next_dt = control.first_dt_steps
        sub = integrator.substep(joint, start, t, step, next_dt, control)
    except GrowthError as error:  # raised on every rank alike
        raise RunError(str(error)) from error
    except integrator.StepTooShort as error:
        raise RunError(f"{where}: {error}") from error
    ends_step = t + sub.dt_steps >= step - 1e-9
    contact_s = sum(e.contact_s for e in joint.evaluations)
    return _Grown(
        step,
        substep,
        jm,
        sub,
        start,
        start_x,
        joint.quality,
        float(step) if ends_step else t + sub.dt_steps,
        ends_step,
        where,
        joint.weight_per_MPa,
        contact_s,
        time.perf_counter() - growth_started - (contact_s - start.contact_s),
    )


def _substep_row(the_run: _Run, grown: _Grown) -> dict:
    """The metrics row of a grown sub-step, so far: its time stepping, its poses and
    the rudiments' biological shares, on the shape its rates were taken on."""
    config, jm, sub, start = the_run.config, grown.jm, grown.sub, grown.start
    weight = grown.weight
    row = {
        "step": grown.step,
        "substep": grown.substep,
        "time_steps": grown.t_end,
        "phase": config.phase_of_step(grown.step).kind,
        "weight_per_MPa": config.growth.law.weight_per_MPa if weight is None else weight,
        "max_strain_increment": largest(
            sub.increment, grown_dofs(start.cd.function_space, jm.cell_tags), jm.mesh.comm
        ),
        "dt_steps": sub.dt_steps,
        "error_estimate": "" if sub.error is None else sub.error,
        "rejected_substeps": sub.rejected,
    }
    row.update(pose_columns(start.poses, config.joint.capsule is not None))
    with at_geometry(jm.mesh, grown.start_x):
        for body in RUDIMENTS:
            row[f"{body.name.lower()}_biological_share"] = biological_share(
                start.rates, jm.cell_tags, int(body)
            )
    return row


def _remesh_if_worn(the_run: _Run, grown: _Grown, warm: dict) -> tuple[models.JointMesh, float]:
    """The grown mesh, remeshed where its worst cell's quality fell below the bound
    (the poses' warm states then cleared: the new mesh's node ids name other nodes),
    and the seconds that took."""
    started = time.perf_counter()
    jm = grown.jm
    if grown.quality < the_run.config.solver.quality.remesh_below:
        try:
            jm = remesh_run(jm, the_run.config)
        except MeshError as error:  # raised on every rank (Gmsh's failure, told to all)
            raise RunError(
                f"{grown.where}: remesh failed (worst mean ratio {grown.quality:.3g}): {error}"
            ) from error
        warm.clear()
    return jm, time.perf_counter() - started


def _save_substep(
    the_run: _Run,
    state: dict,
    jm: models.JointMesh,
    grown: _Grown,
    row: dict,
    rows: list[dict],
    warm: dict,
    started: float,
) -> dict:
    """Measure the grown shape and write the sub-step (runs/output.py), the state
    that counts it done last; print its line; the new state."""
    config, out, comm = the_run.config, the_run.out, the_run.comm
    measured = time.perf_counter()
    shape, profiles = shape_columns(jm, the_run.frames0, config.joint.rudiment.radius_mm)
    stem = step_name(grown.step, grown.substep, grown.ends_step)
    row.update(
        shape,
        min_quality=grown.quality,
        remeshed=int(jm is not grown.jm),
        contact_s=grown.contact_s,
        growth_s=grown.growth_s,
        output_s=time.perf_counter() - measured,
    )
    rows.append(row)
    new_state = dict(
        state,
        completed_steps=grown.step if grown.ends_step else grown.step - 1,
        completed_substeps=0 if grown.ends_step else grown.substep,
        time_steps=grown.t_end,
        next_dt_steps=grown.sub.next_dt_steps,
        mesh=f"checkpoint/{stem}.msh",
        warm_start=f"checkpoint/{stem}.warm.npz" if warm else None,
    )
    if grown.weight is not None:
        new_state["weight_per_MPa"] = grown.weight
    files = SubstepFiles(
        stem=stem,
        time_steps=grown.t_end,
        rates_mesh=grown.jm.mesh,
        rates_x=grown.start_x,
        fields=substep_fields(grown.start, grown.sub.increment),
        W=grown.start.cd.function_space,
        profiles=profiles,
        jm=jm,
        warm=warm,
    )
    write_substep(out, files, the_run.cols, rows, new_state, started, comm)
    if comm.rank == 0:
        phase = config.phase_of_step(grown.step)
        print(_progress(grown.where, phase.kind, grown.start.poses, grown.sub, row), flush=True)
    return new_state


def _progress(where: str, kind: str, poses: dict, sub: integrator.Substep, row: dict) -> str:
    """The line a sub-step prints: where, the forces, the stepping, shares and curvatures."""
    forces = ", ".join(f"{name} {p.force_mN:.3f} mN" for name, p in poses.items()) or "no load"
    stepping = (
        ""
        if sub.error is None
        else (f"dt {sub.dt_steps:.4g} (error {sub.error:.2g}, {sub.rejected} rejected); ")
    )
    return (
        f"[{where}] {kind}: {forces}; {stepping}"
        f"biological share {row['proximal_biological_share']:.3f}/"
        f"{row['distal_biological_share']:.3f}; "
        f"curvature {row['proximal_curvature_per_mm']:.3f}/"
        f"{row['distal_curvature_per_mm']:.3f} 1/mm; "
        f"{row['wall_s']:.1f} s"
    )


def with_mesh_level(config: RunConfig, level: str) -> RunConfig:
    """The same simulation on another mesh level, under its own name."""
    joint = config.joint.replace(mesh=models.MeshSize.level(level))
    return dataclasses.replace(config, name=f"{config.name}-{level}", joint=joint)


def _resume_command(argv: list[str], ranks: int) -> str:
    """The command that resumes this run: its own, with --resume."""
    command = ["python3", "-m", "runs.simulate", *argv]
    if "--resume" not in argv:
        command.append("--resume")
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), *command]
    if "JOINT_ENV_SHARED" in os.environ:  # inside env/run
        command = ["env/run", *command]
    return shlex.join(command)


def _kept(out: pathlib.Path, argv: list[str], ranks: int) -> str:
    """What of the run in `out` is kept, and how to go on from it."""
    try:
        state = checkpoint.read_state(out / "state.json")
    except checkpoint.CheckpointError:
        state = None
    command = _resume_command(argv, ranks)
    if state is None:
        return f"no sub-step of it is completed; `{command}` starts it"
    step, substep = state["completed_steps"], state.get("completed_substeps", 0)
    done = f"sub-step {substep} of step {step + 1}" if substep else f"step {step}"
    return (
        f"the run is kept in {out} up to {done} (t = {_time_done(state):.6g} steps), "
        f"the last completed; `{command}` goes on from there"
    )


# The exit code of a run stopped as asked, as a shell reports a process the signal ended.
STOP_EXIT = {"SIGTERM": 128 + 15, "SIGINT": 128 + 2}


def stoppable(main: Callable[[], object], name: str) -> None:
    """Call a study's `main` so that a scheduler's stop (SIGTERM, as env/run passes it
    on) ends the run in progress at its next stop point, its last completed sub-step
    kept, and the process exits as the signal's: the same command goes on from there
    (docs/cluster.md)."""
    listen_for_stop()
    try:
        main()
    except StopRequested as stop:
        if MPI.COMM_WORLD.rank == 0:
            print(f"[{name}] {stop}: the same command goes on from here", flush=True)
        stop_listening()
        raise SystemExit(STOP_EXIT[stop.signal])


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit code (2: a named error, on every rank;
    128 + the signal's number: a stop asked for by SIGTERM or SIGINT)."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("config", help="a configuration name from runs/ (e.g. hinge-2d) or a path")
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=pathlib.Path("out"),
        help="parent folder; the run writes into OUT/<name>",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue from the last completed step"
    )
    parser.add_argument(
        "--stop-after", type=int, default=None, help="stop after this step (for tests)"
    )
    parser.add_argument(
        "--mesh",
        choices=sorted(models.MeshSize.LEVELS),
        default=None,
        help="override the configuration's mesh level; the run is named <name>-<level>",
    )
    argv = sys.argv[1:] if argv is None else argv
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    listen_for_stop()
    out = None
    try:
        config = load(args.config)
        if args.mesh is not None:
            config = with_mesh_level(config, args.mesh)
        why = lost_on_exit(args.out)
        if why is not None:
            # The run would write into the environment alone, and lose it all at its end.
            raise RunError(f"--out {args.out}: the run's files would be lost: {why}")
        out = args.out / config.name
        run(config, out, resume=args.resume, stop_after=args.stop_after, comm=comm)
    except StopRequested as stop:  # on every rank alike, between two writes
        if comm.rank == 0:
            kept = _kept(out, argv, comm.size)
            print(f"{stop}, the sub-step in progress dropped: {kept}", flush=True)
        return STOP_EXIT[stop.signal]
    except NAMED_ERRORS as error:
        # Raised on every rank alike (models/parallel.py): all stop cleanly.
        if comm.rank == 0:
            kept = f"; {_kept(out, argv, comm.size)}" if isinstance(error, WriteError) else ""
            print(f"error: {error}{kept}", flush=True)
        return 2
    except Exception:
        # An unforeseen error, perhaps on one rank only, would leave the others
        # waiting forever in their next collective call: stop them all.
        traceback.print_exc()
        sys.stdout.flush()
        comm.Abort(1)
    return 0


if __name__ == "__main__":
    code = main()
    stop_listening()
    raise SystemExit(end_process(code, MPI.COMM_WORLD))
