"""Where the time of a pose and of a growth sub-step goes.

    env/run mpirun -n 2 python3 benchmarks/time_split.py [hinge-3d-share80] [--pose 90]

Two measurements of one run's configuration, at its shipped mesh:

1. One pose, from the run's first mesh (or `--mesh`, a run's checkpoint: a
   grown shape): the pose solved as a growth step
   solves it (solvers/joint_pose.py), with the contact solver's own split
   (pairing and sparsity, elastic assembly, each active-set pass's assembly
   and Krylov solve, stress recovery) and PETSc's event log for the
   preconditioner set-up (PCSetUp) inside the Krylov solves (KSPSolve), and
   per pass whether it was accurate or loose, how many points changed state,
   how many are in the set after it, and the penetration.
2. The first sub-step of the first growth step, through runs/simulate.py,
   under cProfile on rank 0: the time in each part of a sub-step by the function
   that does it (the mesh read back, the poses, the density and rates, the
   fields, the growth solve, the warp, realignment and quality, the shape
   measures, the checkpoint), and PETSc's events again. The shipped 3D runs
   stop at their first sub-step at growth.max_strain_increment = 0.1 (an
   increment of 0.35): the profile lifts the bound to 1 and cuts the step into
   8 sub-steps (at 2 the growth inverted a cell), which changes what is grown,
   not what a sub-step costs.

`--pose-only` leaves out the second. The numbers go to
benchmarks/results/profile-<name>[-<tag>]-<ranks>ranks.json and .md. Run it
alone on the machine.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import json
import pathlib
import pstats
import shutil
import sys
import tempfile
import time

from mpi4py import MPI
from petsc4py import PETSc

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from runs import checkpoint  # noqa: E402
from runs.config import load  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.simulate import run  # noqa: E402
from runs.zones import initial_mesh, rudiments_only  # noqa: E402
from solvers.joint_pose import load_pose  # noqa: E402

EVENTS = ("KSPSolve", "PCSetUp", "MatAssemblyEnd")

# The parts of a sub-step: (module file, function) -> what it does. Cumulative times,
# so a part holds what it calls; the contact solver's parts are inside load_pose's.
PARTS = {
    ("runs/checkpoint.py", "load"): "mesh read back from the checkpoint",
    ("solvers/joint_pose.py", "load_pose"): "poses (all of load_pose)",
    ("solvers/joint_pose.py", "into_pose"): "  turn into the pose, bring to touch",
    ("solvers/contact.py", "__init__"): "  contact solver set-up: pairing, sparsity, KSP",
    ("solvers/contact.py", "touch_offset"): "  first touch of the paired points",
    ("solvers/contact.py", "_linear_solve"): "  active-set passes: assembly and Krylov",
    ("solvers/contact.py", "_result"): "  stress recovery, forces, areas",
    ("growth/joint.py", "density_field"): "chondrocyte density",
    ("growth/law.py", "growth_rates"): "growth rates",
    ("runs/output.py", "write_fields"): "fields (XDMF)",
    ("growth/eigenstrain.py", "__init__"): "growth solve: assembly, null space, KSP",
    ("growth/eigenstrain.py", "solve"): "growth solve: multigrid set-up and CG",
    ("growth/warp.py", "warp"): "warp",
    ("growth/realign.py", "realign"): "realignment",
    ("growth/warp.py", "mean_ratio"): "quality",
    ("runs/zones.py", "remesh_run"): "remesh",
    ("runs/metrics.py", "shape_columns"): "shape measures and profiles",
    ("runs/checkpoint.py", "save"): "checkpoint written",
}


def petsc_times() -> dict[str, float]:
    """Seconds so far in each of EVENTS (this rank), from PETSc's log."""
    return {e: PETSc.Log.Event(e).getPerfInfo()["time"] for e in EVENTS}


def since(before: dict[str, float]) -> dict[str, float]:
    now = petsc_times()
    return {e: now[e] - before[e] for e in EVENTS}


def profile_pose(name: str, pose: str, comm: MPI.Comm, mesh: pathlib.Path | None = None) -> dict:
    """One pose from the run's first mesh, or from the checkpoint `mesh` (see the
    module docstring)."""
    config = load(name)
    started = time.perf_counter()
    if mesh is None:
        jm = initial_mesh(config, comm)
    else:
        jm = checkpoint.load(rudiments_only(config.joint), mesh, comm)
    meshed = time.perf_counter() - started
    before = petsc_times()
    result = load_pose(jm, config.joint, config.joint_at(pose), config.loading, config.solver, pose)
    return {
        "pose": pose,
        "mesh": "first" if mesh is None else mesh.name,
        "mesh_s": meshed,
        "cells": comm.allreduce(jm.mesh.topology.index_map(jm.mesh.topology.dim).size_local),
        "active_set_iterations": result.active_set_iterations,
        "krylov_iterations": result.krylov_iterations,
        "timings": result.timings,
        "petsc": since(before),
    }


