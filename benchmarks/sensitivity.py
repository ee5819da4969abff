"""The paper's sensitivity analyses: one option swept, the paper's statement judged.

    env/run mpirun -n 2 python3 benchmarks/sensitivity.py [runs/sensitivity/paper.toml] \
        [--out out/sensitivity] [--only density]

Each [[analysis]] of the file (runs/sensitivity/paper.toml says how to write
one) runs its runs and its biological-only reference at every value of its
option, into OUT/<analysis>/<value>/<run>/, resuming; a finished run is read
back. From each value's runs it takes the shape numbers of
runs/measures/outcomes.py (every midline depth's change from biological-only
growth at the same value, and the hinge's posterior/anterior growth ratio less
1) and the paper's verdicts, and judges the analysis's statement. The file's
`results` names its tables (default "sensitivity-2d"): benchmarks/results/
<results>.md and .json, and each analysis's alone in <results>-<name>.md. The
runs of an analysis are all 2D or all 3D. Each finished run's record
(runs/batch.py) is kept in benchmarks/results/<results>-runs/<analysis>/
<value>/<run>.csv, and read back from there where OUT has lost the run: a
study of 3D runs, longer than a session, goes on run by run. With --only, the
other analyses of the table stay as the results file had them (where the sweep
file still defines them the same way), so that running one analysis does not
drop the others from the table; each section names the commits its runs were
made on (their versions.json), so that one carried on from before shows its age.
--report-only writes the tables again from the results file, running nothing.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import tomllib

from mpi4py import MPI

from runs import config as run_config
from runs.batch import run_or_read
from runs.measures.outcomes import assess, outcome_numbers

# What a verdict must clear to count (docs/convergence-2d.md): a depth, a ratio.
TOLERANCE = {"um": 0.5, "1": 0.005}
JUDGES = ("similar", "fades")


DEFAULT_RESULTS = "sensitivity-2d"


def results_name(path: pathlib.Path) -> str:
    """The name of a sweep file's tables (its `results`, DEFAULT_RESULTS without)."""
    with open(path, "rb") as f:
        name = tomllib.load(f).get("results", DEFAULT_RESULTS)
    if not isinstance(name, str) or not name or "/" in name:
        raise run_config.ConfigError(f"{path}: results = {name!r}: allowed a file name")
    return name


def dim_of(analysis: dict) -> int:
    """The dimension of an analysis's runs (load_analyses checks they share one)."""
    return run_config.load(analysis["runs"][0]).joint.dim


def load_analyses(path: pathlib.Path) -> list[dict]:
    """The analyses of a sweep file, each checked; a bad one is named."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    analyses = data.get("analysis")
    if not isinstance(analyses, list) or not analyses:
        raise run_config.ConfigError(
            f"{path}: analysis = {analyses!r}: allowed [[analysis]] tables"
        )
    for i, a in enumerate(analyses):
        where = f"{path}: analysis[{i}]"
        missing = {"name", "statement", "runs", "reference", "option", "values", "judge"} - set(a)
        if missing:
            raise run_config.ConfigError(f"{where}: missing {sorted(missing)}")
        if a["judge"] not in JUDGES:
            raise run_config.ConfigError(
                f"{where}.judge = {a['judge']!r} is out of range: allowed {JUDGES}"
            )
        dims = set()
        for name in [*a["runs"], a["reference"]]:
            dims.add(run_config.load(name).joint.dim)
            for value in a["values"]:
                run_config.with_options(run_config.load(name), {a["option"]: value})
        if len(dims) > 1:
            raise run_config.ConfigError(
                f"{where}.runs = {[*a['runs'], a['reference']]!r}: allowed runs of one "
                f"dimension, 2 or 3 (these are of {sorted(dims)})"
            )
    return analyses


def value_name(value) -> str:
    return str(value)


def effects(numbers: dict[str, float]) -> dict[str, tuple[float, str]]:
    """The shape numbers a sensitivity is judged on: (value, unit) by name."""
    out = {k: (v, "um") for k, v in numbers.items() if k.endswith("_depth_change_um")}
    if "hinge_posterior_anterior_ratio" in numbers:
        out["hinge_posterior_anterior_ratio_less_1"] = (
            numbers["hinge_posterior_anterior_ratio"] - 1.0,
            "1",
        )
    return out


def run_code(folder: pathlib.Path, record: pathlib.Path | None = None) -> str:
    """The commit a run's code was (its versions.json, written when the run started:
    a run read back, or resumed, may be older than the code reading it); from its
    record where its folder has gone."""
    versions = folder / "versions.json"
    if not versions.is_file() and record is not None:
        versions = record.with_suffix(".versions.json")
    return json.loads(versions.read_text())["code"]


def codes(result: dict) -> str:
    """The commits an analysis's runs were made on, for its section."""
    found = sorted({c for p in result["per_value"] for c in p.get("code", {}).values()})
    return ", ".join(found) if found else "not recorded (made before the results named it)"


