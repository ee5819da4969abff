"""How the paper runs' outcomes move with the mesh and with the growth sub-step.

    env/run mpirun -n 2 python3 benchmarks/convergence.py --dim 2
    env/run mpirun -n 2 python3 benchmarks/convergence.py --dim 3 --levels 3

Every paper run of the dimension is run
- at `--levels` mesh levels, each twice the resolution of the one before in
  both numbers (articular size h halved, facets across a contact zone
  doubled), from `--coarsest` up, at the shipped number of growth sub-steps;
- at the shipped mesh with 1, 2, 4, ... growth sub-steps (`--substeps`), or,
  with `--tolerances`, with adaptive sub-steps (growth.integrator = "heun") at
  each growth.tolerance given, the mesh sweep then at `--mesh-tolerance`.

`--runs hinge-2d-share80` runs only the hinge (and biological-only growth, the
reference of every change) where a case has not run the others; a number is
then judged against the finest case that has it.

`--list` prints the names of the study's cases; `--cases NAME ...` runs only
those, so that a study can be one job a case and run on a cluster
(docs/cluster.md); the other cases are read back where they have finished, so
that every job's tables are of the whole study as far as it has gone.

`--steps N` compares the cases over the first N growth steps only, where a
whole run at the finest level would take more than a session (the 3D mesh
sweep: docs/convergence-3d.md); the results' names then end in -stepsN.

Each simulation writes into OUT/<case>/<run>/ and resumes there, so a stopped
study goes on where it stopped; a finished one is read back. Each finished
run's metrics are also kept in benchmarks/results/convergence-<dim>d-runs/
<case>/<run>.csv (and its config.toml), which are committed: a study of many
sessions, or on a machine whose OUT is gone, reads its finished runs back from
there and runs only the rest. The outcome
numbers (runs/measures/outcomes.py) of every case go to
benchmarks/results/convergence-<dim>d.json and .md: per level, the change
between the two finest levels, the observed order of convergence from the
three finest, and whether each paper verdict holds, flips or is unresolved
(its sign changes between the two finest levels); convergence-<dim>d.png
plots each outcome against h and against the sub-steps.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib

from mpi4py import MPI

import models
from runs import checkpoint
from runs import config as run_config
from runs.batch import keep_record, read_record
from runs.measures.outcomes import assess, outcome_numbers
from runs.metrics import read_metrics
from runs.simulate import RunError, run, stoppable

RUNS = {
    2: [
        "biological-2d",
        "hinge-2d-share80",
        "ball_and_socket-2d-share80",
        "paralysis-2d-share80",
        "paralysis-2d-minus60-share80",
    ],
    3: [
        "biological-3d",
        "hinge-3d-share80",
        "ball_and_socket-3d-share80",
        "paralysis-3d-share80",
    ],
}


@dataclasses.dataclass(frozen=True)
class Case:
    """One mesh resolution and one time stepping: `substeps` fixed sub-steps, or
    adaptive ones ("heun") at `tolerance`."""

    mesh: models.MeshSize
    substeps: int
    tolerance: float | None = None

    @property
    def name(self) -> str:
        stepping = f"sub{self.substeps}" if self.tolerance is None else f"heun{self.tolerance:g}"
        return f"h{self.mesh.size_mm:.5g}-n{self.mesh.contact_facets}-{stepping}"

    @property
    def stepping(self) -> str:
        """How the case's growth steps are cut, in a table's words."""
        if self.tolerance is None:
            return f"{self.substeps} sub-steps"
        return f"tol {self.tolerance:g}"


def configured(name: str, case: Case) -> run_config.RunConfig:
    """The shipped run at `case`, its bound on the growth-strain increment included."""
    config = run_config.load(name)
    growth = config.growth.replace(substeps=case.substeps)
    if case.tolerance is not None:
        growth = dataclasses.replace(growth, integrator="heun", tolerance=case.tolerance)
    return dataclasses.replace(config, joint=config.joint.replace(mesh=case.mesh), growth=growth)


def cases(
    dim: int,
    levels: int,
    coarsest: models.MeshSize,
    substeps: list[int],
    mesh_substeps: int | None = None,
    substeps_mesh: models.MeshSize | None = None,
    tolerances: list[float] | None = None,
    mesh_tolerance: float | None = None,
) -> tuple[list, list]:
    """(the mesh sweep at the shipped sub-steps, the sub-step sweep at the shipped mesh),
    or at the sub-steps and mesh given; with `tolerances`, the time sweep is over
    adaptive sub-steps at those tolerances, and the mesh sweep at `mesh_tolerance`."""
    shipped = run_config.load(RUNS[dim][1])
    n = shipped.growth.stepping.substeps if mesh_substeps is None else mesh_substeps
    meshes = [
        Case(coarsest.refined(2**k) if k else coarsest, n, mesh_tolerance) for k in range(levels)
    ]
    mesh = shipped.joint.mesh if substeps_mesh is None else substeps_mesh
    if tolerances:
        return meshes, [Case(mesh, n, tol) for tol in tolerances]
    steps = [Case(mesh, n) for n in substeps]
    return meshes, steps


def through(rows: list[dict], steps: float) -> list[dict]:
    """The metrics rows of the first `steps` growth steps (the initial row included)."""
    return [r for r in rows if float(r["time_steps"]) <= steps + 1e-9]


def reached(rows: list[dict], steps: float) -> bool:
    """Whether the rows go through `steps` growth steps."""
    return bool(rows) and float(rows[-1]["time_steps"]) >= steps - 1e-9


def run_case(
    case: Case,
    dim: int,
    out: pathlib.Path,
    comm: MPI.Comm,
    names: list[str] | None = None,
    steps: int | None = None,
    records: pathlib.Path | None = None,
    read_only: bool = False,
) -> dict | None:
    """Run the paper runs `names` of `dim` (default: every one) at `case`, resuming, and
    biological-only growth, which the changes are taken from; the other runs are read
    back where they have finished. Their outcome numbers.

    Args:
        case: the mesh and the time stepping.
        dim: 2 or 3.
        out: the study's folder; each run in out/<case>/<run>/.
        comm: the ranks.
        names: the paper runs to run (the others are read back where finished).
        steps: compare over the first `steps` growth steps only (None: all).
        records: a folder that keeps each finished run's metrics as
            <case>/<run>.csv (its configuration as <run>.toml, the versions it was
            made with as <run>.versions.json), and where a run
            whose own folder is gone (a new machine, a cleaned `out`) is read back
            from: a study of many sessions goes on from its records.
        read_only: run nothing; read back what has finished (a case that another
            job runs, --cases).

    Returns:
        The case's outcome numbers, verdicts, sub-steps and seconds; None for a
        read-only case of which nothing has finished.
    """
    rows, seconds, stopped = {}, {}, {}
    wanted = RUNS[dim] if names is None else [RUNS[dim][0], *names]
    for name in RUNS[dim]:
        folder = out / case.name / name
        config = configured(name, case)
        last = config.steps if steps is None else min(steps, config.steps)
        record = None if records is None else records / case.name / f"{name}.csv"
        state = checkpoint.read_state(folder / "state.json")
        kept = read_record(record, comm)
        if state is not None and state["completed_steps"] >= last:
            # Finished: read, not resumed, so that a study made before a change of
            # the shipped defaults (which its config.toml records) can be reported.
            found = read_metrics(folder / "metrics.csv")
        elif reached(kept, last):
            found = kept
        elif read_only or name not in wanted:
            continue
        else:
            try:
                found = run(config, folder, resume=True, stop_after=last, comm=comm)
            except RunError as error:
                # A failed solve, say: the case has no numbers for this run, and the
                # study says why.
                stopped[name] = str(error)
                if comm.rank == 0:
                    print(f"[convergence] {case.name} {name}: stopped: {error}", flush=True)
                continue
        if record is not None and len(found) > len(kept):
            keep_record(record, folder, found, comm)
        rows[name] = through(found, last)
        # From the run's own record, so that a resumed study reports what the steps took.
        seconds[name] = sum(float(r["wall_s"]) for r in rows[name][1:])
        if comm.rank == 0:
            print(f"[convergence] {case.name} {name}: {seconds[name]:.0f} s", flush=True)
    if read_only and not rows:
        return None
    numbers = outcome_numbers(rows, dim)
    verdicts = {f"{o.run}: {o.statement}": o.holds for o in assess(rows, dim, suffix="-share80")}
    return {
        "case": case.name,
        "size_mm": case.mesh.size_mm,
        "contact_facets": case.mesh.contact_facets,
        "substeps": case.substeps,
        "tolerance": case.tolerance,
        "stepping": case.stepping,
        "steps": steps,
        "substeps_taken": {name: len(r) - 1 for name, r in rows.items()},
        "numbers": numbers,
        "verdicts": verdicts,
        "wall_s": {k: round(v, 1) for k, v in seconds.items()},
        "stopped": stopped,
    }


def observed_order(values: list[float]) -> float | None:
    """log2 of the ratio of successive changes over the three finest values."""
    if len(values) < 3:
        return None
    d1, d2 = values[-2] - values[-3], values[-1] - values[-2]
    if d1 == 0 or d2 == 0 or d1 * d2 < 0:
        return None
    return math.log2(abs(d1) / abs(d2))


def summarise(sweep: list[dict]) -> dict:
    """Per outcome number: values along the sweep, the change between the two
    finest, the observed order, and whether each value is within 5 % of the
    finest (or of the absolute floor of its unit) with the same sign. A case that
    ran only some of the runs (--runs) leaves the others' numbers out: each number
    is judged against the finest case that has it, and each verdict by the two
    finest cases that have it."""
    keys = dict.fromkeys(k for c in sweep for k in c["numbers"])
    out = {}
    for key in keys:
        values = [c["numbers"].get(key) for c in sweep]
        present = [v for v in values if v is not None]
        if not present:
            continue  # a number no case could measure (its run had no such step)
        finest = present[-1]
        floor = absolute_floor(key)
        close = [
            v is not None
            and finest is not None
            and (abs(v - finest) <= max(0.05 * abs(finest), floor))
            and (v * finest >= 0 or abs(v - finest) <= floor)
            for v in values
        ]
        out[key] = {
            "values": values,
            "change_finest": None if len(present) < 2 else present[-1] - present[-2],
            "order": observed_order(present),
            "within_5pc": close,
        }
    # A verdict stands when the two finest cases that have it agree; one that flips
    # between them, or that only one case has (a run not yet run at the others), is
    # unresolved: a single case says nothing of how it moves. One that the sweep's
    # finest case lacks is said to stand below it only, since the others' verdicts
    # are of the finest two.
    verdicts = {}
    for key in dict.fromkeys(k for c in sweep for k in c["verdicts"]):
        held = [c["verdicts"].get(key) for c in sweep]
        last_two = [h for h in held if h is not None][-2:]
        if len(last_two) < 2 or len(set(last_two)) > 1:
            verdict = "unresolved"
        else:
            verdict = "holds" if last_two[-1] else "does not hold"
            if held[-1] is None:
                verdict += ", the finest level not run"
        verdicts[key] = {"holds": held, "verdict": verdict}
    return {"numbers": out, "verdicts": verdicts}


def absolute_floor(key: str) -> float:
    """The change below which a number counts as unchanged, by its unit."""
    if key.endswith("_per_mm"):
        return 0.005
    if key.endswith("_um"):
        return 0.5
    return 0.0


def markdown(dim: int, meshes: list[dict], steps: list[dict], first: int | None = None) -> str:
    lines = [f"# Convergence, {dim}D", ""]
    if first is not None:
        lines += [
            f"Over the first {first} growth steps only: the numbers are those of step {first}.",
            "",
        ]
    for title, sweep, label in (
        ("Mesh levels", meshes, lambda c: f"h {c['size_mm']:.4g}, n {c['contact_facets']}"),
        ("Growth sub-steps", steps, lambda c: c.get("stepping", f"{c['substeps']} sub-steps")),
    ):
        if not sweep:
            continue
        summary = summarise(sweep)
        lines += [
            f"## {title}",
            "",
            "| outcome | " + " | ".join(label(c) for c in sweep) + " | finest change | order |",
            "|---" * (len(sweep) + 3) + "|",
        ]
        for key, s in summary["numbers"].items():
            cells = [
                "-" if v is None else f"{v:.4g}" + ("" if ok else " *")
                for v, ok in zip(s["values"], s["within_5pc"])
            ]
            order = "-" if s["order"] is None else f"{s['order']:.2f}"
            change = "-" if s["change_finest"] is None else f"{s['change_finest']:+.3g}"
            lines.append(f"| {key} | " + " | ".join(cells) + f" | {change} | {order} |")
        lines += [
            "",
            "(* : more than 5 % from the finest value, or of the other sign)",
            "",
            "| paper finding | " + " | ".join(label(c) for c in sweep) + " | verdict |",
            "|---" * (len(sweep) + 2) + "|",
        ]
        for key, v in summary["verdicts"].items():
            lines.append(
                f"| {key} | "
                + " | ".join("-" if h is None else ("yes" if h else "no") for h in v["holds"])
                + f" | {v['verdict']} |"
            )
        lines += [
            "",
            "| run time (s) | " + " | ".join(label(c) for c in sweep) + " |",
            "|---" * (len(sweep) + 1) + "|",
        ]
        for name in dict.fromkeys(n for c in sweep for n in [*c["wall_s"], *c["stopped"]]):
            cells = [
                f"{c['wall_s'][name]:.0f}"
                if name in c["wall_s"]
                else ("stopped" if name in c["stopped"] else "not run")
                for c in sweep
            ]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        for c in sweep:
            for name, why in c["stopped"].items():
                lines.append(f"\n{label(c)}, {name} stopped: {why}")
        lines.append("")
    return "\n".join(lines) + "\n"


def _abscissa(case: dict, x: str) -> float:
    """Where a case stands in a plot: its mesh size, or its sub-steps (1 / tolerance)."""
    if x != "step":
        return case[x]
    return case["substeps"] if not case.get("tolerance") else 1 / case["tolerance"]


def plot(path: pathlib.Path, meshes: list[dict], steps: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(k for c in meshes or steps for k in c["numbers"]))
    # One panel per outcome and sweep the study has: a study of one sweep (3D) draws no
    # empty half.
    sweeps = [
        (sweep, x, xlabel)
        for sweep, x, xlabel in (
            (meshes, "size_mm", "h at the joint (mm)"),
            (steps, "step", "growth sub-steps, or 1 / tolerance"),
        )
        if sweep
    ]
    per_key, cols = len(sweeps), 4
    rows = math.ceil(len(keys) / cols)
    fig, axes = plt.subplots(
        rows, per_key * cols, figsize=(4.2 * cols * per_key / 1.6, 2.6 * rows), squeeze=False
    )
    for i, key in enumerate(keys):
        r, c = divmod(i, cols)
        for k, (sweep, x, xlabel) in enumerate(sweeps):
            ax = axes[r, per_key * c + k]
            xs = [_abscissa(s, x) for s in sweep if s["numbers"].get(key) is not None]
            ys = [s["numbers"][key] for s in sweep if s["numbers"].get(key) is not None]
            ax.plot(xs, ys, "o-")
            ax.set_xscale("log", base=2)
            ax.set_xlabel(xlabel, fontsize=7)
            ax.set_title(key, fontsize=7)
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
    for j in range(len(keys), rows * cols):
        r, c = divmod(j, cols)
        for k in range(per_key):
            axes[r, per_key * c + k].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--dim", type=int, choices=(2, 3), default=2)
    parser.add_argument("--levels", type=int, default=4, help="mesh levels (each twice the last)")
    parser.add_argument(
        "--coarsest-mm", type=float, default=0.125, help="articular size of the coarsest level"
    )
    parser.add_argument(
        "--coarsest-facets", type=int, default=4, help="facets across a zone, coarsest level"
    )
    parser.add_argument("--substeps", type=int, nargs="+", default=[1, 2, 4, 8])
    parser.add_argument(
        "--mesh-substeps",
        type=int,
        default=None,
        help="sub-steps of the mesh sweep (default: the shipped runs')",
    )
    parser.add_argument(
        "--substeps-mesh",
        type=float,
        nargs=2,
        metavar=("SIZE_MM", "FACETS"),
        default=None,
        help="mesh of the sub-step sweep (default: the shipped runs')",
    )
    parser.add_argument(
        "--tolerances",
        type=float,
        nargs="+",
        default=None,
        help="the time sweep over adaptive sub-steps (growth.integrator = heun) at these",
    )
    parser.add_argument(
        "--mesh-tolerance",
        type=float,
        default=None,
        help="the mesh sweep with adaptive sub-steps at this tolerance",
    )
    parser.add_argument("--sweep", choices=("both", "mesh", "substeps"), default="both")
    parser.add_argument(
        "--runs",
        nargs="+",
        choices=[n for names in RUNS.values() for n in names],
        default=None,
        help="run only these paper runs (and biological-only growth); the others are "
        "read back where they have finished",
    )
    parser.add_argument(
        "--cases",
        nargs="+",
        default=None,
        help="run only these cases (names as --list gives them), one cluster job each "
        "(docs/cluster.md); the others are read back where they have finished",
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="compare over the first STEPS growth steps only, where a whole finer run "
        "would take too long (default: all)",
    )
    parser.add_argument("--list", action="store_true", help="print the cases' names and stop")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: write the tables from the runs and records that have finished",
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/convergence"))
    parser.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results"
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    coarsest = models.MeshSize(size_mm=args.coarsest_mm, contact_facets=args.coarsest_facets)
    substeps_mesh = None
    if args.substeps_mesh is not None:
        size, facets = args.substeps_mesh
        substeps_mesh = models.MeshSize(size_mm=size, contact_facets=int(facets))
    mesh_cases, step_cases = cases(
        args.dim,
        args.levels,
        coarsest,
        args.substeps,
        args.mesh_substeps,
        substeps_mesh,
        args.tolerances,
        args.mesh_tolerance,
    )
    todo = {"both": mesh_cases + step_cases, "mesh": mesh_cases, "substeps": step_cases}[args.sweep]
    names = list(dict.fromkeys(c.name for c in todo))
    if args.list:
        if comm.rank == 0:
            print("\n".join(names))
        return
    unknown = sorted(set(args.cases or ()) - set(names))
    if unknown:
        raise SystemExit(f"--cases: {', '.join(unknown)} not among this study's: {' '.join(names)}")
    # Each finished run's metrics, kept with the results, so that a study longer than
    # a session (or than a machine's `out`) resumes from what it committed.
    records = args.results / f"convergence-{args.dim}d-runs"
    done = {}
    for case in todo:
        if case.name not in done:
            # A job of some cases only still writes the tables of the whole study as
            # far as it has finished: the other cases are read back, never run, so
            # that the last job to end leaves the tables complete.
            read_only = args.report_only or (args.cases is not None and case.name not in args.cases)
            done[case.name] = run_case(
                case, args.dim, args.out, comm, args.runs, args.steps, records, read_only
            )
    done = {name: result for name, result in done.items() if result is not None}
    meshes = [done[c.name] for c in mesh_cases if c.name in done and args.sweep != "substeps"]
    steps = [done[c.name] for c in step_cases if c.name in done and args.sweep != "mesh"]
    if not meshes and not steps:
        # Tables of nothing would only overwrite those of an earlier study.
        if comm.rank == 0:
            print("[convergence] no case has finished: no tables written", flush=True)
        return
    if comm.rank == 0:
        args.results.mkdir(parents=True, exist_ok=True)
        stem = (
            args.results / f"convergence-{args.dim}d"
            if args.sweep == "both"
            else args.results / f"convergence-{args.dim}d-{args.sweep}"
        )
        if args.tolerances or args.mesh_tolerance:
            stem = stem.with_name(stem.name + "-heun")
        if args.steps is not None:
            stem = stem.with_name(f"{stem.name}-steps{args.steps}")
        result = {
            "dim": args.dim,
            "ranks": comm.size,
            "steps": args.steps,
            "mesh_levels": meshes,
            "substeps": steps,
            "summary": {
                "mesh_levels": summarise(meshes) if meshes else None,
                "substeps": summarise(steps) if steps else None,
            },
        }
        stem.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
        stem.with_suffix(".md").write_text(markdown(args.dim, meshes, steps, args.steps))
        plot(stem.with_suffix(".png"), meshes, steps)
        print(f"wrote {stem}.json, .md, .png", flush=True)


if __name__ == "__main__":
    stoppable(main, "convergence")
