"""A run's picture: the sagittal outline of the joint before and after growth,
and the midline depth of each joint surface step by step.

    env/run python3 -m runs.report out/hinge-2d

Written as out/<name>/report.png at the end of every run.
"""

from __future__ import annotations

import argparse
import pathlib

import numpy as np
from mpi4py import MPI

from models import Surface
from models.parallel import on_rank
from models.tags import ARTICULAR, RUDIMENTS, SURFACES_OF
from runs import checkpoint
from runs.atomic import WriteError, replace_atomically
from runs.config import RunConfig, load
from runs.metrics import read_metrics
from runs.morphometrics import sagittal_outline


def outlines(
    config: RunConfig, mesh_path: pathlib.Path, comm: MPI.Comm
) -> dict[Surface, np.ndarray]:
    """The sagittal section of every rudiment surface of a checkpoint, on every rank."""
    jm = checkpoint.load(config.joint, mesh_path, comm)
    return {
        s: sagittal_outline(jm.mesh, jm.facet_tags, s) for b in RUDIMENTS for s in SURFACES_OF[b]
    }


def write(
    folder: pathlib.Path, config: RunConfig, comm: MPI.Comm = MPI.COMM_WORLD
) -> pathlib.Path | None:
    """Draw the report picture of the run in `folder` (collective).

    Returns:
        The picture's path on rank 0, None elsewhere. A failure to draw or
        write it raises runs.atomic.WriteError on every rank.
    """
    rows = read_metrics(folder / "metrics.csv")
    state = checkpoint.read_state(folder / "state.json")
    if state is None:
        raise checkpoint.CheckpointError(f"{folder} holds no run (no state.json)")
    first = outlines(config, folder / "checkpoint" / "step-0000.msh", comm)
    last = outlines(config, folder / state["mesh"], comm)
    return on_rank(
        comm,
        0,
        lambda: _draw(folder, config, rows, state, first, last),
        WriteError,
        f"cannot draw {folder / 'report.png'}",
    )


def _draw(
    folder: pathlib.Path, config: RunConfig, rows: list[dict], state: dict, first: dict, last: dict
) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (shape, curve) = plt.subplots(1, 2, figsize=(12, 5.5))
    for points, colour, label in (
        (first, "0.6", "step 0"),
        (last, "tab:red", f"step {state['completed_steps']}"),
    ):
        for k, (surface, p) in enumerate(points.items()):
            articular = surface in ARTICULAR.values()
            shape.plot(
                p[:, 0],
                p[:, 1],
                ".",
                ms=2.5 if articular else 1.0,
                color=colour,
                label=label if k == 0 else None,
            )
    shape.set_aspect("equal")
    shape.set_xlabel("x (mm), + anterior")
    shape.set_ylabel("z (mm)")
    shape.set_title(f"{config.name}: sagittal section")
    shape.legend(loc="upper right")
    time = [float(r["time_steps"]) for r in rows]
    for body, style in zip(RUDIMENTS, ("o-", "s-")):
        name = body.name.lower()
        curve.plot(time, [float(r[f"{name}_depth_um"]) for r in rows], style, ms=3, label=name)
    curve.axhline(0.0, color="k", lw=0.5)
    curve.set_xlabel("growth step")
    curve.set_ylabel("midline depth of the joint surface across one radius (um), + convex")
    curve.legend()
    curve.grid(alpha=0.3)
    fig.tight_layout()
    path = folder / "report.png"
    replace_atomically(lambda tmp: fig.savefig(tmp, dpi=110, format="png"), path)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("folder", type=pathlib.Path, help="a run's output folder")
    args = parser.parse_args(argv)
    path = write(args.folder, load(args.folder / "config.toml"))
    if path is not None:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
