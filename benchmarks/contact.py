"""Contact solver benchmark: sphere on plane (Hertz, 3D, nu = 0.49), 0.5 % indentation.

    env/run python3 benchmarks/contact.py            # writes benchmarks/results/contact_np1.json
    env/run mpirun -n 2 python3 benchmarks/contact.py  # contact_np2.json, and summary.md from both

Per mesh level, in one process:
  - contact: the project's solve (mesh graded towards the contact, CG + tuned GAMG);
  - elastic: one linear solve of the same system with the final active set frozen,
    from zero with a fresh preconditioner, i.e. a plain elastic solve of that mesh;
  - naive: the contact solve on a uniform mesh with P2, CG and default GAMG
    (rigid-body near-nullspace only).
Accuracy is judged against the finest graded level, sigma_h near the contact
(within 0.3 mm; the clamped corners are singular).
"""

import json
import pathlib
import sys
import time

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from models.tags import Body, Surface  # noqa: E402
from solvers import loading  # noqa: E402
from solvers.contact import ContactSolver  # noqa: E402
from solvers.elasticity import CARTILAGE  # noqa: E402
from solvers.linear import LinearSolverParameters  # noqa: E402
from tests import hertz_geometries  # noqa: E402

RESULTS = pathlib.Path(__file__).resolve().parent / "results"
INDENTATION_MM = 0.005
DOWN = np.array([0.0, 0.0, -1.0])
GRADED = [dict(h_contact_mm=h, h_far_mm=0.25, zone_mm=0.1) for h in (0.02, 0.014, 0.01)]
UNIFORM = [dict(h_contact_mm=h, h_far_mm=h, zone_mm=0.1) for h in (0.2, 0.15, 0.12)]


def run(comm, mesh_kwargs, linear):
    t0 = time.perf_counter()
    mesh, cells, facets = hertz_geometries.sphere_on_plane(comm, dim=3, **mesh_kwargs)
    loading.bring_into_contact(mesh, cells, facets, Body.DISTAL, Surface.DISTAL_ARTICULAR,
                               Surface.PROXIMAL_ARTICULAR, DOWN)
    t_mesh = time.perf_counter() - t0
    comm.Barrier()
    t0 = time.perf_counter()
    solver = ContactSolver(mesh, cells, facets, {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE},
                           [(Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)],
                           Surface.PROXIMAL_FIXED, Surface.DISTAL_LOADED, linear_parameters=linear)
    t_setup = time.perf_counter() - t0
    result = solver.solve(INDENTATION_MM * DOWN, label=str(mesh_kwargs))
    t_total = time.perf_counter() - t0
    peak = _peak_near_contact(result.sigma_h, radius_mm=0.3)
    contact = {
        "dofs": result.dofs, "mesh_s": t_mesh, "setup_s": t_setup,
        "assembly_s": result.timings["elastic_assembly_s"] + result.timings["assembly_s"],
        "solve_s": result.timings["solve_s"], "total_s": t_total,
        "krylov_iterations": result.krylov_iterations, "active_set_iterations": result.active_set_iterations,
        "force_N": float(result.contact_force[2]), "peak_abs_sigma_h_MPa": peak,
    }
    comm.Barrier()
    t0 = time.perf_counter()
    its, t_assemble, t_solve = solver.solve_fixed_set(INDENTATION_MM * DOWN, result.active, result.multiplier)
    elastic = {"assembly_s": result.timings["elastic_assembly_s"] + t_assemble, "solve_s": t_solve,
               "total_s": result.timings["elastic_assembly_s"] + time.perf_counter() - t0,
               "krylov_iterations": its}
    return contact, elastic


def _peak_near_contact(sigma_h, radius_mm):
    """max |sigma_h| within radius_mm of the contact point: the clamped corners are
    singular and would never converge."""
    W = sigma_h.function_space
    n = W.dofmap.index_map.size_local
    near = np.linalg.norm(W.tabulate_dof_coordinates()[:n], axis=1) < radius_mm
    return W.mesh.comm.allreduce(float(np.abs(sigma_h.x.array[:n][near]).max(initial=0.0)), op=MPI.MAX)


def main():
    comm = MPI.COMM_WORLD
    project = LinearSolverParameters(method="gamg", options_prefix="project_")
    naive = LinearSolverParameters(method="naive_gamg", options_prefix="naive_")
    levels = []
    for kwargs in GRADED:
        contact, elastic = run(comm, kwargs, project)
        levels.append({"mesh": kwargs, "contact": contact, "elastic": elastic})
        if comm.rank == 0:
            print("graded", kwargs, contact, elastic, flush=True)
    baseline = []
    for kwargs in UNIFORM:
        contact, _ = run(comm, kwargs, naive)
        baseline.append({"mesh": kwargs, "contact": contact})
        if comm.rank == 0:
            print("naive uniform", kwargs, contact, flush=True)
    if comm.rank == 0:
        RESULTS.mkdir(exist_ok=True)
        out = {"ranks": comm.size, "problem": __doc__.splitlines()[0], "levels": levels, "naive_uniform": baseline}
        (RESULTS / f"contact_np{comm.size}.json").write_text(json.dumps(out, indent=1))
        summary = RESULTS / "summary.md"
        files = sorted(RESULTS.glob("contact_np*.json"))
        summary.write_text(summarize([json.loads(f.read_text()) for f in files]))
        print(summary.read_text())


def summarize(runs):
    lines = ["| ranks | mesh | h_contact (mm) | dofs | contact assembly (s) | contact solve (s) | Krylov it. per solve "
             "| active-set it. | elastic solve (s) | elastic Krylov it. | force error vs finest | peak sigma_h error |",
             "|" + "---|" * 12]
    for r in runs:
        ref = r["levels"][-1]["contact"]
        rows = [("graded", lv) for lv in r["levels"]] + [("uniform, naive GAMG", lv) for lv in r["naive_uniform"]]
        for kind, lv in rows:
            c, e = lv["contact"], lv.get("elastic")
            lines.append(
                f"| {r['ranks']} | {kind} | {lv['mesh']['h_contact_mm']} | {c['dofs']} | {c['assembly_s']:.2f} | "
                f"{c['solve_s']:.2f} | {', '.join(map(str, c['krylov_iterations']))} | {c['active_set_iterations']} | "
                + (f"{e['solve_s']:.2f} | {e['krylov_iterations']} | " if e else "- | - | ")
                + f"{c['force_N'] / ref['force_N'] - 1:+.2%} | "
                f"{c['peak_abs_sigma_h_MPa'] / ref['peak_abs_sigma_h_MPa'] - 1:+.2%} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
