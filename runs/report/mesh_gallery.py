"""Build every joint configuration of the paper, mesh it over all MPI ranks,
and write the mesh with its tags (XDMF) and a picture of it (PNG).

    env/run mpirun -n 2 python3 -m runs.report.mesh_gallery [--out out/meshes] [--level default]
"""

from __future__ import annotations

import argparse
import pathlib
import time

import dolfinx
import numpy as np
from mpi4py import MPI

import models
from models import Body, Surface
from models.parallel import owned_tags
from runs.report.pictures import gather_grid, render_bodies

CONFIGURATIONS = {
    "hinge-3d": lambda mesh: models.hinge(dim=3, mesh=mesh),
    "hinge-2d": lambda mesh: models.hinge(dim=2, mesh=mesh),
    "ball_and_socket-3d": lambda mesh: models.ball_and_socket(dim=3, mesh=mesh),
    "ball_and_socket-2d": lambda mesh: models.ball_and_socket(dim=2, mesh=mesh),
    "paralysis-3d": lambda mesh: models.paralysis(dim=3, mesh=mesh),
    "paralysis-2d": lambda mesh: models.paralysis(dim=2, mesh=mesh),
    "paralysis-2d-minus60": lambda mesh: models.paralysis(dim=2, angle_deg=-60.0, mesh=mesh),
}


def write_mesh(jm: models.JointMesh, path: pathlib.Path) -> None:
    mesh = jm.mesh
    mesh.topology.create_connectivity(mesh.topology.dim - 1, mesh.topology.dim)
    with dolfinx.io.XDMFFile(mesh.comm, str(path), "w") as xdmf:
        xdmf.write_mesh(mesh)
        xdmf.write_meshtags(jm.cell_tags, mesh.geometry)
        xdmf.write_meshtags(jm.facet_tags, mesh.geometry)


def counts(jm: models.JointMesh) -> dict[str, int]:
    """Global numbers of cells per body and facets per surface."""
    comm = jm.mesh.comm
    cells = {b.name.lower(): comm.allreduce(int(np.sum(jm.cell_tags.values == b))) for b in Body}
    facets = {
        s.name.lower(): comm.allreduce(int(np.sum(jm.facet_tags.values == s))) for s in Surface
    }
    return cells | facets


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/meshes"))
    parser.add_argument("--level", default="default", choices=sorted(models.MeshSize.LEVELS))
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    if comm.rank == 0:
        args.out.mkdir(parents=True, exist_ok=True)
    comm.barrier()
    mesh_size = models.MeshSize.level(args.level)

    rows = []
    for name, make in CONFIGURATIONS.items():
        started = time.perf_counter()
        jm = models.create_mesh(make(mesh_size), comm)
        seconds = time.perf_counter() - started
        write_mesh(jm, args.out / f"{name}.xdmf")
        tdim = jm.mesh.topology.dim
        body = np.zeros(jm.mesh.topology.index_map(tdim).size_local, dtype=np.int32)
        cells, values = owned_tags(jm.cell_tags, jm.mesh)
        body[cells] = values
        grid = gather_grid(jm.mesh, {"body": body})
        owned = comm.gather(len(body), root=0)
        numbers = counts(jm)
        if comm.rank == 0:
            render_bodies(grid, args.out / f"{name}.png", name, jm.joint.dim)
            rows.append((name, numbers, owned, seconds))
            print(
                f"{name:22s} cells {sum(owned):7d} (per rank {owned}), "
                f"proximal {numbers['proximal']}, distal {numbers['distal']}, "
                f"capsule {numbers['capsule']}, meshed in {seconds:.1f} s",
                flush=True,
            )
    if comm.rank == 0:
        keys = list(rows[0][1])
        with open(args.out / "summary.csv", "w") as f:
            f.write(",".join(["name", "ranks", "cells_per_rank", *keys, "mesh_seconds"]) + "\n")
            for name, numbers, owned, seconds in rows:
                f.write(
                    ",".join(
                        [
                            name,
                            str(comm.size),
                            "/".join(map(str, owned)),
                            *(str(numbers[k]) for k in keys),
                            f"{seconds:.2f}",
                        ]
                    )
                    + "\n"
                )
        print(f"wrote {len(rows)} meshes and pictures to {args.out}/")


if __name__ == "__main__":
    main()
