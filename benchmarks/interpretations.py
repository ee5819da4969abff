"""Which readings of the paper's open choices reproduce its findings.

    env/run mpirun -n 2 python3 benchmarks/interpretations.py [--dim 2] \
        [--pivot proximal_centre rolling] [--direction distal_axis centres] \
        [--stimulus signed] [--support-band-mm 0] [--inhibition resorbs] \
        [--runs hinge-2d-share80 ...] [--out out/interpretations] [--stem NAME]

Every combination of the lists (each defaults to every value of its option,
except the stimulus, "signed", the support band, 0, and inhibition,
"resorbs"; in 3D the pivot and direction default to the shipped reading,
a 3D run costing tens of minutes) runs every paper run of the dimension
(or those of `--runs`) at the shipped defaults (docs/convergence-2d.md, docs/convergence-3d.md) into
OUT/<combination>/<run>/, resuming; a kept one (below) is read back. The
biological-only run, which no reading changes, runs once, into
OUT/biological-<dim>d/, and a run that a combination leaves as another left
it (the aligned paralysis under every pivot, say) is copied from that one. A
run whose poses a combination cannot press is not run, and the table says why
(models.layout.first_touch).

What the table and the figure read of each finished run (its metrics,
configuration, state, signature and first and last profiles, some tens of kB)
is kept in benchmarks/results/interpretations-<dim>d-runs/<combination>/<run>/,
which is committed: a run kept there is read back and not run again, so that
a study longer than a session, or on a machine whose OUT is gone, goes on where
it stopped and never loses a finished run.

Every kept combination goes into benchmarks/results/interpretations-2d.md and
.json (in 3D interpretations-3d.md and .json): one row per combination, one
column per finding of the paper (runs/measures/outcomes.py), each cell the
verdict with its margin. Its .png draws the final sagittal profile of each run
of each combination against biological-only growth (its outward height minus
biological-only's, um, along the section). What the table written before says
of a run that is not kept (made before runs were kept) is carried on, marked
†, until the run is made again. `--stem` names the three files
and the folder of kept runs otherwise, so that a study of a few combinations
does not replace the committed table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib
import shutil

import numpy as np
from mpi4py import MPI

import models
from growth.law import INHIBITIONS, STIMULI
from models.layout import load_direction
from models.parameters import DIRECTIONS, PIVOTS
from runs import checkpoint
from runs import config as run_config
from runs.batch import finished, most_substeps, run_or_read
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
    law = config.growth.law
    growth = (law.stimulus, law.support_band_mm)
    if law.inhibition != "resorbs":  # as before the option: the runs made then match
        growth += (law.inhibition,)
    return json.dumps({"poses": poses, "growth": growth}, sort_keys=True)


# -- What is kept of a run ----------------------------------------------------------------

KEPT_FILES = ("metrics.csv", "config.toml", "state.json", "signature.json")


def keep(run: pathlib.Path, kept: pathlib.Path, steps: int) -> None:
    """Copy what the table and the figure read of the finished run in `run` to `kept`:
    its metrics, configuration, state and signature, and its sagittal profiles of
    step 0 (the plate is drawn against its own) and of its last step, `steps`."""
    (kept / "profiles").mkdir(parents=True, exist_ok=True)
    for name in KEPT_FILES:
        if (run / name).is_file():
            shutil.copyfile(run / name, kept / name)
    for step in (0, steps):
        profile = pathlib.Path("profiles") / f"step-{step:04d}.csv"
        shutil.copyfile(run / profile, kept / profile)


def kept_already(kept_run: pathlib.Path, config: run_config.RunConfig, comm: MPI.Comm) -> bool:
    """Whether `kept_run` holds the finished run, decided on rank 0, which alone writes
    the kept runs, and broadcast: a rank that looked later could find the run rank 0
    has just kept, and leave the others in a collective."""
    return comm.bcast(finished(kept_run, config) if comm.rank == 0 else None, root=0)


def same_run_elsewhere(kept: pathlib.Path, name: str, config: run_config.RunConfig):
    """A kept run of `name` under another combination with the same signature, or None."""
    mine = signature(config)
    for folder in sorted(kept.glob(f"*/{name}")):
        recorded = folder / "signature.json"
        if recorded.is_file() and recorded.read_text() == mine and finished(folder, config):
            return folder
    return None


def substeps_note(config: run_config.RunConfig, rows: list[dict]) -> str | None:
    """What a fixed-step run says of its sub-steps when some step took more than the
    configured number (shortened to growth.max_strain_increment), else None."""
    substeps = most_substeps(rows)
    stepping = config.growth.stepping
    if stepping.integrator == "fixed" and substeps != stepping.substeps:
        return (
            f"took up to {substeps} sub-steps a step (growth.substeps = "
            f"{stepping.substeps}, shortened to growth.max_strain_increment)"
        )
    return None


def _read_json(path: pathlib.Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def run_combination(
    readings: dict,
    names: tuple[str, ...],
    out: pathlib.Path,
    kept: pathlib.Path,
    comm: MPI.Comm,
) -> None:
    """The loaded paper runs `names` under `readings`, each run in out/ and then kept
    in kept/ (keep); what stopped one goes to the combination's skipped.json there. A
    run already kept is read back, and one that another combination has kept (the
    same signature) is copied from it: neither is run again.

    Args:
        readings: the value of each of KEYS.
        names: the loaded paper runs to make.
        out: where the runs run (and resume), out/<combination>/<run>/.
        kept: the kept runs, kept/<combination>/<run>/.
        comm: the ranks.
    """
    name_of = combination_name(readings)
    folder, record = out / name_of, kept / name_of
    # What earlier calls kept of this combination stays: a call may make some runs only.
    skipped, notes = _read_json(record / "skipped.json"), _read_json(record / "notes.json")
    for name in names:
        try:
            config = run_config.with_options(run_config.load(name), readings)
        except run_config.ConfigError as error:
            skipped[name] = str(error)
            continue
        skipped.pop(name, None)
        target, kept_run = folder / name, record / name
        status = "kept"
        if not kept_already(kept_run, config, comm):
            twin = same_run_elsewhere(kept, name, config) if comm.rank == 0 else None
            twin = comm.bcast(twin, root=0)
            try:
                if twin is None:
                    run_or_read(config, target, comm)
                    source, status = target, "done"
                else:
                    source, status = twin, f"as {twin.parent.name}"
                if comm.rank == 0:
                    if twin is None:
                        (target / "signature.json").write_text(signature(config))
                    keep(source, kept_run, config.steps)
            except RunError as error:
                skipped[name] = status = str(error)
            comm.barrier()
        if name not in skipped:
            note = substeps_note(config, read_metrics(kept_run / "metrics.csv"))
            if note is None:
                notes.pop(name, None)
            else:
                notes[name] = note
        if comm.rank == 0:
            print(f"[interpretations] {name_of} {name}: {status}", flush=True)
    if comm.rank == 0:
        record.mkdir(parents=True, exist_ok=True)
        (record / "readings.json").write_text(json.dumps(readings, indent=1) + "\n")
        (record / "skipped.json").write_text(json.dumps(skipped, indent=1) + "\n")
        (record / "notes.json").write_text(json.dumps(notes, indent=1) + "\n")
    comm.barrier()


# -- The table and the figure ---------------------------------------------------------------


def finished_runs(folder: pathlib.Path, dim: int) -> dict[str, list[dict]]:
    runs = {}
    for name in LOADED[dim]:
        state = checkpoint.read_state(folder / name / "state.json")
        if state is not None and state["completed_steps"] == run_config.load(name).steps:
            runs[name] = read_metrics(folder / name / "metrics.csv")
    return runs


def table(out: pathlib.Path, dim: int) -> list[dict]:
    """One entry per combination kept under `out`: its readings, verdicts and skips."""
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


def carried_over(rows: list[dict], earlier: list[dict]) -> list[dict]:
    """The table of the kept runs, `rows`, with what an earlier table (the committed
    one) says of the runs that no kept run replaces: those made before runs were
    kept, whose folders are gone. Each such run is named in its row's "not_kept", so
    that a result once written is never lost and never taken for a kept one.

    Args:
        rows: the table of the kept runs (table).
        earlier: the rows of the table written before, or [].

    Returns:
        The rows of both, by combination.
    """
    by = {r["combination"]: {**r, "not_kept": []} for r in rows}
    for old in earlier:
        fresh = {"outcomes": [], "skipped": {}, "notes": {}, "not_kept": []}
        row = by.setdefault(old["combination"], {**old, **fresh})
        made = {o["run"] for o in row["outcomes"]} | set(row["skipped"])
        for run in dict.fromkeys([o["run"] for o in old["outcomes"]] + list(old["skipped"])):
            if run in made:
                continue
            row["outcomes"] += [o for o in old["outcomes"] if o["run"] == run]
            for part in ("skipped", "notes"):
                if run in old.get(part, {}):
                    row[part][run] = old[part][run]
            row["not_kept"].append(run)
    return [by[name] for name in sorted(by)]


def markdown(rows: list[dict], dim: int) -> str:
    findings = list(dict.fromkeys((o["run"], o["statement"]) for r in rows for o in r["outcomes"]))
    # In the order of the runs, whichever row came first (kept rows come before carried ones).
    order = [BIOLOGICAL[dim], *LOADED[dim]]
    findings.sort(key=lambda f: order.index(f[0]) if f[0] in order else len(order))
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
                mark = " †" if f[0] in r.get("not_kept", ()) else ""
                cells.append(
                    f"{'yes' if o['holds'] else '**no**'} ({o['margin']:+.3g}{unit}){mark}"
                )
        every = all(o["holds"] for o in r["outcomes"]) and not r["skipped"]
        lines.append(
            f"| {r['combination']} | " + " | ".join(cells) + f" | {'yes' if every else 'no'} |"
        )
    notes = [
        f"- {r['combination']}, {name}: not run: {why}"
        for r in rows
        for name, why in r["skipped"].items()
    ] + [f"- {r['combination']}, {name}: {note}" for r in rows for name, note in r["notes"].items()]
    if any(r.get("not_kept") for r in rows):
        notes.append(
            "- †: from the table written before, of a run made before the runs were kept "
            "(benchmarks/interpretations.py): not in the figure, carried on until the "
            "run is made again"
        )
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

    def drawn(r: dict, name: str) -> bool:
        return name not in r["skipped"] and (out / r["combination"] / name / "profiles").is_dir()

    bio = final_profile(out / BIOLOGICAL[dim], run_config.load(BIOLOGICAL[dim]).steps)
    # A column per run that some combination has profiles of: a study of some runs
    # draws those, not empty panels for the others.
    loaded = [name for name in LOADED[dim] if any(drawn(r, name) for r in rows)]
    if not loaded:
        return
    fig, axes = plt.subplots(
        2, len(loaded), figsize=(4 * len(loaded), 6.5), squeeze=False, layout="constrained"
    )
    for j, name in enumerate(loaded):
        for i, body in enumerate(("proximal", "distal")):
            ax = axes[i, j]
            plate = name.startswith("ball_and_socket") and body == "proximal"
            for k, r in enumerate(rows):
                if not drawn(r, name):
                    continue
                folder = out / r["combination"] / name
                t, h = _midline_aligned(*final_profile(folder, run_config.load(name).steps)[body])
                tb, hb = _midline_aligned(*(final_profile(folder, 0) if plate else bio)[body])
                # A colour and dash per combination, the same in every panel whichever
                # it lacks; ten distinct hues, then dashes (tab20's pairs of one hue
                # told neighbouring combinations apart by shade alone).
                ax.plot(
                    t,
                    h - np.interp(t, tb, hb),
                    lw=1,
                    color=plt.get_cmap("tab10")(k % 10),
                    linestyle=("-", "--", ":")[k // 10 % 3],
                    label=r["combination"],
                )
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_title(f"{name}: {body}", fontsize=9)
            ax.set_xlabel("t (mm)")
            reference = "initial" if plate else "biological-only"
            ax.set_ylabel(f"height from midline - {reference} (um)", fontsize=8)
    labelled = {}  # one legend entry per combination, from whichever panel has it
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            labelled.setdefault(label, handle)
    # Below the panels, with the room its rows take.
    fig.legend(
        list(labelled.values()), list(labelled), fontsize=7, loc="outside lower center", ncol=3
    )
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
        "--stem",
        default=None,
        help="the results' file name, and that of their kept runs' folder, STEM-runs "
        "(default: interpretations-<dim>d)",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="write the table of the kept runs"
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
    stem = args.results / (args.stem or f"interpretations-{dim}d")
    kept = stem.with_name(stem.name + "-runs")
    if not args.report_only:
        bio, bio_name = run_config.load(BIOLOGICAL[dim]), BIOLOGICAL[dim]
        if not kept_already(kept / bio_name, bio, comm):
            run_or_read(bio, args.out / bio_name, comm)
            if comm.rank == 0:
                keep(args.out / bio_name, kept / bio_name, bio.steps)
            comm.barrier()
        for values in itertools.product(
            pivots, directions, args.stimulus, args.support_band_mm, args.inhibition
        ):
            run_combination(dict(zip(KEYS, values)), names, args.out, kept, comm)
    if comm.rank == 0:
        stem.parent.mkdir(parents=True, exist_ok=True)
        earlier = stem.with_suffix(".json")
        any_kept = (kept / BIOLOGICAL[dim] / "metrics.csv").is_file()
        rows = carried_over(
            table(kept, dim) if any_kept else [],
            json.loads(earlier.read_text()) if earlier.is_file() else [],
        )
        stem.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
        stem.with_suffix(".md").write_text(markdown(rows, dim))
        if any_kept:
            figure(kept, rows, stem.with_suffix(".png"), dim)
        else:
            # Nothing kept to draw: the figure written before, of the runs then made, stays.
            print(f"no runs kept in {kept}: {stem.with_suffix('.png')} left as it was")
        print(markdown(rows, dim), flush=True)


if __name__ == "__main__":
    main()
