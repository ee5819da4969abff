"""Grow a joint step by step under a movement pattern (docs/model.md sections 2-4).

    env/run mpirun -n 2 python3 -m runs.simulate hinge-2d [--out out] [--resume]

One growth step:
1. for each pose of the step's phase: turn the distal rudiment into the pose,
   bring it along its axis to first touch, press it 10 um further, solve the
   contact problem and keep sigma_h at the nodes; put the rudiment back
   (solvers/joint_pose.py);
2. growth rate per node from the chondrocyte density and the mean sigma_h;
3. grow: isotropic eigenstrain, free bodies; warp the mesh;
4. realign the rudiments (2-4: growth/step.py); remesh when the element
   quality falls too low;
5. measure the shape (runs/measures/), write fields, metrics and a checkpoint.

The output folder holds config.toml and versions.json (what ran; a resume adds
what it ran with, from its time on), metrics.csv
(one row a step), fields/step-NNNN/ (XDMF for ParaView), checkpoint/ and
state.json. Each step starts from the checkpoint on disk, so `--resume`
after an interruption computes what an uninterrupted run does. The driver
presents nothing: a run's report, report.png included, is runs/report/
(`python3 -m runs.report`), which `make main` and `make simulate` call once
the runs are done.

A bad configuration, a failed solve, a missing or unreadable checkpoint and a
Gmsh failure stop the run with `error: ...` and exit code 2 on every rank:
work done on rank 0 alone (Gmsh, the files) reports its failures to all ranks
(models/parallel.py), so none is left waiting.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import pathlib
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

import models
from growth import integrator
from growth.density import DensityParameters, set_density
from growth.law import (
    GrowthLawParameters,
    GrowthRates,
    Phase,
    biological_share,
    growth_rates,
)
from growth.realign import approach_distance
from growth.step import grow, grown_dofs, largest
from models import Body, MeshError, ParameterError
from models.layout import load_direction
from models.parallel import on_rank
from models.rigid import body_nodes
from models.tags import RUDIMENTS
from runs import checkpoint
from runs.atomic import WriteError, replace_atomically, write_text_atomically
from runs.config import RunConfig, load
from runs.measures.morphometrics import far_end_centre, rudiment_shape
from runs.metrics import columns, read_metrics, write_metrics, write_profiles
from runs.sandbox import lost_on_exit
from runs.zones import initial_mesh, remesh_run, rudiments_only
from solvers.contact import ActiveSetError
from solvers.joint_pose import PoseError, load_pose
from solvers.linear import KrylovError
from solvers.warm_start import ContactState, from_arrays, to_arrays


class RunError(RuntimeError):
    """The run cannot go on; the message says where and why."""


# What stops a run with `error: ...` and exit code 2: each is raised on every rank alike.
NAMED_ERRORS = (ParameterError, RunError, MeshError, checkpoint.CheckpointError, WriteError)


def current_frame(
    jm: models.JointMesh, body: Body, frame0: models.Frame
) -> tuple[np.ndarray, np.ndarray, float]:
    """Apex, axis and length of a grown rudiment: the axis is the initial one
    (realignment keeps it), the length runs from the far end to the tip (on every rank)."""
    mesh = jm.mesh
    gdim = mesh.geometry.dim
    axis = frame0.axis
    far = far_end_centre(mesh, jm.facet_tags, body)
    s = (far - mesh.geometry.x[body_nodes(mesh, jm.cell_tags, body), :gdim]) @ axis
    length = mesh.comm.allreduce(float(s.max(initial=0.0)), op=MPI.MAX)
    return far - length * axis, axis, length


def write_fields(
    path: pathlib.Path,
    mesh: dolfinx.mesh.Mesh,
    fields: dict[str, np.ndarray],
    W: dolfinx.fem.FunctionSpace,
    time_steps: float,
) -> None:
    """The (sub-)step's nodal fields, atomically, as one XDMF file per step folder,
    stamped with the growth time in steps (collective)."""

    def write(tmp: pathlib.Path):
        on_rank(mesh.comm, 0, lambda: tmp.mkdir(parents=True), WriteError, f"cannot create {tmp}")
        with dolfinx.io.XDMFFile(mesh.comm, str(tmp / "fields.xdmf"), "w") as xdmf:
            xdmf.write_mesh(mesh)
            for name, values in fields.items():
                f = dolfinx.fem.Function(W, name=name)
                f.x.array[:] = values
                xdmf.write_function(f, float(time_steps))

    replace_atomically(write, path, mesh.comm)


def density_field(
    jm: models.JointMesh, frames0: dict, params: DensityParameters
) -> dolfinx.fem.Function:
    """The chondrocyte density Cd of both rudiments in their current shape, a P1 field.

    Args:
        jm: the joint's mesh.
        frames0: the rudiments' initial frames (their axes).
        params: the density law.
    """
    W = dolfinx.fem.functionspace(jm.mesh, ("Lagrange", 1))
    cd = dolfinx.fem.Function(W, name="Cd")
    for body in RUDIMENTS:
        apex, axis, length = current_frame(jm, body, frames0[body])
        set_density(cd, jm.cell_tags, int(body), apex, axis, length, params)
    return cd


def stimulated_nodes(
    jm: models.JointMesh, W: dolfinx.fem.FunctionSpace, frames0: dict, band_mm: float
) -> np.ndarray | None:
    """Whether each node of W (ghosts included) is farther than `band_mm` from
    the clamped and the loaded end, each taken as the flat disc of the body's
    far end (its centre now, its axis and radius as built); None if band_mm is 0.
    """
    if band_mm <= 0:
        return None
    gdim = jm.mesh.geometry.dim
    x = W.tabulate_dof_coordinates()[:, :gdim]
    far = np.ones(len(x), dtype=bool)
    for body in RUDIMENTS:
        centre = far_end_centre(jm.mesh, jm.facet_tags, body)
        axis, radius = frames0[body].axis, frames0[body].radius_mm
        along = (x - centre) @ axis
        across = np.linalg.norm((x - centre) - np.outer(along, axis), axis=1)
        far &= np.hypot(along, np.maximum(across - radius, 0.0)) > band_mm
    return far


def calibrated_weight(
    cd: dolfinx.fem.Function,
    sigmas: list,
    phase: Phase,
    cell_tags: dolfinx.mesh.MeshTags,
    share: float,
    law: GrowthLawParameters,
    stimulated: np.ndarray | None,
) -> float:
    """The weight w that gives both rudiments together the biological share
    `share`: with B = int |eps_b| and M = int |eps_m| at w = 1 (the run's
    reading of the stimulus, on the nodes that take it), the share is
    B / (B + w M). The floor of growth.inhibition = "stops" is left out: it would
    make the share depend on w, and the run's two readings should share one w."""
    unit_law = dataclasses.replace(law, weight_per_MPa=1.0, inhibition="resorbs")
    unit = growth_rates(cd, sigmas, phase, unit_law, stimulated)
    mesh = cd.function_space.mesh
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=cell_tags)(tuple(int(b) for b in RUDIMENTS))
    B, M = (
        mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(abs(f) * dx)), op=MPI.SUM)
        for f in (unit.biological, unit.mechanical)
    )
    if not M > 0:
        raise RunError(
            "growth.biological_share cannot be met: the first loaded step has no mechanical "
            "stimulus"
        )
    return B * (1 - share) / (share * M)


