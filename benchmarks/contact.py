"""Contact solver benchmark: sphere on plane (Hertz, nu = 0.49), 0.5 % indentation, in 3D or 2D.

    env/run python3 benchmarks/contact.py [--dim 2]  # writes benchmarks/results/contact_3d_np1.json
    env/run mpirun -n 2 python3 benchmarks/contact.py [--dim 2]
    # writes contact_3d_np2.json, and summary.md

The 2D case (a cylinder on a block, plane strain) is there for the time to
accuracy: there a uniform mesh fine enough to come within 1 % of the finest
graded level fits in memory; in 3D it does not.

Per mesh level, in one process:
  - contact: the project's solve (mesh graded towards the contact; CG with two-level
    p-multigrid in 2D, with tuned GAMG in 3D: linear method "auto");
  - elastic: one linear solve of the same system with the final active set frozen,
    from zero with a fresh preconditioner, i.e. a plain elastic solve of that mesh;
  - naive: the contact solve on a uniform mesh with P2, CG and default GAMG
    (rigid-body near-nullspace only), aggregating the operator with the contact
    coupling (ContactParameters.aggregate_bodies_apart off).
Accuracy is judged against the finest graded level, sigma_h near the contact
(within 0.3 mm; the clamped corners are singular). Time to accuracy is the
total time (set-up and solve, not meshing) of the first level of each kind
whose force and peak sigma_h are both within 1 % of that reference.
"""

import argparse
import json
import pathlib
import sys
import time

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from models.tags import Body, Surface  # noqa: E402
from solvers import loading  # noqa: E402
from solvers.contact import ContactParameters, ContactSolver  # noqa: E402
from solvers.elasticity import CARTILAGE  # noqa: E402
from solvers.linear import LinearSolverParameters  # noqa: E402
from tests import hertz_geometries  # noqa: E402

RESULTS = pathlib.Path(__file__).resolve().parent / "results"
INDENTATION_MM = 0.005
ACCURACY = 0.01
LEVELS = {  # h at the contact (mm): graded meshes (h_far 0.25 mm beyond the zone), uniform meshes
    3: {"graded": (0.02, 0.014, 0.01), "uniform": (0.2, 0.15, 0.12, 0.1, 0.08, 0.06)},
    2: {"graded": (0.004, 0.002, 0.001), "uniform": (0.04, 0.02, 0.01, 0.007, 0.005)},
}


def down(dim):
    return -np.eye(dim)[dim - 1]


def run(comm, dim, mesh_kwargs, linear, parameters=ContactParameters()):
    t0 = time.perf_counter()
    mesh, cells, facets = hertz_geometries.sphere_on_plane(comm, dim=dim, **mesh_kwargs)
    loading.bring_into_contact(
        mesh,
        cells,
        facets,
        Body.DISTAL,
        Surface.DISTAL_ARTICULAR,
        Surface.PROXIMAL_ARTICULAR,
        down(dim),
    )
    t_mesh = time.perf_counter() - t0
    comm.Barrier()
    t0 = time.perf_counter()
    solver = ContactSolver(
        mesh,
        cells,
        facets,
        {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE},
        [(Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)],
        Surface.PROXIMAL_FIXED,
        Surface.DISTAL_LOADED,
        parameters=parameters,
        linear_parameters=linear,
    )
    t_setup = time.perf_counter() - t0
    result = solver.solve(INDENTATION_MM * down(dim), label=str(mesh_kwargs))
    t_total = time.perf_counter() - t0
    peak = _peak_near_contact(result.sigma_h, radius_mm=0.3)
    contact = {
        "dofs": result.dofs,
        "mesh_s": t_mesh,
        "setup_s": t_setup,
        "assembly_s": result.timings["elastic_assembly_s"] + result.timings["assembly_s"],
        "solve_s": result.timings["solve_s"],
        "total_s": t_total,
        "krylov_iterations": result.krylov_iterations,
        "active_set_iterations": result.active_set_iterations,
        "force_N": float(result.contact_force[dim - 1]),
        "peak_abs_sigma_h_MPa": peak,
    }
    comm.Barrier()
    t0 = time.perf_counter()
    its, t_assemble, t_solve = solver.solve_fixed_set(
        INDENTATION_MM * down(dim), result.active, result.multiplier
    )
    elastic = {
        "assembly_s": result.timings["elastic_assembly_s"] + t_assemble,
        "solve_s": t_solve,
        "total_s": result.timings["elastic_assembly_s"] + time.perf_counter() - t0,
        "krylov_iterations": its,
    }
    return contact, elastic


