"""Time a whole growth simulation and split its steps (issue: speed of runs).

    env/run mpirun -n 2 python3 benchmarks/simulation.py hinge-2d [hinge-3d ...]

Each configuration runs from scratch into a temporary folder; the JSON in
benchmarks/results/simulation-<name>-<ranks>ranks.json holds the wall time of the
run and, per step, the seconds in contact solves, growth solve (with warp and
realignment), remesh and output, with their totals.
"""

import json
import pathlib
import shutil
import sys
import tempfile
import time

from mpi4py import MPI

from runs.config import load
from runs.simulate import run

PARTS = ("contact_s", "growth_s", "remesh_s", "output_s", "wall_s")


def benchmark(name: str, comm: MPI.Comm) -> dict:
    config = load(name)
    folder = pathlib.Path(tempfile.mkdtemp(prefix=f"bench-{name}-")) if comm.rank == 0 else None
    folder = pathlib.Path(comm.bcast(str(folder) if folder else None, root=0))
    comm.barrier()
    started = time.perf_counter()
    rows = run(config, folder / name, comm=comm)
    total = time.perf_counter() - started
    steps = [{"step": int(r["step"]), "phase": r["phase"], **{p: float(r[p]) for p in PARTS}} for r in rows[1:]]
    if comm.rank == 0:
        shutil.rmtree(folder)
    return {"config": name, "ranks": comm.size, "steps": len(steps), "total_s": total,
            "totals": {p: sum(s[p] for s in steps) for p in PARTS}, "per_step": steps}


def main(names: list[str]) -> None:
    comm = MPI.COMM_WORLD
    out = pathlib.Path(__file__).parent / "results"
    for name in names or ["hinge-2d"]:
        result = benchmark(name, comm)
        if comm.rank == 0:
            out.mkdir(exist_ok=True)
            path = out / f"simulation-{name}-{comm.size}ranks.json"
            path.write_text(json.dumps(result, indent=2) + "\n")
            t = result["totals"]
            print(f"{name} on {comm.size} ranks: {result['total_s']:.1f} s for {result['steps']} steps "
                  f"(contact {t['contact_s']:.1f}, growth {t['growth_s']:.1f}, remesh {t['remesh_s']:.1f}, "
                  f"output {t['output_s']:.1f}) -> {path}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