def shape_columns(jm: models.JointMesh, frames0: dict, radius0: float) -> tuple[dict, list[dict]]:
    """The metrics of the joint's shape, and its articular profiles as CSV rows."""
    row, profile_rows = {}, []
    for body in RUDIMENTS:
        apex, axis, length = current_frame(jm, body, frames0[body])
        frame = models.Frame(apex, axis, length, frames0[body].radius_mm, frames0[body].shape)
        shape = rudiment_shape(jm.mesh, jm.cell_tags, jm.facet_tags, body, frame, radius0)
        name = body.name.lower()
        row.update(
            {
                f"{name}_volume_mm3": shape.volume_mm3,
                f"{name}_length_mm": shape.length_mm,
                f"{name}_width_mm": shape.width_mm,
                f"{name}_posterior_mm3": shape.posterior_epiphysis_mm3,
                f"{name}_anterior_mm3": shape.anterior_epiphysis_mm3,
            }
        )
        for plane, profile in shape.profiles.items():
            prefix = name if plane == "sagittal" else f"{name}_{plane}"
            row.update(
                {
                    f"{prefix}_curvature_per_mm": profile.midline_curvature_per_mm,
                    f"{prefix}_depth_um": profile.midline_depth_um,
                    # To the picometre: a fit of an exact arc leaves a residual of round-off,
                    # whose last digits would follow the memory layout, not the shape.
                    f"{prefix}_fit_residual_um": round(profile.midline_residual_um, 6),
                    f"{prefix}_fit_width_mm": profile.midline_fit_width_mm,
                }
            )
            profile_rows += profile.rows(body=name, plane=plane)
    return row, profile_rows


