"""The paper's 2D runs against the midline section of its 3D runs.

    env/run mpirun -n 2 python3 benchmarks/midline.py hinge [ball_and_socket paralysis] \\
        [--runs-3d out] [--out out/midline] [--steps 2 10]

The paper: "For the purposes of performing sensitivity analyses, 2D versions
of the 3D models were used. The 2D models predicted the same geometrical
changes as a midline longitudinal section of the 3D versions for the range
of loading regimes." The project's whole 2D study rests on that sentence.

Per joint kind K, the 3D run K-3d-share80 (read from `--runs-3d`, where
`make run` and `make run-3d` leave it, or run there, resuming) against two 2D
runs of K-2d-share80, in `--out`:
- "3D reading": the 2D run with the 3D run's [growth] table (its stimulus
  length and stepping), so that the two differ only in the dimension;
- "shipped 2D": the 2D run as shipped, the one the 2D study is made of.

The measure is the paper's, the geometrical change: of each articular
surface's sagittal profile, the height change h_s(t) - h_0(t) from the
run's own start at each step s of `--steps` (on the lateral range the two
runs share), and the change of its midline depth and curvature
(metrics.csv). benchmarks/results/midline-<K>.json and .md get, per 2D run,
body and step, the largest and the RMS difference of the height change
between 2D and the 3D section, against the largest 3D change itself, and the
differences of the depth and curvature changes; midline-<K>.png draws the
height changes and the curvature profiles of the last step. Run it alone on
the machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib

import numpy as np
from mpi4py import MPI

from runs import config as run_config
from runs.batch import run_or_read
from runs.metrics import read_profile

KINDS = ("hinge", "ball_and_socket", "paralysis")
BODIES = ("proximal", "distal")
GRID_POINTS = 201
# Compared within this fraction of the rudiment's radius of the midline: towards the
# ends of a profile the section turns into the shaft, where its height changes by a
# whole growth increment with a small shift along t and the two sections part by the
# mesh's resolution, not the model's (the test of this file: tests/test_midline.py).
WITHIN_RADIUS = 0.8


def height_change(folder: pathlib.Path, step: int, body: str) -> tuple[np.ndarray, np.ndarray]:
    """(t_mm, h_s - h_0 in um) of a body's sagittal profile from the run's start, on
    the lateral range that both profiles cover."""
    start, now = (read_profile(folder, s)[body] for s in (0, step))
    t0, h0 = _sorted(start)
    t1, h1 = _sorted(now)
    t = np.linspace(max(t0[0], t1[0]), min(t0[-1], t1[-1]), GRID_POINTS)
    return t, 1e3 * (np.interp(t, t1, h1) - np.interp(t, t0, h0))


def _sorted(profile: dict) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(profile["t_mm"])
    return profile["t_mm"][order], profile["h_mm"][order]


def compare(
    t2: np.ndarray, dh2: np.ndarray, t3: np.ndarray, dh3: np.ndarray, within_mm: float = np.inf
) -> dict[str, float]:
    """The difference of two height-change profiles (um) on the range both cover,
    within `within_mm` of the midline: its largest and RMS value, and the largest 3D
    change, its scale."""
    low, high = max(t2[0], t3[0], -within_mm), min(t2[-1], t3[-1], within_mm)
    t = np.linspace(low, high, GRID_POINTS)
    a, b = np.interp(t, t2, dh2), np.interp(t, t3, dh3)
    return {
        "max_difference_um": float(np.max(np.abs(a - b))),
        "rms_difference_um": float(np.sqrt(np.mean((a - b) ** 2))),
        "max_change_3d_um": float(np.max(np.abs(b))),
        "range_mm": [float(t[0]), float(t[-1])],
    }


def metric_change(rows: list[dict], step: int, key: str) -> float:
    """A metrics.csv number's change from the start to the end of `step`."""
    last = [r for r in rows if int(r["step"]) == step][-1]
    return float(last[key]) - float(rows[0][key])


