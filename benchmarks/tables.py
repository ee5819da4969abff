"""The speed tables of docs/benchmarks.md, made from what the measurements wrote.

    env/run python3 benchmarks/tables.py meshes OUT/meshes/summary.csv
    env/run python3 benchmarks/tables.py simulations
    env/run python3 benchmarks/tables.py suite LOG [--commit C]
    # then: env/run python3 benchmarks/docs.py

- meshes: the summary.csv of a mesh gallery (`runs.report.mesh_gallery`, part of
  `make run`) becomes benchmarks/results/meshes.md (the CSV is kept beside it);
- simulations: every benchmarks/results/simulation-*.json of
  benchmarks/simulation.py becomes benchmarks/results/simulations.md;
- suite: the output of `make test` (or `bash .ci/run`), saved to LOG, becomes
  benchmarks/results/suite.md: each pass's counts and time as pytest printed
  them, and the whole.
"""

from __future__ import annotations

import argparse
import csv
import json
import pathlib
import re
import shutil

RESULTS = pathlib.Path(__file__).resolve().parent / "results"


def meshes(summary: pathlib.Path, results: pathlib.Path = RESULTS) -> str:
    """The gallery's table: cells per body and the time to mesh and distribute."""
    with open(summary) as f:
        rows = list(csv.DictReader(f))
    lines = [
        f"Mesh gallery on {rows[0]['ranks']} ranks, no contact zones (the gallery meshes the "
        "joints, not a run's poses):",
        "",
        "| configuration | cells: proximal / distal / capsule | cells per rank "
        "| Gmsh + distribution |",
        "| --- | --- | --- | --- |",
    ]

    def n(key):
        return f"{int(r[key]):,}".replace(",", " ")

    for r in rows:
        lines.append(
            f"| {r['name']} | {n('proximal')} / {n('distal')} / {n('capsule')} "
            f"| {r['cells_per_rank']} | {float(r['mesh_seconds']):.1f} s |"
        )
    text = "\n".join(lines) + "\n"
    if summary.resolve() != (results / "meshes.csv").resolve():
        shutil.copyfile(summary, results / "meshes.csv")
    (results / "meshes.md").write_text(text)
    return text


def simulations(results: pathlib.Path = RESULTS) -> str:
    """One row per whole-run benchmark: the total and its split."""
    lines = [
        "| run | ranks | mesh | sub-steps | steps | total | contact solves | "
        "growth (solve, warp, realign) | remesh | output | one pose's contact solve | "
        "floor (total in floors) | code |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for path in sorted(results.glob("simulation-*.json")):
        r = json.loads(path.read_text())
        # Older files lack what newer ones add: derived here, or "-".
        t = r["totals"]
        share = r.get("shares") or {k: v / t["wall_s"] for k, v in t.items()}
        steps_run = r.get("steps_run", r["per_step"][-1]["step"] if r["per_step"] else 0)
        per_pose = r.get("contact_s_per_pose")
        per_pose = "-" if per_pose is None else f"{per_pose:.2f} s"
        # The yardstick of the day's machine speed (benchmarks/simulation.py); older files lack it.
        floor = r.get("floor")
        floor = "-" if not floor else f"{floor['floor_s']:.2f} s ({r['in_floors']['total']:.0f})"
        mesh = re.search(r"size_mm=([0-9.e-]+)", r.get("mesh", ""))
        facets = re.search(r"contact_facets=(\d+)", r.get("mesh", ""))
        mesh = f"{mesh[1]} mm" + (f", {facets[1]} facets" if facets else "") if mesh else "-"

        def part(key):
            return f"{t[key]:.1f} s ({100 * share[key]:.0f} %)"

        # Files before the adaptive steps have no integrator: theirs were fixed.
        stepping = (
            f"heun {r['tolerance']:g}: {r['substeps_run']} run"
            if r.get("integrator") == "heun"
            else str(r.get("substeps", 1))
        )

        lines.append(
            f"| {r['config']} | {r['ranks']} | {mesh} | {stepping} "
            f"| {steps_run} of {r['steps']} | {r['total_s']:.1f} s | {part('contact_s')} "
            f"| {part('growth_s')} | {part('remesh_s')} | {part('output_s')} "
            f"| {per_pose} | {floor} | {r.get('code', 'not recorded')} |"
        )
    text = "\n".join(lines) + "\n"
    (results / "simulations.md").write_text(text)
    return text


SUMMARY = re.compile(r"^=+ (?P<counts>.*\d+ (?:passed|failed).*?) in (?P<s>[0-9.]+)s\b.*=+$")


def suite(log: pathlib.Path, commit: str | None, results: pathlib.Path = RESULTS) -> str:
    """Each pytest pass of a `make test` log: what it counted and how long it took."""
    passes = [
        (m["counts"], float(m["s"]))
        for line in log.read_text().splitlines()
        if (m := SUMMARY.match(line.strip()))
    ]
    if not passes:
        raise SystemExit(f"{log}: no pytest summary line in it")
    names = ["serial", "2 ranks"] + [f"pass {k}" for k in range(3, len(passes) + 1)]
    lines = [
        f"`make test` ({'commit ' + commit if commit else 'commit not given'}):",
        "",
        "| pass | tests | time |",
        "| --- | --- | --- |",
    ]
    for name, (counts, seconds) in zip(names, passes):
        lines.append(f"| {name} | {counts} | {seconds / 60:.1f} min |")
    total = sum(s for _, s in passes)
    lines.append(f"| both | | {total / 60:.1f} min |")
    text = "\n".join(lines) + "\n"
    (results / "suite.md").write_text(text)
    return text


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="table", required=True)
    sub.add_parser("meshes").add_argument("summary", type=pathlib.Path)
    sub.add_parser("simulations")
    s = sub.add_parser("suite")
    s.add_argument("log", type=pathlib.Path)
    s.add_argument("--commit", default=None)
    args = parser.parse_args(argv)
    if args.table == "meshes":
        print(meshes(args.summary), end="")
    elif args.table == "simulations":
        print(simulations(), end="")
    else:
        print(suite(args.log, args.commit), end="")


if __name__ == "__main__":
    main()
