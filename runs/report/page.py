"""A run's report: one self-contained HTML page per run, and an index page for
a folder of runs (how to read them: docs/report.md).

    env/run python3 -m runs.report out/hinge-2d            # out/hinge-2d/report.html, .png
    env/run mpirun -n 2 python3 -m runs.report out         # and out/index.html
    env/run python3 -m runs.report RUN_OR_FOLDER... [--to DIR] [--biological RUN]
        [--sensitivity benchmarks/results/sensitivity-2d.json]

A page holds the run's configuration, its outcomes against the paper
(runs/measures/outcomes.py), the figures (runs/report/figures.py) and the
animation, the plots (runs/report/plots.py) and the versions it ran with; its
images are embedded, so the page opens anywhere on its own, and it has no
script. A run stopped half way gets a page of the steps it completed
(state.json); a file missing from a run is named on its page, and warned of,
instead of stopping the report. The folder's index links the pages, overlays
the runs' measures and profiles, and, given a sensitivity results file, says
for each of the paper's sensitivity analyses whether its statement holds.
`make report` builds the report of $(OUT).

Beside the page of every finished run goes report.png (`write`): its outline
before and after growth, and the midline depth of each joint surface step by
step. The driver (runs/simulate.py) draws nothing of it: it only computes, and
`make main` and `make simulate` call this report once their runs are done.
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import html
import json
import os
import pathlib
import sys
import time
import warnings
from dataclasses import dataclass

from mpi4py import MPI

from models.parallel import on_rank
from runs.atomic import WriteError, replace_atomically, write_text_atomically
from runs.checkpoint import read_state
from runs.config import RunConfig, toml_value
from runs.measures.outcomes import Outcome, assess, outcome_numbers
from runs.metrics import read_metrics
from runs.report import figures as figs
from runs.report import plots
from runs.report.figures import Absent, FigureOptions, RunFileError, RunFolder
from runs.report.pictures import Picture


class ReportError(RuntimeError):
    """Nothing to report on, or a report that cannot be written; raised on every rank."""


class ReportWarning(UserWarning):
    """A file of a run that its page had to do without."""


PAGE, INDEX, SUMMARY = "report.html", "index.html", "report.png"


# -- What a page shows of a run ------------------------------------------------------------


@dataclass
class Run:
    """A run as its page shows it: its files, and its metrics rows up to the
    last completed (sub-)step."""

    files: RunFolder
    rows: list[dict]

    @property
    def name(self) -> str:
        return self.files.name

    @property
    def config(self) -> RunConfig:
        return self.files.config

    @property
    def biological(self) -> bool:
        """A run of biological growth alone: no loaded phase."""
        return all(p.kind == "biological" for p in self.config.phases)

    @classmethod
    def open(cls, folder: pathlib.Path) -> Run:
        """Raises:
        RunFileError: if the folder holds no readable run (config.toml, state.json).
        """
        files = RunFolder.open(folder)
        metrics = files.folder / "metrics.csv"
        rows = read_metrics(metrics)
        if not rows:
            files.note(RunFileError(metrics, "missing or empty"))
        done = files.done
        # Rows past the state were written by a run stopped before it: not yet its own.
        rows = [r for r in rows if (int(r["step"]), int(r["substep"] or 0)) <= done]
        return cls(files, rows)

    def read_text(self, name: str) -> str | None:
        path = self.files.folder / name
        if path.is_file():
            return path.read_text()
        self.files.note(RunFileError(path, "missing"))
        return None


def _role(run: Run) -> str:
    """Which of the paper's runs this one is judged as."""
    return "biological" if run.biological else run.config.joint.kind


def judged(run: Run, bio: Run | None) -> tuple[list[Outcome], dict[str, float | None]]:
    """The paper's findings on `run` and the numbers they are judged on.

    A run is judged as the paper's run of its joint (biological-only when it
    has no loaded phase), whatever its name; findings that compare with
    biological-only growth need `bio`.

    Returns:
        The outcomes (named after the run) and the numbers by name.
    """
    if not run.rows:
        return [], {}
    dim, role = run.config.joint.dim, _role(run)
    # runs.measures.outcomes finds the runs by their paper names.
    name = f"{role}-{dim}d"
    runs = {name: run.rows}
    if bio is not None and bio.rows and not run.biological:
        runs[f"biological-{dim}d"] = bio.rows
    outcomes = [dataclasses.replace(o, run=run.name) for o in assess(runs, dim) if o.run == name]
    numbers = outcome_numbers(runs, dim, suffix="")
    return outcomes, {k: v for k, v in numbers.items() if k.startswith(f"{role}_")}