def runs_of(kind: str, runs_3d: pathlib.Path, out: pathlib.Path, comm: MPI.Comm) -> dict:
    """{label: (folder, metrics rows)} of the 3D run and its two 2D counterparts."""
    three = run_config.load(f"{kind}-3d-share80")
    two = run_config.load(f"{kind}-2d-share80")
    configs = {
        "3D": (three, runs_3d / three.name),
        "3D reading": (
            dataclasses.replace(two, growth=three.growth),
            out / "3d-reading" / two.name,
        ),
        "shipped 2D": (two, out / "shipped" / two.name),
    }
    return {
        label: (folder, run_or_read(config, folder, comm)[0])
        for label, (config, folder) in configs.items()
    }


def measure(kind: str, runs: dict, steps: list[int]) -> dict:
    """Per 2D run, body and step: the profile differences and the changes of depth and
    curvature, 2D minus the 3D section."""
    folder_3d, rows_3d = runs["3D"]
    within = WITHIN_RADIUS * run_config.load(f"{kind}-3d-share80").joint.rudiment.radius_mm
    result = {"kind": kind, "steps": steps, "within_mm": within, "runs": {}}
    for label in ("3D reading", "shipped 2D"):
        folder, rows = runs[label]
        by_body = {}
        for body in BODIES:
            by_step = {}
            for step in steps:
                entry = compare(
                    *height_change(folder, step, body),
                    *height_change(folder_3d, step, body),
                    within,
                )
                for key in ("depth_um", "curvature_per_mm"):
                    c2 = metric_change(rows, step, f"{body}_{key}")
                    c3 = metric_change(rows_3d, step, f"{body}_{key}")
                    entry[f"{key}_change_2d"], entry[f"{key}_change_3d"] = c2, c3
                by_step[str(step)] = entry
            by_body[body] = by_step
        result["runs"][label] = by_body
    return result


def markdown(result: dict) -> str:
    head = (
        "| 2D run | body | step | height change, largest 3D (um) | 2D - 3D: largest (um) "
        "| RMS (um) | depth change 2D / 3D (um) | curvature change 2D / 3D (1/mm) |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for label, bodies in result["runs"].items():
        for body, steps in bodies.items():
            for step, e in steps.items():
                lines.append(
                    f"| {label} | {body} | {step} | {e['max_change_3d_um']:.2f} "
                    f"| {e['max_difference_um']:.2f} | {e['rms_difference_um']:.2f} "
                    f"| {e['depth_um_change_2d']:+.2f} / {e['depth_um_change_3d']:+.2f} "
                    f"| {e['curvature_per_mm_change_2d']:+.3f} / "
                    f"{e['curvature_per_mm_change_3d']:+.3f} |"
                )
    return (
        f"{result['kind']}: the 2D runs' sagittal profiles against the 3D run's midline "
        "section (benchmarks/midline.py); changes from each run's own start.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def figure(runs: dict, step: int, path: pathlib.Path) -> None:
    """Per body: the height change at `step` and the curvature profile, 3D section and
    both 2D runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(BODIES), figsize=(9, 6.5), squeeze=False)
    for j, body in enumerate(BODIES):
        for label, (folder, _) in runs.items():
            axes[0, j].plot(*height_change(folder, step, body), lw=1.2, label=label)
            p = read_profile(folder, step)[body]
            axes[1, j].plot(p["arc_mm"], p["curvature_per_mm"], lw=1.2, label=label)
        axes[0, j].set_title(f"{body}: height change to step {step}", fontsize=9)
        axes[0, j].set_xlabel("t (mm)")
        axes[0, j].set_ylabel("h - h at step 0 (um)")
        axes[1, j].set_title(f"{body}: curvature at step {step}", fontsize=9)
        axes[1, j].set_xlabel("arc from the midline (mm)")
        axes[1, j].set_ylabel("curvature (1/mm)")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("kinds", nargs="+", choices=KINDS)
    parser.add_argument("--runs-3d", type=pathlib.Path, default=pathlib.Path("out"))
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/midline"))
    parser.add_argument("--steps", type=int, nargs="+", default=[2, 10])
    parser.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results"
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    for kind in args.kinds:
        runs = runs_of(kind, args.runs_3d, args.out, comm)
        if comm.rank == 0:
            result = measure(kind, runs, args.steps)
            args.results.mkdir(parents=True, exist_ok=True)
            stem = args.results / f"midline-{kind}"
            stem.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
            stem.with_suffix(".md").write_text(markdown(result))
            figure(runs, args.steps[-1], stem.with_suffix(".png"))
            print(markdown(result), flush=True)


if __name__ == "__main__":
    main()
