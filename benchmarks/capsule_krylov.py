"""Krylov iterations with a body 3800 times softer than the rudiments (the capsule's contrast).

    env/run python3 benchmarks/capsule_krylov.py [--levels 2]
    # writes benchmarks/results/capsule-krylov.json and .md

Two problems of tests/test_contact_layer.py and tests/test_contact_three_body.py:
  - layer: a layer confined between two blocks (2D plane strain and 3D), the
    layer's modulus that of the blocks ("stiff": no contrast) or the capsule's
    ("soft"), on the same meshes;
  - pads (2D): a boss pressed on a block, without the pads beside it (two bodies)
    and with them at the capsule's modulus (three bodies, the same meshes).
Each at mesh levels 1 and 2 (level 2 halves every element size), with the
project's linear solver (CG + p-multigrid in 2D, GAMG in 3D), and with its
Chebyshev eigenvalue estimate as it was before (10 GMRES iterations, PETSc's
default). For the soft layer, also with the penalty scaled by the blocks'
modulus instead of the harmonic mean (pairing.pair). The soft layer's force is
compared with the closed form of tests/test_contact_layer.py (series springs,
the blocks in uniaxial stress: with a stiff layer their clamped ends matter and
it does not apply). Reported: the Krylov iterations of each
active-set iteration, the active-set iterations, dofs, and the time of the solve.
"""

import argparse
import json
import pathlib
import sys
import time
from functools import partial

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from models.parameters import CAPSULE_TISSUE, CARTILAGE, Material  # noqa: E402
from models.tags import Body, Surface  # noqa: E402
from solvers.contact import ContactParameters, ContactSolver  # noqa: E402
from solvers.linear import KrylovError, LinearSolverParameters  # noqa: E402
from tests import test_contact_layer as layer  # noqa: E402
from tests import test_contact_three_body as pads  # noqa: E402

RESULTS = pathlib.Path(__file__).resolve().parent / "results"
CONTRAST = CARTILAGE.E_MPa / CAPSULE_TISSUE.E_MPa
SOFT = CAPSULE_TISSUE
STIFF = Material(CARTILAGE.E_MPa, CAPSULE_TISSUE.nu)  # the layer without the contrast
PRECONDITIONERS = {
    "project": {},
    "gmres estimate (before)": {
        "mg_levels_esteig_ksp_type": "gmres",
        "mg_levels_esteig_ksp_max_it": 10,
    },
}


def _solve(solver, displacement, label):
    t0 = time.perf_counter()
    try:
        result = solver.solve(displacement, label=label)
    except KrylovError as error:
        return {"failed": str(error).split(": ", 1)[1]}
    finally:
        elapsed = time.perf_counter() - t0
    return {
        "dofs": result.dofs,
        "krylov_iterations": result.krylov_iterations,
        "active_set_iterations": result.active_set_iterations,
        "solve_s": elapsed,
        "load_force_N": float(-result.load_force[-1]),
    }


def layer_case(
    comm, dim, level, material, options, penalty_factor=ContactParameters().penalty_factor
):
    sizes = tuple(h / level for h in layer.SIZES_MM[dim])
    mesh, cells, facets = layer.stacked_layer(comm, dim, sizes_mm=sizes)
    solver = layer.layer_solver(
        mesh,
        cells,
        facets,
        layer_material=material,
        parameters=ContactParameters(penalty_factor=penalty_factor),
        linear_parameters=LinearSolverParameters(extra_options=options),
    )
    row = _solve(solver, layer.INDENTATION_MM * layer.down(dim), f"layer {dim}D")
    solver.destroy()
    if "failed" not in row and material == SOFT:  # the closed form neglects the blocks' clamps
        M = material.lmbda_MPa + 2 * material.mu_MPa
        E = CARTILAGE.E_MPa / (1 - CARTILAGE.nu**2 if dim == 2 else 1)
        series = layer.INDENTATION_MM / (layer.LAYER_MM / M + 2 * layer.BLOCK_MM / E)
        area = (2 * layer.HALF_WIDTH_MM) ** (dim - 1)
        row["force_error_vs_closed_form"] = row["load_force_N"] / (series * area) - 1
    return row


