"""The contact solve's tolerances against the converged sigma_h of a joint's pose.

    env/run mpirun -n 2 python3 benchmarks/contact_tolerances.py [hinge-3d-share80]
        [--pose 45] [--mesh CHECKPOINT.msh] [--warm CHECKPOINT.msh]

One pose of a run, solved as a growth step solves it (solvers/joint_pose.py):
first at reference tolerances far tighter than any shipped (Krylov rtol 1e-11,
active-set tolerance 1e-4, penetration 1e-4 of the load), then once at the
shipped values and once for each variant below, which changes one tolerance
from the shipped value. Each row records the active-set passes, the Krylov
iterations of each, the time, and how far sigma_h lies from the reference's:
the largest nodal difference over the rudiments, as a fraction of the
reference's peak compression. Issue 24 asks that none of the tolerances be
looser than what moves sigma_h near the contact by 0.1 %.

With --warm, every solve but the reference is given the state a solve of the
same pose on that mesh (a sub-step earlier) ended in, and the variants that set
contact.warm_start = true start from it, as a run's poses do
(solvers/warm_start.py), so that the passes a warm start saves are measured on
the same problem.

The numbers go to benchmarks/results/contact-tolerances-<name>-<pose>-<ranks>ranks.json
and .md. Run it alone on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

import numpy as np
from mpi4py import MPI

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from runs import checkpoint  # noqa: E402
from runs.config import load  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.zones import initial_mesh, rudiments_only  # noqa: E402
from solvers.joint_pose import load_pose  # noqa: E402

REFERENCE = {
    "linear.rtol": 1e-11,
    "contact.active_set_tolerance": 1e-4,
    "contact.penetration_rtol": 1e-4,
}
VARIANTS = [
    {},
    {"linear.rtol": 1e-8},
    {"linear.rtol": 1e-7},
    {"linear.rtol": 1e-6},
    {"contact.unsettled_rtol": 1e-4},
    {"contact.unsettled_rtol": 1e-3},
    {"contact.active_set_tolerance": 5e-4},
    {"contact.active_set_tolerance": 1e-2},
    {"contact.penetration_rtol": 1e-2},
]


def solvers_with(solver, changes: dict):
    """The run's solver parameters with `changes` ({"contact.x" or "linear.x": value})."""
    parts = {"contact": {}, "linear": {}}
    for key, value in changes.items():
        part, name = key.split(".")
        parts[part][name] = value
    return dataclasses.replace(
        solver,
        contact=dataclasses.replace(solver.contact, **parts["contact"]),
        linear=dataclasses.replace(solver.linear, **parts["linear"]),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default="hinge-3d-share80")
    parser.add_argument("--pose", default=None, help="the pose (default: the start pose)")
    parser.add_argument("--mesh", type=pathlib.Path, default=None, help="a run's checkpoint")
    parser.add_argument("--warm", type=pathlib.Path, default=None, help="an earlier checkpoint")
    parser.add_argument(
        "--variants",
        type=json.loads,
        default=VARIANTS,
        help='a JSON list of changes, e.g. \'[{"contact.penetration_rtol": 1e-4}]\'',
    )
    parser.add_argument("--tag", default="", help="appended to the results' file names")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    config = load(args.config)
    pose = args.pose or config.start_pose

    def mesh(path):
        if path is None:
            return initial_mesh(config, comm)
        return checkpoint.load(rudiments_only(config.joint), path, comm)

    def solve(jm, changes, warm=None):
        started = time.perf_counter()
        p = load_pose(
            jm,
            config.joint,
            config.joint_at(pose),
            config.loading,
            solvers_with(config.solver, changes),
            f"{config.name} pose {pose}",
            warm,
        )
        return p, time.perf_counter() - started

    warm = None
    if args.warm is not None:
        # With warm_start on, so that the solver names its dofs and the state carries u.
        warm = solve(mesh(args.warm), {"contact.warm_start": True})[0].contact_state
    jm = mesh(args.mesh)
    reference, _ = solve(jm, REFERENCE)
    n_owned = jm.mesh.topology.index_map(0).size_local
    peak = reference.peak_compression_MPa
    rows = []
    for changes in args.variants:
        p, seconds = solve(jm, changes, warm)
        apart = np.abs(p.sigma_h - reference.sigma_h)[:n_owned]
        difference = comm.allreduce(float(np.max(apart, initial=0.0)), op=MPI.MAX)
        # One rim node or a patch: how many nodes lie more than 1 % of the peak apart.
        over_1pct = comm.allreduce(int(np.count_nonzero(apart > 0.01 * peak)), op=MPI.SUM)
        rows.append(
            {
                "changed": changes or "shipped",
                "warm_start": p.warm,
                "active_set_iterations": p.active_set_iterations,
                "krylov_per_pass": [q["krylov"] for q in p.timings["passes"]],
                "krylov_iterations": p.krylov_iterations,
                "solve_s": seconds,
                "sigma_h_difference_of_peak": difference / peak,
                "nodes_over_1pct_of_peak": over_1pct,
                "peak_compression_difference": p.peak_compression_MPa / peak - 1,
                "force_difference": p.force_mN / reference.force_mN - 1,
            }
        )
        if comm.rank == 0:
            print(rows[-1], flush=True)
    if comm.rank != 0:
        return
    stem = f"contact-tolerances-{config.name}-{pose}-{comm.size}ranks{args.tag}"
    results = HERE / "results"
    record = {
        "config": config.name,
        "pose": pose,
        "mesh": str(args.mesh or "first mesh"),
        "warm_from": None if args.warm is None else str(args.warm),
        "ranks": comm.size,
        "code": code_version(),
        "reference": {**REFERENCE, "peak_compression_MPa": peak, "force_mN": reference.force_mN},
        "rows": rows,
    }
    (results / f"{stem}.json").write_text(json.dumps(record, indent=2) + "\n")
    lines = [
        f"Contact tolerances of {config.name}, pose {pose}, on {comm.size} ranks "
        f"(benchmarks/contact_tolerances.py, code {record['code']}); mesh {record['mesh']}"
        + (f", every solve warm from {args.warm}" if args.warm else ", cold solves")
        + f". Reference: {REFERENCE}, peak compression {peak:.6g} MPa.",
        "",
        "| changed from shipped | passes | Krylov per pass | s | max sigma_h difference "
        "(of peak) | nodes > 1 % of peak | peak | force |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        changed = r["changed"] if isinstance(r["changed"], str) else ", ".join(
            f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
            for k, v in r["changed"].items()
        )
        lines.append(
            f"| {changed} | {r['active_set_iterations']} | {r['krylov_per_pass']} | "
            f"{r['solve_s']:.1f} | {100 * r['sigma_h_difference_of_peak']:.3f} % | "
            f"{r['nodes_over_1pct_of_peak']} | "
            f"{100 * r['peak_compression_difference']:+.3f} % | "
            f"{100 * r['force_difference']:+.4f} % |"
        )
    (results / f"{stem}.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
