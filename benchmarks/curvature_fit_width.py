"""How the hinge's distal midline curvature change depends on the width of its fit.

    env/run python3 benchmarks/curvature_fit_width.py [--study out/convergence]

Reads the final meshes (checkpoint/step-0010.msh) of the biological-only and
the hinge runs of every case of a convergence study (benchmarks/convergence.py)
and measures the distal midline curvature and depth again with local fits of
several widths (runs/measures/profiles.py, `fit_width_fraction` of the rudiment
radius). Writes, per case, the change of each from biological-only growth to
benchmarks/results/curvature-fit-width.md: whether the curvature change
settles with the mesh and the sub-step at some fit width, without re-running
anything.
"""

from __future__ import annotations

import argparse
import pathlib

from mpi4py import MPI

import models
from models import Body
from models.ends import far_end_centre
from models.tags import ARTICULAR
from runs import checkpoint
from runs.config import load
from runs.measures.profiles import ProfileParameters, surface_profile

FRACTIONS = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5)
RUNS = ("biological-2d", "hinge-2d-share80")


def distal_measures(folder: pathlib.Path, comm: MPI.Comm) -> dict[float, tuple[float, float]]:
    """{fit width fraction: (midline curvature 1/mm, midline depth um)} of a run's last mesh."""
    config = load(folder / "config.toml")
    jm = checkpoint.load(config.joint, folder / "checkpoint" / f"step-{config.steps:04d}.msh", comm)
    axis = models.layout(config.joint)[Body.DISTAL].axis
    far = far_end_centre(jm.mesh, jm.facet_tags, Body.DISTAL)
    radius = config.joint.rudiment.radius_mm
    out = {}
    for fraction in FRACTIONS:
        p = surface_profile(
            jm.mesh,
            jm.facet_tags,
            ARTICULAR[Body.DISTAL],
            far,
            axis,
            radius,
            ProfileParameters(fit_width_fraction=fraction),
        )
        out[fraction] = (p.midline_curvature_per_mm, p.midline_depth_um)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", type=pathlib.Path, default=pathlib.Path("out/convergence"))
    parser.add_argument(
        "--output",
        type=pathlib.Path,
        default=pathlib.Path(__file__).parent / "results" / "curvature-fit-width.md",
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    rows = []
    for case in sorted(p for p in args.study.iterdir() if p.is_dir()):
        folders = [case / r for r in RUNS]
        states = [checkpoint.read_state(f / "state.json") for f in folders]
        if not all(
            s and s["completed_steps"] == load(f / "config.toml").steps
            for s, f in zip(states, folders)
        ):
            continue  # unfinished, or stopped by the growth-strain guard
        bio, hinge = (distal_measures(f, comm) for f in folders)
        cells = [
            f"{hinge[f][0] - bio[f][0]:+.4f} / {hinge[f][1] - bio[f][1]:+.2f}" for f in FRACTIONS
        ]
        rows.append(f"| {case.name} | " + " | ".join(cells) + " |")
    header = " | ".join(f"{f:g} R" for f in FRACTIONS)
    text = (
        "# The hinge's distal midline: change from biological-only growth by fit width\n\n"
        f"From the final meshes of {args.study} (2D, share 0.8). Each cell: the change of the "
        "midline curvature (1/mm) / of the midline depth (um), with local fits of the width "
        "given as a fraction of the rudiment radius R (the shipped width is 0.5 R).\n\n"
        f"| case | {header} |\n|---|" + "---|" * len(FRACTIONS) + "\n" + "\n".join(rows) + "\n"
    )
    if comm.rank == 0:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text)
        print(text, flush=True)


if __name__ == "__main__":
    main()