def code_version() -> str:
    """The checkout's commit, with "+changes" when its tracked files differ from it;
    "unknown" outside a git checkout."""
    here = pathlib.Path(__file__).resolve().parent.parent

    def git(*args) -> str:
        command = ["git", "-C", str(here), *args]
        return subprocess.run(
            command, capture_output=True, text=True, check=True, timeout=30
        ).stdout.strip()

    try:
        commit = git("rev-parse", "--short=12", "HEAD")
        changed = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+changes" if changed else "")


def versions() -> dict:
    """The versions of the code and the stack the run used, and its number of ranks."""
    import basix
    import gmsh
    import petsc4py
    import ufl

    return {
        "code": code_version(),
        "dolfinx": dolfinx.__version__,
        "basix": basix.__version__,
        "ufl": ufl.__version__,
        "petsc4py": petsc4py.__version__,
        "gmsh": gmsh.__version__,
        "mpi_ranks": MPI.COMM_WORLD.size,
    }


def _done(row: dict, state: dict) -> bool:
    """Whether the metrics row of a (sub-)step is one the state counts as done."""
    step, substep = int(row["step"]), int(row.get("substep") or 0)
    done = state["completed_steps"]
    return step <= done or (step == done + 1 and substep <= state.get("completed_substeps", 0))


def _mesh_name(folder: str, step: int, substep: int, ends_step: bool) -> str:
    """step-NNNN at the end of a step (as with one sub-step a step), else step-NNNN.K."""
    return f"{folder}/step-{step:04d}" + ("" if ends_step else f".{substep}")


@dataclass
class Evaluation:
    """The growth rates of one shape: its poses solved, the density, and the rates
    per unit growth time [1/step] (GrowthLawParameters.dt_steps = 1)."""

    poses: dict
    cd: dolfinx.fem.Function
    rates: GrowthRates
    contact_s: float


@contextlib.contextmanager
def at_geometry(mesh: dolfinx.mesh.Mesh, x: np.ndarray):
    """The mesh with its nodes at `x` for a while (the fields of a sub-step are
    written on the shape its rates were taken on), then where they were."""
    now = mesh.geometry.x.copy()
    mesh.geometry.x[:] = x
    try:
        yield mesh
    finally:
        mesh.geometry.x[:] = now


def readings(config: RunConfig) -> dict:
    """The run's value of each choice the paper leaves open (docs/model.md), by TOML key."""
    k, g, c = config.joint.kinematics, config.growth, config.joint.capsule
    return {
        "loading.pivot": k.pivot,
        "loading.direction": k.direction,
        "growth.stimulus": g.stimulus,
        "growth.inhibition": g.inhibition,
        "growth.stimulus_length_mm": g.stimulus_length_mm,
        "growth.support_band_mm": g.support_band_mm,
        "growth.k_per_step": g.k_per_step,
        "growth.density": g.density,
        "growth.xi_one_at": g.xi_one_at,
        "growth.biological_share": g.biological_share,
        "growth.weight_per_MPa": None if g.biological_share is not None else g.weight_per_MPa,
        # Not the paper's, but what a study may raise (runs/batch.py): what ran.
        "growth.integrator": g.integrator,
        "growth.substeps": g.substeps if g.integrator == "fixed" else None,
        "growth.tolerance": g.tolerance if g.integrator == "heun" else None,
        "geometry.capsule.cavity_mm": None if c is None else c.cavity_mm,
    }


