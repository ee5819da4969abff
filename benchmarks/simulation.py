"""Time a whole growth simulation and split its steps (issue: speed of runs).

    env/run mpirun -n 2 python3 benchmarks/simulation.py hinge-2d [hinge-3d ...]

Each configuration runs from scratch into a temporary folder; the JSON in
benchmarks/results/simulation-<name>-<ranks>ranks.json holds the wall time of the
run and, per (sub-)step, the seconds in contact solves, growth solve (with warp
and realignment), remesh and output, with their totals, their shares of the
run, and the mean time of one pose's contact solve. `--steps N` stops after N
of the paper's steps (a part of a long 3D run; the JSON says how many ran).
`--keep FOLDER` runs into FOLDER/<name> instead and keeps it, resuming a run
stopped there (within a session: the project's machine starts each session
afresh, without out/ or the cache): the times are then the sum of
its sub-steps' own wall times, whichever process ran them, and the JSON says
how many processes that took.

The machine's speed moves from day to day (a 3D run took 3x as long on one day
as on another, with the same passes and Krylov iterations), so each run is also
timed against a floor measured in the same process: after the run, the first
pose of its last step's phase is solved again on its last shape, with its
floor (one cold elastic solve of the pose's final operator,
benchmarks/pose_floor.py), and the run's times are given in floors too.
"""

import argparse
import json
import pathlib
import shutil
import sys
import tempfile
import time

from mpi4py import MPI

from runs import checkpoint
from runs.config import RunConfig, load
from runs.provenance import code_version
from runs.simulate import run
from runs.zones import rudiments_only
from solvers.joint_pose import load_pose

PARTS = ("contact_s", "growth_s", "remesh_s", "output_s", "wall_s")


def floor(config: RunConfig, folder: pathlib.Path, step: int, comm: MPI.Comm) -> dict:
    """The first pose of step `step`'s phase solved again on the shape after that step,
    with its floor: the yardstick of the run's times on this day's machine."""
    pose = config.phase_of_step(step).poses[0]
    jm = checkpoint.load(
        rudiments_only(config.joint), folder / "checkpoint" / f"step-{step:04d}.msh", comm
    )
    solved = load_pose(
        jm, config.joint, config.joint_at(pose), config.loading, config.solver, pose, floor=True
    )
    t = solved.timings
    return {
        "pose": pose,
        "after_step": step,
        "pose_s": t["solve_s"],
        "active_set_iterations": solved.active_set_iterations,
        "krylov_iterations": solved.krylov_iterations,
        "floor_s": t["floor_s"],
        "floor_krylov_iterations": t["floor_krylov_iterations"],
    }


def benchmark(
    name: str, comm: MPI.Comm, steps: int | None = None, keep: pathlib.Path | None = None
) -> dict:
    config = load(name)
    if keep is None:
        folder = pathlib.Path(tempfile.mkdtemp(prefix=f"bench-{name}-")) if comm.rank == 0 else None
        folder = pathlib.Path(comm.bcast(str(folder) if folder else None, root=0))
    else:
        folder = keep
    comm.barrier()
    resumed = (folder / name / "state.json").is_file()
    started = time.perf_counter()
    rows = run(config, folder / name, resume=resumed, stop_after=steps, comm=comm)
    total = time.perf_counter() - started
    per_step = [
        {
            "step": int(r["step"]),
            "substep": int(r["substep"]),
            "phase": r["phase"],
            "poses": sum(1 for k, v in r.items() if k.endswith("_force_mN") and v != ""),
            **{p: float(r[p]) for p in PARTS},
        }
        for r in rows[1:]
    ]
    steps_run = per_step[-1]["step"] if per_step else 0
    yardstick = floor(config, folder / name, steps_run, comm) if steps_run else None
    comm.barrier()
    if comm.rank == 0 and keep is None:
        shutil.rmtree(folder)
    totals = {p: sum(s[p] for s in per_step) for p in PARTS}
    if keep is not None:
        total = totals["wall_s"]
    poses = sum(s["poses"] for s in per_step)
    per_pose = totals["contact_s"] / poses if poses else None
    in_floors = None
    if yardstick:
        f = yardstick["floor_s"]
        in_floors = {"total": total / f, "contact_s_per_pose": per_pose / f if per_pose else None}
    return {
        "config": name,
        "code": code_version(),
        "ranks": comm.size,
        "mesh": str(config.joint.mesh),
        "integrator": config.growth.stepping.integrator,
        "tolerance": config.growth.stepping.tolerance,
        "substeps": config.growth.stepping.substeps,
        "substeps_run": len(per_step),  # shortened to the increment bound where it asked
        "steps_run": steps_run,
        "steps": config.steps,
        "total_s": total,
        "kept_in": None if keep is None else str(keep / name),
        "started_before": resumed,  # resumed from a run that an earlier process began
        "totals": totals,
        "shares": {p: totals[p] / totals["wall_s"] for p in PARTS if p != "wall_s"},
        "poses_solved": poses,
        "contact_s_per_pose": per_pose,
        "floor": yardstick,
        "in_floors": in_floors,
        "per_step": per_step,
    }


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("names", nargs="*", default=["hinge-2d"])
    parser.add_argument(
        "--steps", type=int, default=None, help="stop after this many of the paper's steps"
    )
    parser.add_argument(
        "--keep", type=pathlib.Path, default=None, help="run into and keep KEEP/<name>, resumed"
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    out = pathlib.Path(__file__).parent / "results"
    for name in args.names:
        result = benchmark(name, comm, args.steps, args.keep)
        if comm.rank == 0:
            out.mkdir(exist_ok=True)
            part = "" if args.steps is None else f"-{args.steps}steps"
            path = out / f"simulation-{name}-{comm.size}ranks{part}.json"
            path.write_text(json.dumps(result, indent=2) + "\n")
            t = result["totals"]
            print(
                f"{name} on {comm.size} ranks: {result['total_s']:.1f} s for "
                f"{result['steps_run']} of {result['steps']} steps (contact {t['contact_s']:.1f}, "
                f"growth {t['growth_s']:.1f}, "
                f"remesh {t['remesh_s']:.1f}, output {t['output_s']:.1f}; "
                f"{result['contact_s_per_pose']:.2f} s a pose; "
                f"floor {(result['floor'] or {}).get('floor_s', float('nan')):.1f} s) -> {path}",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1:])
