"""Which readings of the paper's open choices reproduce its findings.

    env/run mpirun -n 2 python3 benchmarks/interpretations.py [--dim 2] \
        [--pivot proximal_centre rolling] [--direction distal_axis centres] \
        [--stimulus signed] [--support-band-mm 0] [--inhibition resorbs] \
        [--runs hinge-2d-share80 ...] [--out out/interpretations] [--stem NAME]

Every combination of the lists (each defaults to every value of its option,
except the stimulus, "signed", the support band, 0, and inhibition,
"resorbs"; in 3D the pivot and direction default to the shipped reading,
a 3D run costing tens of minutes) runs every paper run of the dimension
(or those of `--runs`) at the shipped defaults (docs/convergence.md) into
OUT/<combination>/<run>/, resuming; a finished one is read back. The
biological-only run, which no reading changes, runs once, into
OUT/biological-<dim>d/, and a run that a combination leaves as another left
it (the aligned paralysis under every pivot, say) is linked to that one. A
run whose poses a combination cannot press is not run, and the table says why
(models.layout.first_touch).

Every finished combination found under OUT goes into
benchmarks/results/interpretations-2d.md and .json (in 3D interpretations-3d.md
and .json): one row per combination, one column per finding of the paper
(runs/measures/outcomes.py), each cell the verdict with its margin. Its .png
draws the final sagittal
profile of each run of each combination against biological-only growth (its
outward height minus biological-only's, um, along the section). `--stem`
names the three files otherwise, so that a study of a few combinations, in an
OUT of its own, does not replace the committed table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib

import numpy as np
from mpi4py import MPI

import models
from growth.law import INHIBITIONS, STIMULI
from models.layout import load_direction
from models.parameters import DIRECTIONS, PIVOTS
from runs import checkpoint
from runs import config as run_config
from runs.batch import finished, run_or_read
from runs.measures.outcomes import assess
from runs.metrics import read_metrics, read_profile
from runs.simulate import RunError

# The reference and the loaded paper runs of each dimension.
BIOLOGICAL = {2: "biological-2d", 3: "biological-3d"}
LOADED = {
    2: (
        "hinge-2d-share80",
        "ball_and_socket-2d-share80",
        "paralysis-2d-share80",
        "paralysis-2d-minus60-share80",
    ),
    3: ("hinge-3d-share80", "ball_and_socket-3d-share80", "paralysis-3d-share80"),
}
KEYS = (
    "loading.pivot",
    "loading.direction",
    "growth.stimulus",
    "growth.support_band_mm",
    "growth.inhibition",
)


def combination_name(readings: dict) -> str:
    p, d, s, b = (readings[k] for k in KEYS[:4])
    i = readings.get("growth.inhibition", "resorbs")  # absent from the readings run before it
    # Today's inhibition unnamed: the names of the combinations run before it was an option.
    return f"{p}-{d}-{s}-band{b:g}" + ("" if i == "resorbs" else f"-{i}")


def signature(config: run_config.RunConfig) -> str:
    """What the readings change of a run: the bodies' frames and the load direction
    in each loaded pose, and the growth readings. Two combinations with the same
    signature give the same run (the aligned paralysis, say, under every pivot)."""
    poses = {}
    for phase in config.phases:
        for name in phase.poses:
            joint = config.joint_at(name)
            frames = models.layout(joint)
            poses[name] = [
                np.round(np.concatenate([f.apex, f.axis]), 12).tolist() for f in frames.values()
            ] + [np.round(load_direction(joint), 12).tolist()]
    growth = (config.growth.stimulus, config.growth.support_band_mm)
    if config.growth.inhibition != "resorbs":  # as before the option: the runs made then match
        growth += (config.growth.inhibition,)
    return json.dumps({"poses": poses, "growth": growth}, sort_keys=True)


def same_run_elsewhere(out: pathlib.Path, name: str, config: run_config.RunConfig):
    """A finished run of `name` under another combination with the same signature, or None."""
    mine = signature(config)
    for folder in sorted(out.glob(f"*/{name}")):
        recorded = folder / "signature.json"
        if not folder.is_symlink() and recorded.is_file() and recorded.read_text() == mine:
            if finished(folder, config):
                return folder
    return None


def run_combination(
    readings: dict, names: tuple[str, ...], out: pathlib.Path, comm: MPI.Comm
) -> None:
    """The loaded paper runs `names` under `readings`; what stopped one goes to
    skipped.json. A run another combination has already made (the same signature) is
    linked, not rerun."""
    folder = out / combination_name(readings)
    skipped, notes = {}, {}
    for name in names:
        try:
            config = run_config.with_options(run_config.load(name), readings)
        except run_config.ConfigError as error:
            skipped[name] = str(error)
            continue
        target = folder / name
        # Decided on one rank: another would see the link rank 0 has just made.
        twin = same_run_elsewhere(out, name, config) if not target.exists() else None
        twin = comm.bcast(twin if comm.rank == 0 else None, root=0)
        if twin is not None:
            if comm.rank == 0:
                folder.mkdir(parents=True, exist_ok=True)
                target.symlink_to(pathlib.Path("..") / twin.parent.name / name)
            comm.barrier()
            continue
        try:
            _, substeps = run_or_read(config, target, comm)
            if comm.rank == 0:
                (target / "signature.json").write_text(signature(config))
            if config.growth.integrator == "fixed" and substeps != config.growth.substeps:
                notes[name] = (
                    f"took up to {substeps} sub-steps a step (growth.substeps = "
                    f"{config.growth.substeps}, shortened to growth.max_strain_increment)"
                )
        except RunError as error:
            skipped[name] = str(error)
        if comm.rank == 0:
            print(
                f"[interpretations] {folder.name} {name}: {skipped.get(name, 'done')}", flush=True
            )
    if comm.rank == 0:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "readings.json").write_text(json.dumps(readings, indent=1) + "\n")
        (folder / "skipped.json").write_text(json.dumps(skipped, indent=1) + "\n")
        (folder / "notes.json").write_text(json.dumps(notes, indent=1) + "\n")


# -- The table and the figure ---------------------------------------------------------------


def finished_runs(folder: pathlib.Path, dim: int) -> dict[str, list[dict]]:
    runs = {}
    for name in LOADED[dim]:
        state = checkpoint.read_state(folder / name / "state.json")
        if state is not None and state["completed_steps"] == run_config.load(name).steps:
            runs[name] = read_metrics(folder / name / "metrics.csv")
    return runs


def table(out: pathlib.Path, dim: int) -> list[dict]:
    """One entry per finished combination under `out`: its readings, verdicts and skips."""
    bio = read_metrics(out / BIOLOGICAL[dim] / "metrics.csv")
    rows = []
    for folder in sorted(p for p in out.iterdir() if (p / "readings.json").is_file()):
        runs = finished_runs(folder, dim)
        runs[BIOLOGICAL[dim]] = bio
        outcomes = assess(runs, dim, suffix="-share80")
        rows.append(
            {
                "combination": folder.name,
                "readings": json.loads((folder / "readings.json").read_text()),
                "skipped": json.loads((folder / "skipped.json").read_text()),
                "notes": json.loads((folder / "notes.json").read_text())
                if (folder / "notes.json").is_file()
                else {},
                "outcomes": [
                    {
                        "run": o.run,
                        "statement": o.statement,
                        "measured": o.measured,
                        "margin": o.margin,
                        "unit": o.unit,
                        "holds": o.holds,
                    }
                    for o in outcomes
                ],
            }
        )
    return rows


def markdown(rows: list[dict], dim: int) -> str:
    findings = list(dict.fromkeys((o["run"], o["statement"]) for r in rows for o in r["outcomes"]))
    header = ["combination"] + [f"{run}: {statement}" for run, statement in findings] + ["all"]
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for r in rows:
        by = {(o["run"], o["statement"]): o for o in r["outcomes"]}
        cells = []
        for f in findings:
            o = by.get(f)
            if o is None:
                cells.append("n/a" if f[0] in r["skipped"] else "-")
            else:
                unit = "" if o["unit"] == "1" else f" {o['unit']}"
                cells.append(f"{'yes' if o['holds'] else '**no**'} ({o['margin']:+.3g}{unit})")
        every = all(o["holds"] for o in r["outcomes"]) and not r["skipped"]
        lines.append(
            f"| {r['combination']} | " + " | ".join(cells) + f" | {'yes' if every else 'no'} |"
        )
    notes = [
        f"- {r['combination']}, {name}: not run: {why}"
        for r in rows
        for name, why in r["skipped"].items()
    ] + [f"- {r['combination']}, {name}: {note}" for r in rows for name, note in r["notes"].items()]
    return (
        "Each cell: whether the paper's finding holds, and by how much (the margin: how far "
        "into 'holds' the numbers are; negative, how far from it), from the final step of "
        f"the {dim}D paper runs at the shipped defaults.\n\n"
        + "\n".join(lines)
        + "\n"
        + ("\n" + "\n".join(notes) + "\n" if notes else "")
    )


def final_profile(folder: pathlib.Path, steps: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{body: (t_mm, h_mm)} of the sagittal profiles of a run's last step."""
    return {body: (p["t_mm"], p["h_mm"]) for body, p in read_profile(folder, steps).items()}