def pads_case(comm, level, with_pads, options):
    sizes = tuple(h / level for h in (0.08, 0.05, 0.1))
    mesh, cells, facets = pads.boss_and_pads(comm, sizes_mm=sizes)
    materials = {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE}
    pairs, fixed = [pads.BOSS_PAIR], (Surface.PROXIMAL_FIXED,)
    if with_pads:
        materials[Body.CAPSULE] = CAPSULE_TISSUE
        pairs, fixed = pairs + pads.PAD_PAIRS, fixed + (Surface.CAPSULE_OUTER,)
    solver = ContactSolver(
        mesh,
        cells,
        facets,
        materials,
        pairs,
        fixed,
        Surface.DISTAL_LOADED,
        linear_parameters=LinearSolverParameters(extra_options=options),
    )
    row = _solve(solver, np.array([0.0, -pads.INDENTATION_MM]), "pads")
    solver.destroy()
    return row


def cases(levels):
    """(name, level, run(comm)) of every case."""
    factor = ContactParameters().penalty_factor
    for level in range(1, levels + 1):
        for dim in (2, 3):
            for pc, options in PRECONDITIONERS.items():
                for body, material in (("stiff", STIFF), ("soft", SOFT)):
                    yield (
                        f"layer {dim}D, {body} layer, {pc}",
                        level,
                        partial(
                            layer_case, dim=dim, level=level, material=material, options=options
                        ),
                    )
            yield (
                f"layer {dim}D, soft layer, project, penalty of the blocks' modulus",
                level,
                partial(
                    layer_case,
                    dim=dim,
                    level=level,
                    material=SOFT,
                    options={},
                    penalty_factor=factor * CONTRAST / 2,
                ),
            )
        for pc, options in PRECONDITIONERS.items():
            for with_pads in (False, True):
                name = "with soft pads" if with_pads else "two bodies"
                yield (
                    f"pads 2D, {name}, {pc}",
                    level,
                    partial(pads_case, level=level, with_pads=with_pads, options=options),
                )


def markdown(rows, ranks):
    lines = [
        f"Krylov iterations with a soft body ({CONTRAST:.0f} times softer), {ranks} rank(s); "
        "`benchmarks/capsule_krylov.py`.",
        "",
        "| case | level | dofs | Krylov it. per active-set it. | active-set it. | solve (s) "
        "| force error vs closed form |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['case']} | {r['level']} | - | failed: {r['failed']} | - | - | - |")
            continue
        error = r.get("force_error_vs_closed_form")
        lines.append(
            f"| {r['case']} | {r['level']} | {r['dofs']} "
            f"| {', '.join(map(str, r['krylov_iterations']))} | {r['active_set_iterations']} "
            f"| {r['solve_s']:.2f} | " + (f"{error:+.1e}" if error is not None else "-") + " |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--levels", type=int, choices=(1, 2, 3), default=2)
    levels = parser.parse_args(argv).levels
    comm = MPI.COMM_WORLD
    rows = []
    for name, level, run in cases(levels):
        row = {"case": name, "level": level, **run(comm)}
        rows.append(row)
        if comm.rank == 0:
            print(row, flush=True)
    if comm.rank == 0:
        RESULTS.mkdir(exist_ok=True)
        out = {"ranks": comm.size, "contrast": CONTRAST, "rows": rows}
        (RESULTS / "capsule-krylov.json").write_text(json.dumps(out, indent=1))
        (RESULTS / "capsule-krylov.md").write_text(markdown(rows, comm.size))
        print(markdown(rows, comm.size))


if __name__ == "__main__":
    main()