def _peak_near_contact(sigma_h, radius_mm):
    """max |sigma_h| within radius_mm of the contact point: the clamped corners are
    singular and would never converge."""
    W = sigma_h.function_space
    n = W.dofmap.index_map.size_local
    near = np.linalg.norm(W.tabulate_dof_coordinates()[:n], axis=1) < radius_mm
    return W.mesh.comm.allreduce(
        float(np.abs(sigma_h.x.array[:n][near]).max(initial=0.0)), op=MPI.MAX
    )


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dim", type=int, choices=(2, 3), default=3)
    dim = parser.parse_args(argv).dim
    comm = MPI.COMM_WORLD
    project = LinearSolverParameters(method="auto", options_prefix="project_")
    naive = LinearSolverParameters(method="naive_gamg", options_prefix="naive_")
    levels = []
    for h in LEVELS[dim]["graded"]:
        kwargs = dict(h_contact_mm=h, h_far_mm=0.25, zone_mm=0.1)
        contact, elastic = run(comm, dim, kwargs, project)
        levels.append({"mesh": kwargs, "contact": contact, "elastic": elastic})
        if comm.rank == 0:
            print("graded", kwargs, contact, elastic, flush=True)
    reference = levels[-1]["contact"]
    baseline = []
    for h in LEVELS[dim]["uniform"]:
        kwargs = dict(h_contact_mm=h, h_far_mm=h, zone_mm=0.1)
        contact, _ = run(comm, dim, kwargs, naive, ContactParameters(aggregate_bodies_apart=False))
        baseline.append({"mesh": kwargs, "contact": contact})
        if comm.rank == 0:
            print("naive uniform", kwargs, contact, flush=True)
        if _accurate(contact, reference):
            break  # finer uniform meshes only cost more
    if comm.rank == 0:
        RESULTS.mkdir(exist_ok=True)
        out = {
            "ranks": comm.size,
            "dim": dim,
            "problem": __doc__.splitlines()[0],
            "levels": levels,
            "naive_uniform": baseline,
            "time_to_accuracy": time_to_accuracy(levels, baseline),
        }
        (RESULTS / f"contact_{dim}d_np{comm.size}.json").write_text(json.dumps(out, indent=1))
        summary = RESULTS / "summary.md"
        files = sorted(RESULTS.glob("contact_*d_np*.json"))
        summary.write_text(summarize([json.loads(f.read_text()) for f in files]))
        print(summary.read_text())


def _errors(contact, reference):
    return (
        contact["force_N"] / reference["force_N"] - 1,
        contact["peak_abs_sigma_h_MPa"] / reference["peak_abs_sigma_h_MPa"] - 1,
    )


def _accurate(contact, reference):
    return all(abs(e) <= ACCURACY for e in _errors(contact, reference))


def time_to_accuracy(levels, baseline):
    """Total time of the first graded and the first naive uniform level within ACCURACY of
    the finest graded level; None where no level of that kind got there."""
    reference = levels[-1]["contact"]

    def first(rows):
        hits = [lv["contact"] for lv in rows if _accurate(lv["contact"], reference)]
        return {"dofs": hits[0]["dofs"], "total_s": hits[0]["total_s"]} if hits else None

    project, naive = first(levels), first(baseline)
    largest = max(baseline, key=lambda lv: lv["contact"]["dofs"])["contact"]
    return {
        "accuracy": ACCURACY,
        "project": project,
        "naive": naive,
        "speedup": naive["total_s"] / project["total_s"] if naive else None,
        # Without a naive level that got there, its time is at least that of the largest tried.
        "speedup_at_least": (naive or largest)["total_s"] / project["total_s"],
        "naive_largest_dofs": largest["dofs"],
    }


