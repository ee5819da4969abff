"""What the capsule costs and changes in one pose: the same pose with and without it.

    env/run mpirun -n 2 python3 benchmarks/capsule_pose.py [--dims 2 3] [--poses-3d 45 90 120]
    # writes benchmarks/results/capsule-pose.json and .md

The hinge of runs/hinge-2d-share80.toml and runs/hinge-3d-share80.toml on its
first mesh (the shipped level), each pose loaded as a run loads it
(solvers.joint_pose.load_pose) without the capsule and with it, alternately, in
one process: the ratio of the two wall times is the capsule's cost. The time
with the capsule includes meshing it about the rudiments (models/capsule.py),
which is also timed alone. Reported per pose: wall times, active-set and Krylov
iterations, the rudiments' contact force, the capsule's force, sigma_h near the
contact, and the cells of the pose's mesh. Run alone on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

from mpi4py import MPI

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import models  # noqa: E402
from models.capsule import capsule_about  # noqa: E402
from runs.config import load  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.zones import initial_mesh  # noqa: E402
from solvers.joint_pose import into_pose, load_pose  # noqa: E402

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def cells(mesh) -> int:
    return mesh.topology.index_map(mesh.topology.dim).size_global


def measure(name: str, poses: list[str], comm: MPI.Comm) -> list[dict]:
    """Each pose of run `name` without and with the capsule."""
    config = load(name)
    plain = dataclasses.replace(config, joint=config.joint.replace(capsule=None))
    capsule = dataclasses.replace(config, joint=config.joint.replace(capsule=models.Capsule()))
    jm = initial_mesh(plain, comm)
    rows = []
    for pose in poses:
        row = {"run": name, "dim": config.joint.dim, "pose": pose, "rudiment_cells": cells(jm.mesh)}
        for label, c in (("without", plain), ("with", capsule)):
            comm.barrier()
            t0 = time.perf_counter()
            p = load_pose(jm, c.joint, c.joint_at(pose), c.loading, c.solver, f"{name} {pose}")
            row[f"{label}_s"] = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
            row[f"{label}_force_mN"] = p.force_mN
            row[f"{label}_peak_contact_kPa"] = 1e3 * p.peak_contact_MPa
            row[f"{label}_area_mm2"] = p.contact_area_mm2
            row[f"{label}_active_set_iterations"] = p.active_set_iterations
            row[f"{label}_krylov_iterations"] = p.krylov_iterations
        row["capsule_force_mN"] = p.capsule_force_mN
        x0 = jm.mesh.geometry.x.copy()
        direction = into_pose(jm, capsule.joint, capsule.joint_at(pose))
        comm.barrier()
        t0 = time.perf_counter()
        pose_mesh = capsule_about(jm, capsule.joint_at(pose), direction)
        row["capsule_mesh_s"] = comm.allreduce(time.perf_counter() - t0, op=MPI.MAX)
        row["pose_cells"] = cells(pose_mesh.jm.mesh)
        jm.mesh.geometry.x[:] = x0
        row["ratio"] = row["with_s"] / row["without_s"]
        if comm.rank == 0:
            print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def table(rows: list[dict], ranks: int) -> str:
    lines = [
        f"# The capsule in one pose: with against without ({ranks} ranks)",
        "",
        "| run | pose | cells without / with | s without | s with (meshing) | ratio "
        "| active-set its | Krylov its | force without / with (mN) | capsule force (mN) "
        "| sigma_h near contact without / with (kPa) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['pose']} | {r['rudiment_cells']} / {r['pose_cells']} "
            f"| {r['without_s']:.1f} | {r['with_s']:.1f} ({r['capsule_mesh_s']:.1f}) "
            f"| {r['ratio']:.1f} "
            f"| {r['without_active_set_iterations']} / {r['with_active_set_iterations']} "
            f"| {r['without_krylov_iterations']} / {r['with_krylov_iterations']} "
            f"| {r['without_force_mN']:.4f} / {r['with_force_mN']:.4f} "
            f"| {r['capsule_force_mN']:.2e} "
            f"| {r['without_peak_contact_kPa']:.2f} / {r['with_peak_contact_kPa']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    parser.add_argument("--poses-2d", nargs="+", default=["45", "90", "120"])
    parser.add_argument("--poses-3d", nargs="+", default=["45", "90", "120"])
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    rows = []
    for dim in args.dims:
        poses = args.poses_2d if dim == 2 else args.poses_3d
        rows += measure(f"hinge-{dim}d-share80", poses, comm)
    if comm.rank == 0:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "capsule-pose.json").write_text(
            json.dumps({"code": code_version(), "ranks": comm.size, "rows": rows}, indent=2) + "\n"
        )
        (RESULTS / "capsule-pose.md").write_text(table(rows, comm.size))


if __name__ == "__main__":
    main()
