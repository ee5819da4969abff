"""What the growth solve costs on a mesh, by the way it is preconditioned.

    env/run mpirun -n 2 python3 benchmarks/growth_solver.py CONFIG [--mesh CHECKPOINT] [--tag T]

The growth solve (growth/eigenstrain.py) is the whole of a biological-only
sub-step and a fifth to a half of a loaded one. Its default, the two-level
p-multigrid with the linear level factorised on every rank, was chosen on the
shipped 3D mesh (docs/benchmarks.md). A sparse factorisation of a 3D mesh
costs more than its size: on the mesh twice as fine in both numbers the
biological-only sub-step took 115 s against 9 s on the shipped one, 12.8x for
about 8x the cells. This measures, on one mesh, the solve's set-up and
iterations under each way of preconditioning it:

- `pmg-cholesky`: the default;
- `pmg-gamg`: the same p-multigrid with its linear level by smoothed
  aggregation instead (`-growth_mg_coarse_pc_type gamg`, the option the
  solver's docstring names for a linear level too large to factorise);
- `kernel-gamg`: the singular system with its kernel attached, under GAMG
  (`rigid_modes = "kernel"`);
- `pmg-cholesky-<ordering>`: the default under each of MUMPS's fill-reducing
  orderings (`-growth_mg_coarse_redundant_mat_mumps_icntl_7`), since the
  factorisation is what grows faster than the mesh.

The strain is smooth and non-uniform (a uniform one grows no stress and the
solve would be trivial): eps_g = 0.05 |x - c|^2 / R^2 about the rudiments'
centroid c, R their largest distance from it. What is timed is the assembly
(the problem's set-up: matrix, right-hand side, modes, KSP) and the solve (the
preconditioner's set-up and CG), and the solutions are compared to the
default's by their largest nodal difference over their largest value. The
numbers go to benchmarks/results/growth-solver-<config>[-<tag>]-<ranks>ranks.json
and .md. Run it alone on the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time

import dolfinx
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from growth.eigenstrain import OPTIONS_PREFIX, GrowthProblem  # noqa: E402
from models.tags import RUDIMENTS  # noqa: E402
from runs import checkpoint  # noqa: E402
from runs.config import load  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.zones import initial_mesh, rudiments_only  # noqa: E402

# name -> (rigid_modes, the user's options under the growth prefix)
_ORDERING = "mg_coarse_redundant_mat_mumps_icntl_7"
VARIANTS = {
    "pmg-cholesky": ("pinned", {}),
    "pmg-gamg": ("pinned", {"mg_coarse_pc_type": "gamg"}),
    "kernel-gamg": ("kernel", {}),
    # MUMPS's fill-reducing orderings of the factorised linear level (ICNTL(7)); the
    # default, 7, lets MUMPS choose.
    "pmg-cholesky-amd": ("pinned", {_ORDERING: 0}),
    "pmg-cholesky-amf": ("pinned", {_ORDERING: 2}),
    "pmg-cholesky-scotch": ("pinned", {_ORDERING: 3}),
    "pmg-cholesky-pord": ("pinned", {_ORDERING: 4}),
    "pmg-cholesky-metis": ("pinned", {_ORDERING: 5}),
    "pmg-cholesky-qamd": ("pinned", {_ORDERING: 6}),
}


def smooth_strain(jm) -> dolfinx.fem.Function:
    """eps_g = 0.05 |x - c|^2 / R^2 on P1 (module docstring)."""
    mesh = jm.mesh
    comm, gdim = mesh.comm, mesh.geometry.dim
    Q = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    x = Q.tabulate_dof_coordinates()[:, :gdim]
    owned = x[: Q.dofmap.index_map.size_local]
    c = comm.allreduce(owned.sum(axis=0), op=MPI.SUM) / comm.allreduce(len(owned), op=MPI.SUM)
    r2 = ((x - c) ** 2).sum(axis=1)
    R2 = comm.allreduce(float(r2.max(initial=0.0)), op=MPI.MAX)
    eps_g = dolfinx.fem.Function(Q)
    eps_g.x.array[:] = 0.05 * r2 / R2
    return eps_g


def measure(jm, eps_g, params, variant: str) -> tuple[dict, np.ndarray]:
    """One growth solve under `variant`: its times, iterations and owned solution."""
    rigid_modes, users = VARIANTS[variant]
    options = PETSc.Options()
    for key, value in users.items():
        options[OPTIONS_PREFIX + key] = value
    comm = jm.mesh.comm
    try:
        comm.barrier()
        started = time.perf_counter()
        problem = GrowthProblem(
            jm.mesh,
            jm.cell_tags,
            eps_g,
            bodies=RUDIMENTS,
            params=dataclasses.replace(params, rigid_modes=rigid_modes),
        )
        comm.barrier()
        assembled = time.perf_counter()
        pc_before = PETSc.Log.Event("PCSetUp").getPerfInfo()["time"]
        u = problem.solve()
        comm.barrier()
        solved = time.perf_counter()
        pc_setup = PETSc.Log.Event("PCSetUp").getPerfInfo()["time"] - pc_before
        iterations = problem.ksp.getIterationNumber()
        n = problem.V.dofmap.index_map.size_local * problem.V.dofmap.bs
        dofs = comm.allreduce(n, op=MPI.SUM)
        values = u.x.array[:n].copy()
        problem.destroy()
    finally:
        for key in users:
            options.delValue(OPTIONS_PREFIX + key)
    return {
        "variant": variant,
        "dofs": dofs,
        "assembly_s": assembled - started,
        "solve_s": solved - assembled,
        "pc_setup_s": pc_setup,
        "iterations": iterations,
    }, values


def markdown(result: dict) -> str:
    lines = [
        f"Growth solve of {result['config']} on {result['mesh']} ({result['cells']} cells, "
        f"{result['rows'][0]['dofs']} dofs), {result['ranks']} ranks, rtol {result['rtol']:g} "
        f"(benchmarks/growth_solver.py, code {result['code']}; rank 0's times).",
        "",
        "| variant | set-up (assembly, modes, KSP) s | solve s | of which PCSetUp s "
        "| CG iterations | max difference from pmg-cholesky / max |u| |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['variant']} | {r['assembly_s']:.2f} | {r['solve_s']:.2f} | "
            f"{r['pc_setup_s']:.2f} | {r['iterations']} | {r['difference']:.1e} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("config", help="a run's name in runs/ or its config.toml")
    parser.add_argument("--mesh", type=pathlib.Path, default=None, help="a run's checkpoint")
    parser.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--tag", default="", help="in the results' file names")
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    PETSc.Log.begin()
    config = load(args.config)
    if args.mesh is None:
        jm = initial_mesh(config, comm)
    else:
        jm = checkpoint.load(rudiments_only(config.joint), args.mesh, comm)
    eps_g = smooth_strain(jm)
    params = config.solver.growth
    rows, reference = [], None
    for variant in args.variants:
        row, values = measure(jm, eps_g, params, variant)
        if reference is None:
            reference = values
        largest = comm.allreduce(float(np.abs(reference).max(initial=0.0)), op=MPI.MAX)
        row["difference"] = (
            comm.allreduce(float(np.abs(values - reference).max(initial=0.0)), op=MPI.MAX) / largest
        )
        rows.append(row)
        if comm.rank == 0:
            print(row, flush=True)
    tdim = jm.mesh.topology.dim
    result = {
        "config": args.config,
        "mesh": "first mesh" if args.mesh is None else str(args.mesh),
        "cells": comm.allreduce(jm.mesh.topology.index_map(tdim).size_local, op=MPI.SUM),
        "ranks": comm.size,
        "rtol": params.rtol,
        "code": code_version(),
        "rows": rows,
    }
    if comm.rank == 0:
        tag = f"-{args.tag}" if args.tag else ""
        name = pathlib.Path(args.config).stem if args.config.endswith(".toml") else args.config
        if name == "config":
            name = pathlib.Path(args.config).parent.name
        # Named in full, not by with_suffix: a tag may hold a dot ("h0.03125").
        stem = HERE / "results" / f"growth-solver-{name}{tag}-{comm.size}ranks"
        pathlib.Path(f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
        pathlib.Path(f"{stem}.md").write_text(markdown(result))
        print(markdown(result), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