def _midline_aligned(t: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The profile sorted along t, its height taken from the midline's (um)."""
    order = np.argsort(t)
    t, h = t[order], h[order]
    return t, 1e3 * (h - np.interp(0.0, t, h))


def figure(out: pathlib.Path, rows: list[dict], path: pathlib.Path, dim: int) -> None:
    """The final sagittal profiles, each against biological-only growth's (the plate,
    which biological-only growth does not have, against its own initial profile),
    both taken from the midline: what differs is the shape, not the length."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bio = final_profile(out / BIOLOGICAL[dim], run_config.load(BIOLOGICAL[dim]).steps)
    loaded = LOADED[dim]
    fig, axes = plt.subplots(2, len(loaded), figsize=(4 * len(loaded), 6.5), squeeze=False)
    for j, name in enumerate(loaded):
        for i, body in enumerate(("proximal", "distal")):
            ax = axes[i, j]
            plate = name.startswith("ball_and_socket") and body == "proximal"
            for r in rows:
                folder = out / r["combination"] / name
                if name in r["skipped"] or not (folder / "profiles").is_dir():
                    continue
                t, h = _midline_aligned(*final_profile(folder, run_config.load(name).steps)[body])
                tb, hb = _midline_aligned(*(final_profile(folder, 0) if plate else bio)[body])
                ax.plot(t, h - np.interp(t, tb, hb), lw=1, label=r["combination"])
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_title(f"{name}: {body}", fontsize=9)
            ax.set_xlabel("t (mm)")
            reference = "initial" if plate else "biological-only"
            ax.set_ylabel(f"height from midline - {reference} (um)", fontsize=8)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument(
        "--pivot", nargs="+", default=None, choices=PIVOTS, help="default: all (3D: the shipped)"
    )
    parser.add_argument(
        "--direction",
        nargs="+",
        default=None,
        choices=DIRECTIONS,
        help="default: all (3D: the shipped)",
    )
    parser.add_argument(
        "--runs",
        nargs="+",
        default=None,
        help="the loaded paper runs to make (default: all of the dimension's); the "
        "others are read back where a combination has them",
    )
    parser.add_argument("--stimulus", nargs="+", default=["signed"], choices=STIMULI)
    parser.add_argument("--support-band-mm", nargs="+", type=float, default=[0.0])
    parser.add_argument("--inhibition", nargs="+", default=["resorbs"], choices=INHIBITIONS)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/interpretations"))
    parser.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results"
    )
    parser.add_argument(
        "--stem", default=None, help="the results' file name (default: interpretations-<dim>d)"
    )
    parser.add_argument(
        "--report-only", action="store_true", help="write the table of what is under --out"
    )
    args = parser.parse_args(argv)
    dim = args.dim
    names = LOADED[dim] if args.runs is None else tuple(args.runs)
    unknown = sorted(set(names) - set(LOADED[dim]))
    if unknown:
        parser.error(f"--runs: {', '.join(unknown)} not among {' '.join(LOADED[dim])}")
    # A 3D combination costs some tens of minutes a run here (docs/benchmarks.md): in 3D
    # the kinematics default to the shipped reading, and only the growth readings vary.
    shipped = models.Kinematics()
    every = dim == 2
    pivots = args.pivot or (list(PIVOTS) if every else [shipped.pivot])
    directions = args.direction or (list(DIRECTIONS) if every else [shipped.direction])
    comm = MPI.COMM_WORLD
    if not args.report_only:
        run_or_read(run_config.load(BIOLOGICAL[dim]), args.out / BIOLOGICAL[dim], comm)
        for values in itertools.product(
            pivots, directions, args.stimulus, args.support_band_mm, args.inhibition
        ):
            run_combination(dict(zip(KEYS, values)), names, args.out, comm)
    if comm.rank == 0:
        rows = table(args.out, dim)
        args.results.mkdir(parents=True, exist_ok=True)
        stem = args.results / (args.stem or f"interpretations-{dim}d")
        stem.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
        stem.with_suffix(".md").write_text(markdown(rows, dim))
        figure(args.out, rows, stem.with_suffix(".png"), dim)
        print(markdown(rows, dim), flush=True)


if __name__ == "__main__":
    main()
