"""What a 3D contact pose costs against its floor: one elastic solve of its operator.

    env/run mpirun -n 2 python3 benchmarks/pose_floor.py [--work DIR] [--cases NAME ...]

The floor of a pose is one elastic solve, in the same process and on the same
mesh, of the pose's final contact operator (its settled active set and
multipliers frozen) from a cold start: the preconditioner set up afresh and one
Krylov solve to the accurate tolerance (solvers/contact.py, solve_fixed_set).
A contact pose of linear bodies is a sequence of such solves, so its time over
the floor (`ratio`) counts what the active-set passes cost beyond the one solve
any pose needs. Cases (CASES): poses on grown shapes, whose contact has grown
and moved, and one on a first mesh:

- the 3D hinge's pose 45 on its step-2 shape, of the shipped run
  (runs/hinge-3d-share80.toml) and of the run with the paper's nodal sigma_h
  (growth.stimulus_length_mm = 0), which grows the hardest known pose;
- the 3D ball and socket's neutral pose on its step-3 shape (the dynamic
  phase's first step done);
- the 3D hinge's pose 90 on its first mesh.

A grown shape is the checkpoint of its run, grown into `--work` (default
out/pose-floor) and reused there once made. The numbers go to
benchmarks/results/pose-floor.json (a `cases` list, each with its `ratio`)
and .md. Run it alone on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
from dataclasses import dataclass
from typing import Callable

from mpi4py import MPI

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from runs import checkpoint  # noqa: E402
from runs.config import RunConfig, load, with_options  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.simulate import run  # noqa: E402
from runs.zones import initial_mesh, rudiments_only  # noqa: E402
from solvers.joint_pose import load_pose  # noqa: E402


@dataclass(frozen=True)
class Case:
    """A pose of a run on the shape after `after_step` growth steps (0: its first mesh).

    name: the case's name in the results.
    run: a run of runs/.
    options: runs.config.with_options keys that make the run's variant.
    pose: the pose solved.
    after_step: the growth steps grown before it.
    """

    name: str
    run: str
    pose: str
    after_step: int
    options: tuple[tuple[str, object], ...] = ()

    def config(self) -> RunConfig:
        config = load(self.run)
        if self.options:
            config = with_options(config, dict(self.options))
            config = dataclasses.replace(config, name=f"{config.name}-{self.name}")
        return config


NODAL = (("growth.stimulus_length_mm", 0.0),)  # the paper's nodal sigma_h
CASES = [
    Case("hinge-45-step2", "hinge-3d-share80", "45", 2),
    Case("hinge-nodal-45-step2", "hinge-3d-share80", "45", 2, NODAL),
    Case("ball_and_socket-neutral-step3", "ball_and_socket-3d-share80", "neutral", 3),
    Case("hinge-90-first-mesh", "hinge-3d-share80", "90", 0),
]


def shape(case: Case, work: pathlib.Path, comm: MPI.Comm):
    """The mesh the case's pose is solved on: the run's first, or its checkpoint after
    `after_step` steps, grown into `work` where it is not there yet."""
    config = case.config()
    if case.after_step == 0:
        return config, initial_mesh(config, comm)
    folder = work / config.name
    run(config, folder, resume=True, stop_after=case.after_step, comm=comm)
    mesh = folder / "checkpoint" / f"step-{case.after_step:04d}.msh"
    return config, checkpoint.load(rudiments_only(config.joint), mesh, comm)


def measure(case: Case, work: pathlib.Path, comm: MPI.Comm) -> dict:
    """The case's pose, cold as a run solves it, and its floor."""
    config, jm = shape(case, work, comm)
    posed = config.joint_at(case.pose)
    pose = load_pose(jm, config.joint, posed, config.loading, config.solver, case.pose, floor=True)
    t = pose.timings
    return {
        "case": case.name,
        "run": config.name,
        "pose": case.pose,
        "after_step": case.after_step,
        "cells": comm.allreduce(jm.mesh.topology.index_map(jm.mesh.topology.dim).size_local),
        "pose_s": t["solve_s"],
        "active_set_iterations": pose.active_set_iterations,
        "krylov_iterations": pose.krylov_iterations,
        "floor_s": t["floor_s"],
        "floor_krylov_iterations": t["floor_krylov_iterations"],
        "ratio": t["solve_s"] / t["floor_s"],
        "force_mN": pose.force_mN,
    }


def markdown(result: dict) -> str:
    lines = [
        f"A 3D pose against its floor, one cold elastic solve of its final operator "
        f"(benchmarks/pose_floor.py, code {result['code']}, {result['ranks']} ranks).",
        "",
        "| case | cells | pose (s) | active-set passes | Krylov it. | floor (s) | "
        "floor Krylov it. | pose / floor |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in result["cases"]:
        lines.append(
            f"| {c['case']} | {c['cells']} | {c['pose_s']:.1f} | {c['active_set_iterations']} | "
            f"{c['krylov_iterations']} | {c['floor_s']:.1f} | {c['floor_krylov_iterations']} | "
            f"{c['ratio']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def run_cases(
    names: list[str],
    measure: Callable[[str, pathlib.Path, MPI.Comm], dict],
    markdown: Callable[[dict], str],
    stem: str,
    description: str,
    argv: list[str] | None = None,
) -> None:
    """The command line of a benchmark of pose cases: measure the cases asked for
    (`--cases`, all by default) with measure(name, work, comm), keep the last numbers
    of the others, and write benchmarks/results/<stem>.json and its markdown."""
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--work", type=pathlib.Path, default=pathlib.Path("out/pose-floor"))
    parser.add_argument("--cases", nargs="*", default=None, help="some of CASES' names")
    parser.add_argument("--results", type=pathlib.Path, default=HERE / "results")
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    unknown = sorted(set(args.cases or ()) - set(names))
    if unknown:
        raise SystemExit(f"--cases: {', '.join(unknown)} not among {' '.join(names)}")
    path = args.results / f"{stem}.json"
    # A case not measured now keeps its last numbers, so that the cases may be run
    # one job at a time.
    kept = json.loads(path.read_text())["cases"] if path.is_file() else []
    cases = {c["case"]: c for c in kept}
    for name in names:
        if args.cases is None or name in args.cases:
            cases[name] = dict(measure(name, args.work, comm), code=code_version())
            if comm.rank == 0:
                print(f"[{stem}] {cases[name]}", flush=True)
    result = {
        "code": code_version(),
        "ranks": comm.size,
        "cases": [cases[n] for n in names if n in cases],
    }
    if comm.rank == 0:
        path.write_text(json.dumps(result, indent=1) + "\n")
        path.with_suffix(".md").write_text(markdown(result))
        print(markdown(result), flush=True)


def _measure_named(name: str, work: pathlib.Path, comm: MPI.Comm) -> dict:
    return measure(next(c for c in CASES if c.name == name), work, comm)


if __name__ == "__main__":
    run_cases([c.name for c in CASES], _measure_named, markdown, "pose-floor", __doc__)