def config_text(config: RunConfig) -> str:
    """What config.toml records: the file as written, what the run overrode of it,
    and, as comments, the reading of every open choice, defaults included."""
    if config.source:
        text = config.source.read_text()
        written = load(config.source)
        for part in ("mesh", "capsule", "phases", "growth", "solver"):
            held = config.joint if part in ("mesh", "capsule") else config
            value = getattr(held, part)
            if value != getattr(written.joint if held is config.joint else written, part):
                text += f"\n# run with the {part} overridden: {value}\n"
    else:
        text = f"name = {json.dumps(config.name)}\n# built in code, not read from a file\n"
    text += "\n# The paper's open choices as this run read them (docs/model.md):\n"
    for key, value in readings(config).items():
        if value is not None:
            text += f"#   {key} = {json.dumps(value)}\n"
    return text


def evaluate_rates(
    jm: models.JointMesh,
    config: RunConfig,
    phase,
    state: dict,
    frames0: dict,
    density: DensityParameters,
    label: str,
    warm: dict[str, ContactState],
) -> Evaluation:
    """The growth rates of the mesh's shape now: its poses solved, each from its
    state in `warm` where it has one, the density and the law's rates per unit
    growth time; on the first loaded evaluation of a run whose share is given, the
    weight that gives it, kept in `state`.

    Raises:
        RunError: on every rank, naming `label`, from a pose that fails.
    """
    kind = Phase.DYNAMIC if phase.kind == "dynamic" else Phase.STATIC
    poses = {}
    for name in phase.poses:
        try:
            poses[name] = load_pose(
                jm,
                config.joint,
                config.joint_at(name),
                config.loading,
                config.solver,
                f"{label} pose {name}",
                warm.get(name),
            )
        except (PoseError, ActiveSetError, KrylovError) as error:
            # Raised on every rank alike (the solvers' tests are on reduced values): the
            # run can stop cleanly, with the steps already written kept.
            raise RunError(str(error)) from error
    cd = density_field(jm, frames0, density)
    W = cd.function_space
    sigmas = []
    for p in poses.values():
        s = dolfinx.fem.Function(W)
        s.x.array[:] = p.sigma_h
        sigmas.append(s)
    stimulated = stimulated_nodes(jm, W, frames0, config.growth.support_band_mm)
    g = config.growth
    law = GrowthLawParameters(
        dt_steps=1.0,
        stimulus=g.stimulus,
        inhibition=g.inhibition,
        stimulus_length_mm=g.stimulus_length_mm,
    )
    if sigmas and config.growth.biological_share is not None and "weight_per_MPa" not in state:
        state["weight_per_MPa"] = calibrated_weight(
            cd, sigmas, kind, jm.cell_tags, config.growth.biological_share, law, stimulated
        )
    law = dataclasses.replace(
        law, weight_per_MPa=state.get("weight_per_MPa", config.growth.weight_per_MPa)
    )
    rates = growth_rates(cd, sigmas, kind, law, stimulated)
    return Evaluation(poses, cd, rates, sum(p.timings["solve_s"] for p in poses.values()))


def pose_columns(poses: dict, capsule: bool) -> dict:
    """The metrics.csv columns of a sub-step's poses."""
    row = {}
    for name, p in poses.items():
        row.update(
            {
                f"pose_{name}_force_mN": p.force_mN,
                f"pose_{name}_peak_compression_MPa": p.peak_compression_MPa,
                f"pose_{name}_peak_contact_MPa": p.peak_contact_MPa,
                f"pose_{name}_peak_support_MPa": p.peak_support_MPa,
                f"pose_{name}_contact_area_mm2": p.contact_area_mm2,
                f"pose_{name}_active_set_iterations": p.active_set_iterations,
                f"pose_{name}_krylov_iterations": p.krylov_iterations,
                f"pose_{name}_solve_s": p.timings["solve_s"],
                f"pose_{name}_warm_start": int(p.warm),
            }
        )
        if capsule:
            row[f"pose_{name}_capsule_force_mN"] = p.capsule_force_mN
    return row