def reference_for(run: Run, candidates: list[Run]) -> Run | None:
    """The biological-only run to compare `run` with: of its dimension, and
    of those the one that builds the most of its rudiments alike."""
    if run.biological:
        return None
    same = [c for c in candidates if c.biological and c.config.joint.dim == run.config.joint.dim]
    if not same:
        return None
    return max(same, key=lambda c: len(figs.shared_bodies(run.config.joint, c.config.joint)))


# -- HTML ----------------------------------------------------------------------------------

STYLE = """
body { font-family: sans-serif; max-width: 1900px; margin: 1em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
td.number { text-align: right; font-variant-numeric: tabular-nums; }
.no { color: #b00; font-weight: bold; }
.problems { background: #fee; border: 1px solid #d99; padding: 0.5em 1em; }
.absent { color: #777; font-style: italic; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
pre { background: #f5f5f5; padding: 0.5em; overflow-x: auto; }
"""


def _e(text) -> str:
    return html.escape(str(text))


def page(title: str, body: str) -> str:
    """A whole HTML page: no script, no external resource."""
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{_e(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        f"{body}\n</body>\n</html>\n"
    )


def table(header: list[str], rows: list[list[str]], numeric: set[int] = frozenset()) -> str:
    """A table of already escaped cells; the columns in `numeric` right-aligned."""
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join(
        "<tr>"
        + "".join(
            f'<td class="number">{c}</td>' if j in numeric else f"<td>{c}</td>"
            for j, c in enumerate(row)
        )
        + "</tr>\n"
        for row in rows
    )
    return f"<table>\n<tr>{head}</tr>\n{body}</table>\n"


def image(picture: Picture, alt: str) -> str:
    """An <img> with the picture embedded, at its size in pixels."""
    data = base64.b64encode(picture.data).decode("ascii")
    return (
        f'<img src="data:{picture.mime};base64,{data}" width="{picture.width}" '
        f'height="{picture.height}" alt="{_e(alt)}">'
    )


def figure(picture: Picture, title: str, caption: str, anchor: str) -> str:
    return (
        f'<figure id="{_e(anchor)}">{image(picture, title)}\n'
        f"<figcaption><b>{_e(title)}</b>. {_e(caption)}</figcaption></figure>\n"
    )


def outcome_table(outcomes: list[Outcome], with_run: bool = False) -> str:
    rows = [
        ([_e(o.run)] if with_run else [])
        + [
            _e(o.statement),
            _e(o.measured),
            _e(f"{o.margin:+.4g}" + ("" if o.unit == "1" else f" {o.unit}")),
            "yes" if o.holds else '<span class="no">no</span>',
        ]
        for o in outcomes
    ]
    header = (["run"] if with_run else []) + ["the paper", "measured", "margin", "holds"]
    return table(header, rows, numeric={len(header) - 2})


def sensitivity_table(results: list[dict]) -> str:
    """The paper's sensitivity analyses as benchmarks/sensitivity.py judged them: per
    analysis the option and its values, the paper's statement and whether it holds."""
    rows = [
        [
            _e(r["name"]),
            f"<code>{_e(r['option'])}</code>",
            _e(", ".join(toml_value(p["value"]) for p in r["per_value"])),
            _e(r["statement"]),
            "holds" if r["holds"] else '<span class="no">does not hold</span>',
            _e(r["why"]),
        ]
        for r in results
    ]
    return table(["analysis", "option", "values", "the paper", "here", "why"], rows)


def read_sensitivity(path: pathlib.Path) -> list[dict]:
    """The analyses of a sensitivity results file (benchmarks/sensitivity.py's JSON).

    Raises:
        ReportError: naming the file, if it cannot be read as one.
    """
    keys = {"name", "option", "per_value", "statement", "holds", "why"}
    try:
        results = json.loads(pathlib.Path(path).read_text())
        lacking = [sorted(keys - set(r)) for r in results if keys - set(r)]
    except (OSError, ValueError, TypeError) as error:
        lacking, results = [str(error)], None
    if lacking:
        raise ReportError(
            f"--sensitivity {path}: not a results file of benchmarks/sensitivity.py "
            f"(missing: {lacking[0]})"
        )
    return results


def _numbers_table(numbers: dict[str, float | None]) -> str:
    rows = [[_e(k), "&ndash;" if v is None else _e(f"{v:.6g}")] for k, v in numbers.items()]
    return table(["number", "value"], rows, numeric={1})


def _status(run: Run) -> str:
    done, total = run.files.completed_steps, run.config.steps
    state = "finished" if done == total else "stopped"
    text = f"{state}: {done} of {total} steps completed (state.json)"
    if run.files.done[1] != float("inf"):
        text += f", and sub-step {run.files.done[1]} of step {done + 1}"
    return text


def _problems(run: Run) -> str:
    if not run.files.problems:
        return ""
    items = "".join(f"<li>{_e(p)}</li>" for p in run.files.problems)
    return (
        '<div class="problems" id="problems"><p>Files this page had to do without '
        "(the figures that needed them are left out):</p>"
        f"<ul>{items}</ul></div>\n"
    )


# -- The pages -----------------------------------------------------------------------------


def _profile_rows(run: Run, step: int) -> list[dict] | None:
    path = run.files.folder / "profiles" / f"step-{step:04d}.csv"
    if not path.is_file():
        run.files.note(RunFileError(path, "missing"))
        return None
    return read_metrics(path)


def _plots(run: Run, bio: Run | None, options: FigureOptions) -> list[tuple[str, str, Picture]]:
    """(title, caption, picture) of the run's plots."""
    out = []
    if run.rows:
        series = {run.name: run.rows} | ({bio.name: bio.rows} if bio and bio.rows else {})
        out.append(
            (
                "outcome measures",
                "Per step: solid proximal, dashed distal"
                + (", dotted the frontal profiles" if run.config.joint.dim == 3 else "")
                + (f"; {bio.name} is the biological-only reference" if bio else "")
                + ". The posterior/anterior growth is of the epiphyses within one radius of the "
                "tip, where both start non-empty.",
                plots.measures(series, run.config.joint.dim),
            )
        )
        if run.config.poses and not run.biological:
            out.append(
                (
                    "forces",
                    "Per pose, in the steps whose phase loads it.",
                    plots.forces(run.rows, list(run.config.poses)),
                )
            )
    curves = {}
    for step in figs.shape_steps(run.files, options):
        rows = _profile_rows(run, step)
        if rows:
            curves[f"step {step}"] = rows
    if bio is not None and bio.files.completed_steps >= run.files.completed_steps:
        rows = _profile_rows(bio, run.files.completed_steps)
        if rows:
            curves[f"{bio.name} step {run.files.completed_steps}"] = rows
    if curves:
        out.append(
            (
                "sagittal profiles",
                "The articular profiles (profiles/step-NNNN.csv), heights relative to the "
                "midline point.",
                plots.profiles(curves),
            )
        )
    return out


def run_page(run: Run, bio: Run | None, rendered: list, absent: list[Absent], plotted) -> str:
    """The HTML page of one run, once its figures and plots are made (their
    missing files are then known)."""
    outcomes, numbers = judged(run, bio)
    config, versions = run.read_text("config.toml"), _versions(run)
    parts = [f"<h1>{_e(run.name)}</h1>"]
    if run.config.description:
        parts.append(f"<p>{_e(run.config.description)}</p>")
    parts.append(f'<p id="status">{_e(_status(run))}.</p>')
    reference = (
        f"Biological-only reference: {_e(bio.name)}."
        if bio is not None
        else ("A biological-only run." if run.biological else "No biological-only reference.")
    )
    parts += [f"<p>{reference}</p>", _problems(run)]
    parts.append('<h2 id="outcomes">Outcomes against the paper</h2>')
    if run.files.completed_steps < run.config.steps:
        parts.append(f"<p>Of step {run.files.completed_steps}, where the run stopped.</p>")
    if outcomes:
        parts.append(outcome_table(outcomes))
    else:
        why = " (no metrics)" if not run.rows else ""
        if not (bio or run.biological):
            why += ": those of its joint need a biological-only run of its dimension"
        parts.append(f'<p class="absent">No finding of the paper is judged on this run{why}.</p>')
    if numbers:
        parts.append("<h3>The numbers the findings are judged on</h3>" + _numbers_table(numbers))
    parts.append('<h2 id="figures">Figures</h2>')
    parts += [figure(r.picture, r.title, r.caption, r.key) for r in rendered]
    parts += [f'<p class="absent">{_e(a.title)}: {_e(a.reason)}.</p>' for a in absent]
    parts.append('<h2 id="plots">Plots</h2>')
    parts += [figure(p, t, c, f"plot-{k}") for k, (t, c, p) in enumerate(plotted)]
    parts.append('<h2 id="configuration">Configuration (config.toml)</h2>')
    parts.append(f"<pre>{_e(config)}</pre>" if config is not None else "<p>missing</p>")
    parts += ['<h2 id="versions">Versions (versions.json)</h2>', versions]
    parts.append(
        f"<h2>State (state.json)</h2><pre>{_e(json.dumps(run.files.state, indent=2))}</pre>"
    )
    return page(f"{run.name}: report", "\n".join(parts))


def _versions(run: Run) -> str:
    text = run.read_text("versions.json")
    if text is None:
        return "<p>missing</p>"
    try:
        stack = json.loads(text)
    except json.JSONDecodeError as error:
        run.files.note(RunFileError(run.files.folder / "versions.json", f"not JSON: {error}"))
        return "<p>unreadable</p>"
    rows = [[_e(k), _e(v)] for k, v in stack.items() if k != "resumed"]
    # Each resume names what its steps were made with, which may differ from the start.
    for entry in stack.get("resumed", []):
        made_with = ", ".join(f"{k} {v}" for k, v in entry.items() if k != "from_time_steps")
        rows.append([_e(f"resumed at {entry.get('from_time_steps', '?')} steps"), _e(made_with)])
    return table(["package", "version"], rows)


def index_page(
    folder: pathlib.Path,
    runs: list[Run],
    links: dict[str, str],
    broken,
    plotted,
    sensitivity: list[dict] | None = None,
) -> str:
    """The index of a folder of runs: their list, outcomes, the sensitivity analyses
    (if given) and overlaid plots."""
    rows = []
    for run in runs:
        rows.append(
            [
                f'<a href="{_e(links[run.name])}">{_e(run.name)}</a>',
                _e(run.config.joint.kind),
                _e(run.config.joint.dim),
                _e(_status(run)),
                _e(len(run.files.problems)) if run.files.problems else "",
            ]
        )
    rows += [[_e(name), "", "", _e(f"not a readable run: {reason}"), ""] for name, reason in broken]
    outcomes = [o for run in runs for o in judged(run, reference_for(run, runs))[0]]
    parts = [
        f"<h1>Runs in {_e(folder.name)}</h1>",
        table(["run", "joint", "dim", "state", "missing files"], rows),
        '<h2 id="outcomes">Outcomes against the paper</h2>',
        outcome_table(outcomes, with_run=True) if outcomes else '<p class="absent">none</p>',
    ]
    if sensitivity:
        parts += [
            '<h2 id="sensitivity">The paper\'s sensitivity analyses</h2>',
            sensitivity_table(sensitivity),
        ]
    parts += ['<h2 id="plots">Plots</h2>']
    parts += [figure(p, t, c, f"plot-{k}") for k, (t, c, p) in enumerate(plotted)]
    return page(f"runs in {folder.name}", "\n".join(parts))


def _index_plots(runs: list[Run]) -> list[tuple[str, str, Picture]]:
    out = []
    for dim in sorted({r.config.joint.dim for r in runs}):
        mine = [r for r in runs if r.config.joint.dim == dim and r.rows]
        if not mine:
            continue
        out.append(
            (
                f"outcome measures, {dim}D runs",
                "Per step, one colour a run: solid proximal, dashed distal.",
                plots.measures({r.name: r.rows for r in mine}, dim),
            )
        )
        curves = {}
        for r in mine:
            rows = _profile_rows(r, r.files.completed_steps)
            if rows:
                curves[f"{r.name} step {r.files.completed_steps}"] = rows
        if curves:
            out.append(
                (
                    f"sagittal profiles, {dim}D runs",
                    "Each run's articular profiles at its last completed step.",
                    plots.profiles(curves),
                )
            )
    return out


# -- Building the report -------------------------------------------------------------------


@dataclass(frozen=True)
class Built:
    """What a report wrote: its pages, by run the files they did without, and
    the report.png of each finished run."""

    pages: list[pathlib.Path]
    problems: dict[str, list[str]]
    pictures: list[pathlib.Path] = dataclasses.field(default_factory=list)


def _gather(paths: list[pathlib.Path]):
    """The run folders named by `paths`, and the folders of runs among them.

    Raises:
        ReportError: naming a path that is neither a run nor a folder holding one.
    """
    runs, folders = [], []
    for path in map(pathlib.Path, paths):
        if (path / "state.json").is_file():
            runs.append(path)
        elif path.is_dir():
            inside = sorted(p for p in path.iterdir() if (p / "state.json").is_file())
            if not inside:
                raise ReportError(f"{path} holds no run (no <run>/state.json in it)")
            folders.append((path, inside))
            runs += inside
        else:
            raise ReportError(f"{path} is neither a run (no state.json) nor a folder of runs")
    return runs, folders


def _open_runs(folders: list[pathlib.Path]):
    opened, broken = {}, []
    for folder in folders:
        try:
            opened[folder] = Run.open(folder)
        except RunFileError as error:
            broken.append((folder, str(error)))
    return opened, broken


def _build(
    paths: list[pathlib.Path],
    to: pathlib.Path | None,
    biological: pathlib.Path | None,
    options: FigureOptions,
    sensitivity: pathlib.Path | None = None,
) -> Built:
    analyses = read_sensitivity(sensitivity) if sensitivity is not None else None
    run_folders, folders = _gather(paths)
    if to is not None and len(folders) > 1:
        raise ReportError("--to takes one folder of runs: their index pages would overwrite")
    opened, broken = _open_runs(list(dict.fromkeys(run_folders)))
    if not opened:
        raise ReportError("no readable run: " + "; ".join(reason for _, reason in broken))
    runs = list(opened.values())
    if biological is not None:
        try:
            explicit = Run.open(biological)
        except RunFileError as error:
            raise ReportError(f"--biological {biological}: {error}") from error
        if not explicit.biological:
            raise ReportError(f"--biological {biological}: the run has loaded phases")
    references = {
        run.name: (
            explicit
            if biological is not None and explicit.config.joint.dim == run.config.joint.dim
            else reference_for(run, runs)
        )
        if not run.biological
        else None
        for run in runs
    }
    pages, pictures = _run_pages(runs, references, to, options)
    for folder, inside in folders:
        index = (to if to is not None else folder) / INDEX
        members = [opened[f] for f in inside if f in opened]
        links = {r.name: os.path.relpath(pages[r.name], index.parent) for r in members}
        lost = [(f.name, reason) for f, reason in broken if f in inside]
        text = index_page(folder, members, links, lost, _index_plots(members), analyses)
        write_text_atomically(index, text)
        pages[f"index of {folder}"] = index
    for folder, reason in broken:
        warnings.warn(f"{folder}: {reason}", ReportWarning, stacklevel=3)
    problems = {run.name: list(run.files.problems) for run in runs}
    for name, found in problems.items():
        for problem in found:
            warnings.warn(f"{name}: {problem}", ReportWarning, stacklevel=3)
    return Built(list(pages.values()), problems, pictures)


def _run_pages(runs: list[Run], references: dict, to, options: FigureOptions):
    """Draw and write the page of every run, and the report.png of every
    finished one; the runs of one kind share a camera and colour scales.
    Returns the pages by run name, and the report.png files written."""
    made, absent = {}, {}
    for run in runs:
        bio = references[run.name]
        found = figs.figures(run.files, bio.files if bio else None, options)
        made[run.name] = [f for f in found if isinstance(f, figs.Figure)]
        absent[run.name] = [f for f in found if isinstance(f, Absent)]
    rendered = {}
    for kind in {run.files.kind for run in runs}:
        mine = [run for run in runs if run.files.kind == kind]
        rendered |= figs.render_all(
            {r.name: made[r.name] for r in mine}, {r.name: kind[1] for r in mine}, options
        )
    pages, pictures = {}, []
    for run in runs:
        bio = references[run.name]
        plotted = _plots(run, bio, options)
        path = (run.files.folder if to is None else to / run.name) / PAGE
        path.parent.mkdir(parents=True, exist_ok=True)
        # Drawn before the page is, so that a checkpoint it lacks is named there.
        if run.files.completed_steps == run.config.steps:
            if summary(run.files, run.name, path.parent / SUMMARY) is not None:
                pictures.append(path.parent / SUMMARY)
        text = run_page(run, bio, rendered[run.name], absent[run.name], plotted)
        write_text_atomically(path, text)
        pages[run.name] = path
    return pages, pictures


def build(
    paths: list[pathlib.Path],
    to: pathlib.Path | None = None,
    biological: pathlib.Path | None = None,
    options: FigureOptions = FigureOptions(),
    comm: MPI.Comm = MPI.COMM_WORLD,
    sensitivity: pathlib.Path | None = None,
) -> Built:
    """Build the report of runs and folders of runs (collective; drawn on rank 0).

    Args:
        paths: run folders, and folders of run folders (each gets an index page).
        to: where the pages go (DIR/<run>/report.html, DIR/index.html); None:
            beside the runs (<run>/report.html, <folder>/index.html).
        biological: a biological-only run to compare every run of its
            dimension with; None: the biological-only run among them, if any.
        options: the figures' choices.
        comm: the ranks.
        sensitivity: a results file of benchmarks/sensitivity.py, whose table
            goes on each index page; None: none.

    Returns:
        What was written, the same on every rank. Each file a run is missing
        is also warned of (ReportWarning), on rank 0.

    Raises:
        ReportError: on every rank, if there is no run to report on or a page
            cannot be written.
    """
    built, failure = None, None
    if comm.rank == 0:
        try:
            built = _build(paths, to, biological, options, sensitivity)
        except Exception as error:  # told to every rank below
            failure = error
    _wait_idle(comm)

    def told():
        if failure is not None:
            raise failure
        return built

    built = on_rank(comm, 0, told, ReportError, "report")
    return comm.bcast(built, root=0)


def _wait_idle(comm: MPI.Comm, poll_s: float = 0.05) -> None:
    """Wait for every rank without spinning: rank 0 draws for seconds, and an MPI
    wait polls a core, which on a 2-core machine halves what the drawing gets."""
    request = comm.Ibarrier()
    while not request.Test():
        time.sleep(poll_s)


# -- report.png, the run at a glance ---------------------------------------------------------


def summary(files: RunFolder, name: str, path: pathlib.Path) -> pathlib.Path | None:
    """Draw report.png of a run at `path` (on this rank alone).

    Args:
        files: the run's folder.
        name: the run's, the picture's title.
        path: where the picture goes.

    Returns:
        `path`, or None if the first or the last checkpoint cannot be read
        (the run's `problems` name it).
    """
    first, last = files.checkpoint(0), files.checkpoint(files.completed_steps)
    if first is None or last is None:
        return None
    picture = plots.summary(
        name,
        figs.outline_segments(first, files.dim),
        figs.outline_segments(last, files.dim),
        files.completed_steps,
        read_metrics(files.folder / "metrics.csv"),
    )
    replace_atomically(lambda tmp: tmp.write_bytes(picture.data), path)
    return path


def write(
    folder: pathlib.Path, config: RunConfig, comm: MPI.Comm = MPI.COMM_WORLD
) -> pathlib.Path | None:
    """Draw report.png of the run in `folder` (collective; drawn on rank 0).

    Returns:
        The picture's path on rank 0, None elsewhere. A failure to draw or
        write it raises runs.atomic.WriteError on every rank.
    """
    folder = pathlib.Path(folder)
    path = folder / SUMMARY

    def draw() -> pathlib.Path:
        files = RunFolder(folder, config, read_state(folder / "state.json"))
        if summary(files, config.name, path) is None:
            raise WriteError("; ".join(files.problems))
        return path

    return on_rank(comm, 0, draw, WriteError, f"cannot draw {path}")


def main(argv: list[str] | None = None) -> int:
    """The command line; returns the exit code (2: nothing to report on, on every rank)."""
    parser = argparse.ArgumentParser(
        prog="python3 -m runs.report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("paths", nargs="+", type=pathlib.Path, help="runs and folders of runs")
    parser.add_argument("--to", type=pathlib.Path, default=None, help="write the pages here")
    parser.add_argument(
        "--biological", type=pathlib.Path, default=None, help="the biological-only reference run"
    )
    parser.add_argument(
        "--sensitivity",
        type=pathlib.Path,
        default=None,
        help="a results file of benchmarks/sensitivity.py (benchmarks/results/"
        "sensitivity-2d.json): its table goes on the index pages",
    )
    defaults = FigureOptions()
    parser.add_argument(
        "--shape-steps",
        type=int,
        nargs="+",
        default=list(defaults.shape_steps),
        help="the steps whose shapes are drawn (default "
        + " ".join(map(str, defaults.shape_steps))
        + ")",
    )
    parser.add_argument(
        "--clip-percentile",
        type=float,
        default=defaults.clip_percentile,
        help="where each colour scale ends, a percentile of its values "
        f"(default {defaults.clip_percentile})",
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    try:
        options = FigureOptions(
            shape_steps=tuple(args.shape_steps), clip_percentile=args.clip_percentile
        )
        built = build(args.paths, args.to, args.biological, options, comm, args.sensitivity)
    except (ReportError, ValueError) as error:
        if comm.rank == 0:
            print(f"error: {error}", flush=True)
        return 2
    if comm.rank == 0:
        for path in [*built.pages, *built.pictures]:
            print(f"wrote {path}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