def sweep(
    analysis: dict, out: pathlib.Path, comm: MPI.Comm, records: pathlib.Path | None = None
) -> dict:
    """Run one analysis, value by value and run by run, each finished run's record kept
    in `records` (None: none); its numbers, verdicts and judgement."""
    dim = dim_of(analysis)
    per_value = []
    for value in analysis["values"]:
        folder = out / analysis["name"] / value_name(value)
        kept = None if records is None else records / analysis["name"] / value_name(value)
        rows, substeps, code = {}, {}, {}
        for name in [analysis["reference"], *analysis["runs"]]:
            config = run_config.with_options(run_config.load(name), {analysis["option"]: value})
            record = None if kept is None else kept / f"{name}.csv"
            rows[name], substeps[name] = run_or_read(config, folder / name, comm, record)
            code[name] = run_code(folder / name, record)
        numbers = outcome_numbers(rows, dim)
        per_value.append(
            {
                "value": value,
                "substeps": substeps,
                "code": code,
                "effects": effects(numbers),
                "numbers": numbers,
                "verdicts": {
                    f"{o.run}: {o.statement}": o.holds for o in assess(rows, dim, suffix="-share80")
                },
            }
        )
    holds, why = judge(analysis, per_value)
    return {**analysis, "dim": dim, "per_value": per_value, "holds": holds, "why": why}


def judge(analysis: dict, per_value: list[dict]) -> tuple[bool, str]:
    names = list(per_value[0]["effects"])
    if analysis["judge"] == "similar":
        first = per_value[0]
        flips = [
            f"{k} at {p['value']}"
            for p in per_value[1:]
            for k, v in p["verdicts"].items()
            if v != first["verdicts"][k]
        ]
        moved = []
        for k in names:
            values = [p["effects"][k][0] for p in per_value]
            unit = first["effects"][k][1]
            allowed = max(TOLERANCE[unit], analysis.get("relative", 0.25) * max(map(abs, values)))
            worst = max(abs(v - values[0]) for v in values)
            if worst > allowed:
                moved.append(f"{k} by {worst:.3g} (allowed {allowed:.3g})")
        ok = not flips and not moved
        return ok, "; ".join(
            [f"verdicts change: {', '.join(flips)}" if flips else "every verdict the same"]
            + ([f"moved: {', '.join(moved)}"] if moved else ["every number within its allowance"])
        )
    # "fades": the largest effect, in units of its tolerance, shrinks along the values.
    size = [
        max(abs(p["effects"][k][0]) / TOLERANCE[p["effects"][k][1]] for k in names)
        for p in per_value
    ]
    shrinking = all(b <= a for a, b in zip(size, size[1:]))
    below = size[-1] < 1.0
    return shrinking and below, (
        "largest effect in tolerances: "
        + ", ".join(f"{p['value']}: {s:.3g}" for p, s in zip(per_value, size))
        + ("" if shrinking else "; it does not shrink steadily")
        + ("" if below else f"; still {size[-1]:.3g} tolerances at {per_value[-1]['value']}")
    )


# What defines an analysis's result: a carried one must match the sweep file in each.
DEFINITION = (
    "statement",
    "asked_by",
    "runs",
    "reference",
    "option",
    "values",
    "judge",
    "relative",
    "every_number",
)