def substep_fields(start: Evaluation, increment: np.ndarray) -> dict[str, np.ndarray]:
    """The nodal fields of a sub-step: sigma_h per pose and their mean, the density
    and the rates at its start, and the growth strain it grew by."""
    fields = {f"sigma_h_{name}_MPa": p.sigma_h for name, p in start.poses.items()}
    if start.poses:
        fields["sigma_h_mean_MPa"] = np.mean([p.sigma_h for p in start.poses.values()], axis=0)
    fields.update(
        Cd_per_step=start.cd.x.array,
        growth_rate_biological=start.rates.biological.x.array,
        growth_rate_mechanical=start.rates.mechanical.x.array,
        growth_strain=increment,
    )
    return fields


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

    on_rank(comm, 0, write_start, WriteError, f"cannot write the start of the run in {out}")
    state = {
        "completed_steps": 0,
        "completed_substeps": 0,
        "rest_approach_mm": rest_approach,
        "mesh": "checkpoint/step-0000.msh",
    }
    checkpoint.write_state(out / "state.json", state, comm)
    return state


class GrowingJoint:
    """The joint's shape during one sub-step, with the operations that
    growth/integrator.py steps it by (integrator.GrowingShape): its rates
    evaluated (the poses solved, each from its state in `warm`, which the solves
    then update; the first evaluation is the sub-step's start, later ones
    "heun"'s predictors), its growth by a nodal strain increment (grow, warp,
    realign), and its nodes kept and put back.

    Args:
        jm: the joint's mesh, grown in place.
        config: the run.
        phase: the growth step's phase.
        state: the run's state (its weight and the rudiments' rest approach).
        frames0: the rudiments' initial frames.
        density: the density law.
        warm: {pose: the state its last solve ended in}, updated by every evaluation.
        where: names the sub-step in errors.
    """

    def __init__(self, jm, config, phase, state, frames0, density, warm, where):
        self.jm, self.config, self.phase, self.state = jm, config, phase, state
        self.frames0, self.density, self.warm, self.where = frames0, density, warm, where
        self.evaluations: list[Evaluation] = []
        self.quality: float | None = None  # the worst mean ratio after the last growth
        self._grown = None

    def evaluate(self) -> Evaluation:
        """The rates of the shape now (evaluate_rates)."""
        label = f"{self.where} predictor" if self.evaluations else self.where
        c = self.config
        e = evaluate_rates(
            self.jm, c, self.phase, self.state, self.frames0, self.density, label, self.warm
        )
        self.warm.update((n, p.contact_state) for n, p in e.poses.items() if p.contact_state)
        if self._grown is None:
            self._grown = grown_dofs(e.cd.function_space, self.jm.cell_tags)
        self.evaluations.append(e)
        return e

    @staticmethod
    def rate(evaluation: Evaluation) -> np.ndarray:
        """The nodal growth-strain rate of an evaluation [1/step]."""
        return evaluation.rates.strain.x.array

    def advance(self, increment: np.ndarray) -> None:
        """Grow by a nodal strain increment; may raise RetryShorter (inverted cells)."""
        strain = dolfinx.fem.Function(self.evaluations[0].cd.function_space)
        strain.x.array[:] = increment
        c = self.config
        try:
            self.quality = grow(
                self.jm,
                strain,
                c.solver.growth,
                load_direction(c.joint),
                self.state["rest_approach_mm"],
            )
        except KrylovError as error:
            raise RunError(f"{self.where}: growth solve: {error}") from error

    def keep(self) -> np.ndarray:
        return self.jm.mesh.geometry.x.copy()

    def restore(self, x: np.ndarray) -> None:
        self.jm.mesh.geometry.x[:] = x

    def largest(self, values: np.ndarray) -> float:
        """The largest |value| over the grown nodes, on every rank."""
        return largest(values, self._grown, self.jm.mesh.comm)