def summarize(runs):
    lines = [
        "| dim | ranks | mesh | h_contact (mm) | dofs | contact assembly (s) | contact solve (s) "
        "| total (s) | Krylov it. per solve | active-set it. | elastic solve (s) "
        "| elastic Krylov it. | force error vs finest | peak sigma_h error |",
        "|" + "---|" * 14,
    ]
    for r in runs:
        ref = r["levels"][-1]["contact"]
        rows = [("graded", lv) for lv in r["levels"]] + [
            ("uniform, naive GAMG", lv) for lv in r["naive_uniform"]
        ]
        for kind, lv in rows:
            c, e = lv["contact"], lv.get("elastic")
            force, peak = _errors(c, ref)
            lines.append(
                f"| {r['dim']} | {r['ranks']} | {kind} | {lv['mesh']['h_contact_mm']} "
                f"| {c['dofs']} | "
                f"{c['assembly_s']:.2f} | {c['solve_s']:.2f} | {c['total_s']:.2f} | "
                f"{', '.join(map(str, c['krylov_iterations']))} "
                f"| {c['active_set_iterations']} | "
                + (f"{e['solve_s']:.2f} | {e['krylov_iterations']} | " if e else "- | - | ")
                + f"{force:+.2%} | {peak:+.2%} |"
            )
    lines += [
        "",
        f"Time to accuracy (force and peak sigma_h within {ACCURACY:.0%} of the finest graded "
        "level):",
        "",
        "| dim | ranks | project (dofs, s) | naive uniform (dofs, s) | speed-up |",
        "|---|---|---|---|---|",
    ]
    for r in runs:
        t = r["time_to_accuracy"]
        project = f"{t['project']['dofs']}, {t['project']['total_s']:.2f}"
        naive = (
            f"{t['naive']['dofs']}, {t['naive']['total_s']:.2f}"
            if t["naive"]
            else f"not reached up to {t['naive_largest_dofs']} dofs"
        )
        speedup = f"{t['speedup']:.1f}x" if t["speedup"] else f">= {t['speedup_at_least']:.1f}x"
        lines.append(f"| {r['dim']} | {r['ranks']} | {project} | {naive} | {speedup} |")
    return "\n".join(lines + [""] + targets(runs)) + "\n"


def targets(runs):
    """The issue's targets, measured: per run the Krylov growth of the plain elastic solve
    (the contact solve's first iterations are loose, so its counts mix tolerances) and the
    cost of the contact solve over the elastic one per level; per dim the 2-rank speed-up
    of the finest level's contact solve."""
    lines = [
        "| dim | ranks | elastic Krylov it., coarsest to finest (target <= 1.5x) "
        "| contact / elastic solve time per level (target <= 3x) |",
        "|---|---|---|---|",
    ]
    for r in runs:
        its = [lv["elastic"]["krylov_iterations"] for lv in r["levels"]]
        ratios = [lv["contact"]["total_s"] / lv["elastic"]["total_s"] for lv in r["levels"]]
        lines.append(
            f"| {r['dim']} | {r['ranks']} | {' -> '.join(map(str, its))}: {its[-1] / its[0]:.2f}x "
            f"| {', '.join(f'{x:.2f}x' for x in ratios)} |"
        )
    lines += ["", "| dim | finest level, 1 rank / 2 ranks (target >= 1.5x) |", "|---|---|"]
    for dim in sorted({r["dim"] for r in runs}):
        by_ranks = {
            r["ranks"]: r["levels"][-1]["contact"]["total_s"] for r in runs if r["dim"] == dim
        }
        if 1 in by_ranks and 2 in by_ranks:
            lines.append(
                f"| {dim} | {by_ranks[1]:.2f} s / {by_ranks[2]:.2f} s "
                f"= {by_ranks[1] / by_ranks[2]:.2f}x |"
            )
    return lines


if __name__ == "__main__":
    main()
