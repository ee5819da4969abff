"""Contact at the paper's load poses: the hinge at 45, 90 and 120 degrees and
the ball and socket at (0, 0), (+-40, 0), (0, +-40).

    env/run mpirun -n 2 python3 -m solvers.poses [--mesh-size-mm 0.0625] \
        [--output benchmarks/results/poses.md]

Each pose: mesh the joint without the capsule (its modulus is 1/4000 of the
cartilage's; it does not carry the joint force), bring the distal rudiment
along its axis to first touch, press it 10 um further, solve. Prints and
writes a markdown table.
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np
from mpi4py import MPI

import models
from models.layout import load_direction
from models.tags import PROXIMAL_CONTACT, RUDIMENTS, Body, Surface
from solvers.contact import ContactSolver
from solvers.elasticity import CARTILAGE
from solvers.loading import LoadCase, bring_into_contact
from solvers.stress import extremes

POSES = [
    ("hinge", 45.0, 0.0),
    ("hinge", 90.0, 0.0),
    ("hinge", 120.0, 0.0),
    ("ball_and_socket", 0.0, 0.0),
    ("ball_and_socket", 40.0, 0.0),
    ("ball_and_socket", -40.0, 0.0),
    ("ball_and_socket", 0.0, 40.0),
    ("ball_and_socket", 0.0, -40.0),
]


def joint_of(
    kind: str, sagittal_deg: float, frontal_deg: float, mesh_size_mm: float, dim: int = 3
) -> models.Joint:
    """The joint of one pose, without the capsule."""
    return models.Joint(
        kind=kind,
        dim=dim,
        sagittal_deg=sagittal_deg,
        frontal_deg=frontal_deg,
        capsule=None,
        mesh=models.MeshSize(size_mm=mesh_size_mm),
    )


def solve_pose(joint: models.Joint, comm: MPI.Comm, indentation_mm: float = 0.010) -> dict:
    """Mesh, bring to first touch, press `indentation_mm` further and solve: one table row."""
    t0 = time.perf_counter()
    jm = models.create_mesh(joint, comm)
    t_mesh = time.perf_counter() - t0
    load = LoadCase(tuple(load_direction(joint)), indentation_mm)
    bring_into_contact(
        jm.mesh,
        jm.cell_tags,
        jm.facet_tags,
        Body.DISTAL,
        Surface.DISTAL_ARTICULAR,
        PROXIMAL_CONTACT,
        load.unit,
    )
    t1 = time.perf_counter()
    solver = ContactSolver(
        jm.mesh,
        jm.cell_tags,
        jm.facet_tags,
        {b: CARTILAGE for b in RUDIMENTS},
        [(Surface.DISTAL_ARTICULAR, PROXIMAL_CONTACT)],
        Surface.PROXIMAL_FIXED,
        Surface.DISTAL_LOADED,
    )
    label = f"{joint.kind} sagittal {joint.sagittal_deg:+g} frontal {joint.frontal_deg:+g}"
    result = solver.solve_past_touch(load.unit, load.indentation_mm, label=label)
    lo, _ = extremes(result.sigma_h)
    row = {
        "pose": label,
        "dofs": result.dofs,
        "force_mN": 1e3 * float(np.linalg.norm(result.contact_force)),
        "reaction_mN": 1e3 * float(np.linalg.norm(result.reaction)),
        "peak_compressive_sigma_h_kPa": 1e3 * lo,
        "peak_pressure_kPa": 1e3 * result.peak_pressure_mpa,
        "contact_area_mm2": result.contact_area_mm2,
        "active_set_iterations": result.active_set_iterations,
        "krylov_iterations": int(sum(result.krylov_iterations)),
        "mesh_s": t_mesh,
        "solve_s": time.perf_counter() - t1,
    }
    solver.destroy()
    return row


def markdown(rows: list[dict], comm_size: int, mesh_size_mm: float) -> str:
    header = (
        "pose",
        "dofs",
        "force (mN)",
        "reaction (mN)",
        "peak compressive sigma_h (kPa)",
        "peak pressure (kPa)",
        "contact area (mm^2)",
        "active-set it.",
        "Krylov it. (total)",
        "set-up + solve (s)",
    )
    lines = [
        "Contact at the load poses: 10 um past first touch, no capsule, "
        f"mesh size {mesh_size_mm} mm, "
        f"P2, {comm_size} MPI rank(s).",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for r in rows:
        lines.append(
            f"| {r['pose']} | {r['dofs']} | {r['force_mN']:.4f} | {r['reaction_mN']:.4f} | "
            f"{r['peak_compressive_sigma_h_kPa']:.2f} | {r['peak_pressure_kPa']:.2f} | "
            f"{r['contact_area_mm2']:.4f} | {r['active_set_iterations']} | "
            f"{r['krylov_iterations']} | "
            f"{r['solve_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mesh-size-mm", type=float, default=models.MeshSize().size_mm)
    parser.add_argument(
        "--output", type=pathlib.Path, default=pathlib.Path("benchmarks/results/poses.md")
    )
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    rows = []
    for kind, sagittal, frontal in POSES:
        rows.append(solve_pose(joint_of(kind, sagittal, frontal, args.mesh_size_mm), comm))
        if comm.rank == 0:
            print(
                " ".join(
                    f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in rows[-1].items()
                ),
                flush=True,
            )
    if comm.rank == 0:
        table = markdown(rows, comm.size, args.mesh_size_mm)
        print(table)
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(table)


if __name__ == "__main__":
    main()