@dataclass
class _Run:
    """What every sub-step of a run reads: the run, its folder, its metrics columns,
    the rudiments' initial frames and the density law."""

    config: RunConfig
    out: pathlib.Path
    cols: list[str]
    frames0: dict
    density: DensityParameters
    comm: MPI.Comm


@dataclass
class _Grown:
    """One sub-step grown: the mesh, the integrator's sub-step, the rates at its
    start and the shape they were taken on, where it ends, and what it took."""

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
    the_run = _Run(
        config,
        out,
        columns(config),
        models.layout(config.joint),
        DensityParameters(
            profile=config.growth.density,
            xi_one_at=config.growth.xi_one_at,
            k_per_step=config.growth.k_per_step,
        ),
        comm,
    )
    last = config.steps if stop_after is None else min(config.steps, stop_after)
    state = _open(the_run, resume, last)
    # Rows past the last completed sub-step were written by a run stopped before
    # its state: they are recomputed.
    rows = [r for r in read_metrics(out / "metrics.csv") if _done(r, state)]
    # Each pose starts from the state its last solve ended in, kept with the checkpoint.
    warm = (
        from_arrays(checkpoint.load_arrays(out / state["warm_start"]))
        if state.get("warm_start")
        else {}
    )
    while _time_done(state) < last - 1e-9:
        started = time.perf_counter()
        grown = _grow_substep(the_run, state, warm)
        row = _substep_row(the_run, state, grown)
        jm, row["remesh_s"] = _remesh_if_worn(the_run, grown, warm)
        state = _save_substep(the_run, state, jm, grown, row, rows, warm, started)
    return read_metrics(out / "metrics.csv")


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

    on_rank(comm, 0, write, WriteError, f"cannot note the resume in {out / 'versions.json'}")


def _grow_substep(the_run: _Run, state: dict, warm: dict) -> _Grown:
    """The next sub-step from the last completed one on disk: its mesh read back, its
    rates evaluated and the integrator's sub-step grown."""
    config, comm = the_run.config, the_run.comm
    step, substep = state["completed_steps"] + 1, state.get("completed_substeps", 0) + 1
    control = config.control_of_step(step)
    n = control.substeps
    t = state.get("time_steps", step - 1 + (substep - 1) / n)
    try:
        jm = checkpoint.load(rudiments_only(config.joint), the_run.out / state["mesh"], comm)
    except checkpoint.CheckpointError as error:
        raise RunError(
            f"{config.name} step {step}: cannot start from the last completed step: "
            f"{error} (--resume needs the files of the run as it left them)"
        ) from error
    phase = config.phase_of_step(step)
    where = f"{config.name} step {step}"
    if control.integrator == "heun" or n > 1 or t > step - 1:
        where += f" sub-step {substep} (t = {t:.6g} steps)"

    joint = GrowingJoint(jm, config, phase, state, the_run.frames0, the_run.density, warm, where)
    start = joint.evaluate()
    start_x = joint.keep()
    growth_started = time.perf_counter()
    try:
        next_dt = state.get("next_dt_steps", control.first_dt_steps)
        if substep == 1 and step > 1 and config.control_of_step(step - 1) != control:
            # The last phase's sub-steps followed rates of another stepping.
            next_dt = control.first_dt_steps
        sub = integrator.substep(joint, start, t, step, next_dt, control)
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
        contact_s,
        time.perf_counter() - growth_started - (contact_s - start.contact_s),
    )