def profile_substeps(name: str, comm: MPI.Comm) -> dict:
    """The first sub-step of 8 of the first growth step, under cProfile on rank 0."""
    config = load(name)
    growth = config.growth.replace(substeps=8, max_strain_increment=1.0)
    config = dataclasses.replace(config, growth=growth)
    folder = pathlib.Path(tempfile.mkdtemp(prefix="profile-")) if comm.rank == 0 else None
    folder = pathlib.Path(comm.bcast(str(folder) if folder else None, root=0))
    profiler = cProfile.Profile()
    before = petsc_times()
    profiler.enable()
    rows = run(config, folder / name, stop_after=1 / 8, comm=comm)
    profiler.disable()
    petsc = since(before)
    if comm.rank == 0:
        shutil.rmtree(folder)
    stats = pstats.Stats(profiler).stats
    parts = {label: 0.0 for label in PARTS.values()}
    for (file, _, function), (_, _, _, cumulative, _) in stats.items():
        for (suffix, wanted), label in PARTS.items():
            if function == wanted and file.endswith(suffix):
                parts[label] += cumulative
    substeps = [r for r in rows if int(r["step"]) == 1]
    wall = sum(float(r["wall_s"]) for r in substeps)
    return {
        "substeps": len(substeps),
        "wall_s": wall,
        "parts_s": parts,
        "petsc": petsc,
        "poses_solved": sum(1 for r in substeps for k in r if k.endswith("_solve_s") and r[k]),
    }


def _mesh_name(pose: dict) -> str:
    mesh = pose.get("mesh", "first")
    return "first mesh" if mesh == "first" else f"mesh {mesh}"


def markdown(result: dict) -> str:
    pose, sub = result["pose"], result.get("substeps")
    t = pose["timings"]
    lines = [
        f"Profile of {result['config']} on {result['ranks']} ranks (benchmarks/time_split.py, "
        f"code {result['code']}; rank 0's times).",
        "",
        f"**One pose** ({pose['pose']}, {_mesh_name(pose)} of {pose['cells']} cells, "
        f"read in {pose['mesh_s']:.1f} s): {t['solve_s']:.1f} s, {pose['active_set_iterations']} "
        f"active-set passes, {pose['krylov_iterations']} Krylov iterations.",
        "",
        "| part | s | share |",
        "| --- | --- | --- |",
    ]
    rows = [
        ("turn into the pose, bring to touch", t["into_pose_s"]),
        ("pairing and sparsity", t["pairing_s"]),
        ("elastic assembly", t["elastic_assembly_s"]),
        ("coupling assembly, all passes", t["assembly_s"]),
        ("Krylov solves, all passes (KSPSolve)", pose["petsc"]["KSPSolve"]),
        ("  of which preconditioner set-up (PCSetUp)", pose["petsc"]["PCSetUp"]),
        ("stress recovery, forces", t["postprocess_s"]),
    ]
    for label, seconds in rows:
        lines.append(f"| {label} | {seconds:.2f} | {seconds / t['solve_s']:.0%} |")
    lines += [
        "",
        "| active-set pass | solve | Krylov iterations | points changed | points in the set "
        "| penetration (mm) | assembly s | solve s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, p in enumerate(t["passes"], 1):
        lines.append(
            f"| {i} | {'accurate' if p['accurate'] else 'loose'} | {p['krylov']} | "
            f"{p['changed']} | {p['active']} | {p['penetration_mm']:.1e} | "
            f"{p['assembly_s']:.2f} | {p['solve_s']:.2f} |"
        )
    if sub is None:
        return "\n".join(lines) + "\n"
    lines += [
        "",
        f"**The first {sub['substeps']} sub-step(s) of 8 of the first growth step** "
        f"({sub['poses_solved']} pose "
        f"solves): {sub['wall_s']:.1f} s. Cumulative times of the functions that do each part "
        "(indented: within the poses).",
        "",
        "| part | s | share |",
        "| --- | --- | --- |",
    ]
    for label, seconds in sub["parts_s"].items():
        lines.append(f"| {label} | {seconds:.2f} | {seconds / sub['wall_s']:.0%} |")
    p = sub["petsc"]
    lines.append(
        f"| PETSc: KSPSolve (contact and growth) | {p['KSPSolve']:.2f} | "
        f"{p['KSPSolve'] / sub['wall_s']:.0%} |"
    )
    lines.append(
        f"| PETSc: PCSetUp within them | {p['PCSetUp']:.2f} | {p['PCSetUp'] / sub['wall_s']:.0%} |"
    )
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("name", nargs="?", default="hinge-3d-share80")
    parser.add_argument("--pose", default="90", help="the pose of the single-pose profile")
    parser.add_argument("--mesh", type=pathlib.Path, default=None, help="a run's checkpoint")
    parser.add_argument("--pose-only", action="store_true", help="no sub-step profile")
    parser.add_argument("--tag", default="", help="in the results' file names")
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    PETSc.Log.begin()
    result = {
        "config": args.name,
        "code": code_version(),
        "ranks": comm.size,
        "pose": profile_pose(args.name, args.pose, comm, args.mesh),
        "substeps": None if args.pose_only else profile_substeps(args.name, comm),
    }
    if comm.rank == 0:
        tag = f"-{args.tag}" if args.tag else ""
        path = HERE / "results" / f"profile-{args.name}{tag}-{comm.size}ranks"
        path.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
        path.with_suffix(".md").write_text(markdown(result))
        print(markdown(result), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
