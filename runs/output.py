"""What a completed sub-step leaves in the run's folder, written in one place.

    fields/step-NNNN[.K]/fields.xdmf    sigma_h per pose and their mean, the density,
                                        the rates and the growth strain (ParaView)
    profiles/step-NNNN[.K].csv          the articular profiles of the grown shape
    checkpoint/step-NNNN[.K].msh        the grown mesh, which the next sub-step reads
    checkpoint/step-NNNN[.K].warm.npz   the poses' last contact states (warm starts)
    checkpoint/step-NNNN[.K].json       the state that counts it done, kept: a resume
                                        whose last checkpoint is damaged goes on
                                        from the last intact one before it
    metrics.csv                         every row so far, this sub-step's last
    state.json                          what counts the sub-step done
    write-errors.log                    what HDF5 printed where a write failed

A step's last sub-step is named step-NNNN, the others step-NNNN.K. The state
is written last: a run stopped before it has not done the sub-step, and its
resume makes it again from the checkpoint the state names. Every file is
written under a temporary name and renamed (runs/atomic.py).
"""

from __future__ import annotations

import contextlib
import pathlib
import time
from dataclasses import dataclass

import dolfinx
import numpy as np
from mpi4py import MPI

import models
from growth.joint import Evaluation
from runs import checkpoint
from runs.atomic import (
    CollectiveWrite,
    WriteError,
    left_open,
    replace_atomically,
    write_on_rank,
)
from runs.metrics import write_metrics, write_profiles
from solvers.warm_start import to_arrays

# Where the diagnostics of a failed parallel write go instead of the terminal.
WRITE_LOG = "write-errors.log"


def step_name(step: int, substep: int, ends_step: bool) -> str:
    """The name of a sub-step's files: step-NNNN at the end of a step (as with one
    sub-step a step), else step-NNNN.K."""
    return f"step-{step:04d}" + ("" if ends_step else f".{substep}")


def keep_state(out: pathlib.Path, state: dict, comm: MPI.Comm) -> None:
    """Keep `state` beside the checkpoint it names, as checkpoint/step-NNNN[.K].json
    (collective)."""
    checkpoint.write_state(out / pathlib.Path(state["mesh"]).with_suffix(".json"), state, comm)


def kept_states(out: pathlib.Path) -> list[dict]:
    """The states kept beside the checkpoints of the run in `out`, those that can be
    read (the same on every rank)."""
    states = []
    for path in sorted((out / "checkpoint").glob("step-*.json")):
        try:
            state = checkpoint.read_state(path)
        except checkpoint.CheckpointError:
            continue
        if state is not None:
            states.append(state)
    return states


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


def write_fields(
    path: pathlib.Path,
    mesh: dolfinx.mesh.Mesh,
    fields: dict[str, np.ndarray],
    W: dolfinx.fem.FunctionSpace,
    time_steps: float,
    log: pathlib.Path | None = None,
) -> None:
    """Nodal fields, atomically, as one XDMF file in the folder `path`, stamped with
    the growth time in steps (collective).

    Raises:
        WriteError: on every rank, naming `path` and why; HDF5's diagnostics are
            appended to `log`, not printed.
    """

    def write(tmp: pathlib.Path):
        write_on_rank(mesh.comm, tmp, lambda: tmp.mkdir(parents=True))
        functions = []
        for name, values in fields.items():
            f = dolfinx.fem.Function(W, name=name)
            f.x.array[:] = values
            functions.append(f)
        with CollectiveWrite(mesh.comm, path, log) as io:
            xdmf = io.call(lambda: dolfinx.io.XDMFFile(mesh.comm, str(tmp / "fields.xdmf"), "w"))
            try:
                io.call(lambda: xdmf.write_mesh(mesh))
                for f in functions:
                    io.call(lambda: xdmf.write_function(f, float(time_steps)))
            except WriteError:
                try:
                    io.call(xdmf.close)  # collective too
                except WriteError:
                    left_open(xdmf)
                raise
            try:
                io.call(xdmf.close)
            except WriteError:
                left_open(xdmf)
                raise

    replace_atomically(write, path, mesh.comm)


@dataclass
class SubstepFiles:
    """What a completed sub-step writes.

    stem: its files' name below their folders (step_name).
    time_steps: the growth time at its end [steps].
    rates_mesh, rates_x, fields, W: the mesh its rates were taken on, the nodes of
        that shape, the nodal fields (substep_fields) and their space.
    profiles: the grown shape's articular profiles (metrics.shape_columns).
    jm: the mesh the next sub-step goes on from (remeshed, perhaps).
    warm: the poses' contact states, by name; empty without warm starts.
    """

    stem: str
    time_steps: float
    rates_mesh: dolfinx.mesh.Mesh
    rates_x: np.ndarray
    fields: dict[str, np.ndarray]
    W: dolfinx.fem.FunctionSpace
    profiles: list[dict]
    jm: models.JointMesh
    warm: dict


def write_substep(
    out: pathlib.Path,
    files: SubstepFiles,
    cols: list[str],
    rows: list[dict],
    state: dict,
    started: float,
    comm: MPI.Comm,
) -> None:
    """Write a completed sub-step into the run's folder `out` (collective): its
    fields, profiles, checkpoint and warm states, then metrics.csv with `rows`
    (its own row last, whose output_s and wall_s are completed here: the writes
    count as output, `started` is when the sub-step began), then `state`, which
    counts it done and names its checkpoint (mesh, warm_start), kept beside that
    checkpoint too (keep_state).

    Raises:
        WriteError: on every rank, naming the file that could not be written.
    """
    row = rows[-1]
    output_started = time.perf_counter()
    with at_geometry(files.rates_mesh, files.rates_x):
        write_fields(
            out / "fields" / files.stem,
            files.rates_mesh,
            files.fields,
            files.W,
            files.time_steps,
            log=out / WRITE_LOG,
        )
    profiles = out / "profiles" / f"{files.stem}.csv"
    write_on_rank(comm, profiles, lambda: write_profiles(profiles, files.profiles))
    checkpoint.save(files.jm, out / state["mesh"])
    if state["warm_start"]:
        checkpoint.save_arrays(out / state["warm_start"], to_arrays(files.warm), comm)
    row["output_s"] += time.perf_counter() - output_started
    row["wall_s"] = time.perf_counter() - started
    write_on_rank(comm, out / "metrics.csv", lambda: write_metrics(out / "metrics.csv", cols, rows))
    keep_state(out, state, comm)
    checkpoint.write_state(out / "state.json", state, comm)