def _substep_row(the_run: _Run, state: dict, grown: _Grown) -> dict:
    """The metrics row of a grown sub-step, so far: its time stepping, its poses and
    the rudiments' biological shares; its fields written on the shape its rates were
    taken on."""
    config, jm, sub, start = the_run.config, grown.jm, grown.sub, grown.start
    step, substep = grown.step, grown.substep
    row = {
        "step": step,
        "substep": substep,
        "time_steps": grown.t_end,
        "phase": config.phase_of_step(step).kind,
        "weight_per_MPa": state.get("weight_per_MPa", config.growth.weight_per_MPa),
        "max_strain_increment": largest(
            sub.increment, grown_dofs(start.cd.function_space, jm.cell_tags), jm.mesh.comm
        ),
        "dt_steps": sub.dt_steps,
        "error_estimate": "" if sub.error is None else sub.error,
        "rejected_substeps": sub.rejected,
    }
    row.update(pose_columns(start.poses, config.joint.capsule is not None))
    output_started = time.perf_counter()
    with at_geometry(jm.mesh, grown.start_x):
        for body in RUDIMENTS:
            row[f"{body.name.lower()}_biological_share"] = biological_share(
                start.rates, jm.cell_tags, int(body)
            )
        write_fields(
            the_run.out / _mesh_name("fields", step, substep, grown.ends_step),
            jm.mesh,
            substep_fields(start, sub.increment),
            start.cd.function_space,
            grown.t_end,
        )
    row["output_s"] = time.perf_counter() - output_started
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
    """Measure the grown shape, write its profiles, checkpoint and warm states, the
    metrics with its row, and last the state that counts the sub-step done (a
    sub-step counts only once all of it is on disk); the new state."""
    config, out, comm = the_run.config, the_run.out, the_run.comm
    step, substep, ends_step = grown.step, grown.substep, grown.ends_step
    output_started = time.perf_counter()
    shape, profiles = shape_columns(jm, the_run.frames0, config.joint.rudiment.radius_mm)
    row.update(shape)
    profiles_path = out / (_mesh_name("profiles", step, substep, ends_step) + ".csv")
    on_rank(
        comm,
        0,
        lambda: write_profiles(profiles_path, profiles),
        WriteError,
        f"cannot write {profiles_path}",
    )
    mesh_name = _mesh_name("checkpoint", step, substep, ends_step) + ".msh"
    checkpoint.save(jm, out / mesh_name)
    warm_name = None
    if warm:
        warm_name = mesh_name.removesuffix(".msh") + ".warm.npz"
        checkpoint.save_arrays(out / warm_name, to_arrays(warm), comm)
    row.update(
        min_quality=grown.quality,
        remeshed=int(jm is not grown.jm),
        contact_s=grown.contact_s,
        growth_s=grown.growth_s,
        output_s=row["output_s"] + time.perf_counter() - output_started,
        wall_s=time.perf_counter() - started,
    )
    rows.append(row)
    on_rank(
        comm,
        0,
        lambda: write_metrics(out / "metrics.csv", the_run.cols, rows),
        WriteError,
        f"cannot write {out / 'metrics.csv'}",
    )
    earlier_warm = state.get("warm_start")
    state = dict(
        state,
        completed_steps=step if ends_step else step - 1,
        completed_substeps=0 if ends_step else substep,
        time_steps=grown.t_end,
        next_dt_steps=grown.sub.next_dt_steps,
        mesh=mesh_name,
        warm_start=warm_name,
    )
    checkpoint.write_state(out / "state.json", state, comm)
    if comm.rank == 0 and earlier_warm and earlier_warm != warm_name:
        # Only the last is ever read (a resume starts from the last state).
        (out / earlier_warm).unlink(missing_ok=True)
    if comm.rank == 0:
        phase = config.phase_of_step(step)
        print(_progress(grown.where, phase.kind, grown.start.poses, grown.sub, row), flush=True)
    return state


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


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit code (2: a named error, on every rank)."""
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
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    try:
        config = load(args.config)
        if args.mesh is not None:
            config = with_mesh_level(config, args.mesh)
        why = lost_on_exit(args.out)
        if why is not None:
            # The run would write into the environment alone, and lose it all at its end.
            raise RunError(f"--out {args.out}: the run's files would be lost: {why}")
        run(
            config,
            args.out / config.name,
            resume=args.resume,
            stop_after=args.stop_after,
            comm=comm,
        )
    except NAMED_ERRORS as error:
        # Raised on every rank alike (models/parallel.py): all stop cleanly.
        if comm.rank == 0:
            print(f"error: {error}", flush=True)
        return 2
    except Exception:
        # An unforeseen error, perhaps on one rank only, would leave the others
        # waiting forever in their next collective call: stop them all.
        traceback.print_exc()
        sys.stdout.flush()
        comm.Abort(1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