def merged(analyses: list[dict], fresh: list[dict], previous: list[dict]) -> list[dict]:
    """The table's analyses: the ones just run, and the others as a results file had them.

    Args:
        analyses: every analysis of the sweep file, in its order.
        fresh: the results of the analyses just run.
        previous: the results file's analyses (empty where there is none).

    Returns:
        One result per analysis of the sweep file that was run now or before, in
        the sweep file's order; one from before only where the sweep file still
        defines it as it did then, so that a changed analysis is not carried on.
    """
    new = {r["name"]: r for r in fresh}
    old = {r["name"]: r for r in previous}
    out = []
    for a in analyses:
        if a["name"] in new:
            out.append(new[a["name"]])
        elif a["name"] in old and all(old[a["name"]].get(k) == a.get(k) for k in DEFINITION):
            out.append(old[a["name"]])
    return out


def markdown(results: list[dict]) -> str:
    lines = []
    for r in results:
        lines += [
            f"## {r['name']}: `{r['option']}` ({r.get('dim', 2)}D)",
            "",
            f'{r.get("asked_by", "The paper")}: "{r["statement"]}". '
            f'**{"Holds" if r["holds"] else "Does not hold"}**: '
            f"{r['why']}.",
            "",
            f"Its runs' code: {codes(r)}.",
            "",
        ]
        names = list(r["per_value"][0]["effects"])
        header = "| number | " + " | ".join(
            run_config.toml_value(p["value"]) for p in r["per_value"]
        )
        lines.append(header + " |")
        lines.append("|---|" + "---|" * len(r["per_value"]))
        for k in names:
            unit = r["per_value"][0]["effects"][k][1]
            cells = [f"{p['effects'][k][0]:.4g}" for p in r["per_value"]]
            lines.append(f"| {k} ({'um' if unit == 'um' else '-'}) | " + " | ".join(cells) + " |")
        for k in r["per_value"][0]["verdicts"]:
            cells = ["yes" if p["verdicts"][k] else "no" for p in r["per_value"]]
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        cells = [", ".join(str(s) for s in p["substeps"].values()) for p in r["per_value"]]
        lines.append(
            f"| most sub-steps a step of {', '.join(r['per_value'][0]['substeps'])} (as the "
            "integrator chose them, within growth.max_strain_increment) | "
            + " | ".join(cells)
            + " |"
        )
        lines.append("")
        if r.get("every_number"):
            lines += [
                "Every outcome number (runs/measures/outcomes.py: depths in um, forces of the last "
                "step in mN, sigma_h near the contact on the first step in kPa):",
                "",
                header + " |",
                "|---|" + "---|" * len(r["per_value"]),
            ]
            keys = dict.fromkeys(k for p in r["per_value"] for k in p["numbers"])
            for k in keys:
                cells = [p["numbers"].get(k) for p in r["per_value"]]
                text = ["-" if c is None else f"{c:.4g}" for c in cells]
                lines.append(f"| {k} | " + " | ".join(text) + " |")
            lines.append("")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "file",
        nargs="?",
        type=pathlib.Path,
        default=pathlib.Path(run_config.RUNS_FOLDER) / "sensitivity" / "paper.toml",
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/sensitivity"))
    parser.add_argument("--only", nargs="+", help="the analyses to run, by name")
    parser.add_argument(
        "--report-only", action="store_true", help="write the tables of the results file"
    )
    parser.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results"
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    analyses, name = load_analyses(args.file), results_name(args.file)
    chosen = (
        [] if args.report_only else [a for a in analyses if not args.only or a["name"] in args.only]
    )
    fresh = [sweep(a, args.out, comm, args.results / f"{name}-runs") for a in chosen]
    if comm.rank == 0:
        args.results.mkdir(parents=True, exist_ok=True)
        stem = args.results / name
        previous = stem.with_suffix(".json")
        results = merged(
            analyses, fresh, json.loads(previous.read_text()) if previous.exists() else []
        )
        stem.with_suffix(".json").write_text(json.dumps(results, indent=1) + "\n")
        stem.with_suffix(".md").write_text(markdown(results))
        for r in results:  # one page's worth each, for the docs that discuss one analysis
            (args.results / f"{name}-{r['name']}.md").write_text(markdown([r]))
        print(markdown(results), flush=True)


if __name__ == "__main__":
    main()
