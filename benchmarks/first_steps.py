"""How a run's shape after its first growth steps moves with the time stepping.

    env/run mpirun -n 2 python3 benchmarks/first_steps.py hinge-3d-share80 --steps 1 \
        --variant heun-0.01 integrator=heun tolerance=0.01 \
        --variant fixed-0.1 integrator=fixed max_strain_increment=0.1

A whole 3D run is hours on this machine; its static phase, the stiff part of
the growth (docs/convergence-3d.md), is its first steps. Each `--variant NAME
KEY=VALUE ...` overrides keys of the run's [growth] table and runs the first
`--steps` steps into OUT/NAME/<run>, resumed there when stopped, read back when
done. The first variant is the reference. benchmarks/results/first-steps-<run>-
<steps>.json and .md get, per variant, its sub-steps, its time, the seconds in
contact solves, and the shape at the end: the rudiments' articular curvature
and depth, the proximal posterior/anterior growth ratio and the contact force of
the last sub-step's poses, with the change from the reference. Run it alone on
the machine, one variant after another. A KEY holds in every step (a phase's
own value of it is dropped); KIND.KEY (say static.max_strain_increment) sets it
for the phases of that kind only. `--mesh LEVEL` runs every variant on a named
mesh level (models/parameters.py, MeshSize.LEVELS) instead of the run's own.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib

from mpi4py import MPI

from runs.config import RunConfig, load, with_options, with_phases
from runs.measures.outcomes import growth_ratio
from runs.provenance import code_version
from runs.simulate import run, with_mesh_level

MEASURES = (
    "distal_curvature_per_mm",
    "distal_depth_um",
    "distal_frontal_curvature_per_mm",
    "proximal_curvature_per_mm",
    "proximal_depth_um",
    "proximal_posterior_anterior",
)


def parse_variant(words: list[str]) -> tuple[str, dict]:
    """NAME KEY=VALUE ...: the variant's name and its [growth] values (numbers where
    they read as numbers)."""
    name, *pairs = words
    values = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep:
            raise SystemExit(f"--variant {name}: {pair!r} is not KEY=VALUE")
        try:
            values[key] = json.loads(text)
        except json.JSONDecodeError:
            values[key] = text
    return name, values


def end_of(rows: list[dict]) -> dict:
    """The shape measures and poses' forces of the last row; the proximal
    posterior/anterior growth ratio (runs/measures/outcomes.py) from the first."""
    last = rows[-1]
    out = {k: float(last[k]) for k in MEASURES[:-1] if last.get(k, "") != ""}
    out["proximal_posterior_anterior"] = growth_ratio(
        rows, "proximal_posterior_mm3"
    ) / growth_ratio(rows, "proximal_anterior_mm3")
    out.update({k: float(v) for k, v in last.items() if k.endswith("_force_mN") and v != ""})
    return out


def varied(config: RunConfig, values: dict) -> RunConfig:
    """The run with a variant's values: KEY in [growth] and in every phase, KIND.KEY in
    the phases of that kind."""
    everywhere = {k: v for k, v in values.items() if "." not in k}
    phases = []
    for phase in config.phases:
        own = {k: v for k, v in phase.growth if k not in everywhere}
        own.update(
            {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith(f"{phase.kind}.")}
        )
        phases.append(dataclasses.replace(phase, growth=tuple(sorted(own.items()))))
    config = with_options(config, {f"growth.{k}": v for k, v in everywhere.items()})
    return with_phases(config, tuple(phases))


def study(
    name: str,
    variants: list[tuple[str, dict]],
    steps: int,
    out: pathlib.Path,
    comm,
    mesh: str | None = None,
) -> dict:
    base = load(name) if mesh is None else with_mesh_level(load(name), mesh)
    results = []
    for label, values in variants:
        config = varied(base, values)
        folder = out / label / name
        # A finished variant is read back: run() resumes it and has nothing left to do.
        rows = run(
            config, folder, resume=(folder / "state.json").is_file(), stop_after=steps, comm=comm
        )
        rows = [r for r in rows if int(r["step"]) <= steps]
        sub = rows[1:]
        results.append(
            {
                "variant": label,
                "growth": values,
                "substeps": len(sub),
                "rejected": sum(int(r["rejected_substeps"] or 0) for r in sub),
                "wall_s": sum(float(r["wall_s"]) for r in sub),
                "contact_s": sum(float(r["contact_s"]) for r in sub),
                "end": end_of(rows),
                "folder": str(folder),
            }
        )
    reference = results[0]["end"]
    for r in results:
        r["change"] = {k: v - reference[k] for k, v in r["end"].items() if k in reference}
    return {
        "config": name,
        "steps": steps,
        "mesh": str(base.joint.mesh),
        "ranks": comm.size,
        "code": code_version(),
        "variants": results,
    }


def table(result: dict) -> str:
    """The markdown table of a study."""
    cols = [k for k in MEASURES if k in result["variants"][0]["end"]]
    head = ["variant", "sub-steps (rejected)", "s", "contact s"] + cols
    lines = [
        f"{result['config']}, the first {result['steps']} step(s), mesh {result.get('mesh', '')}, "
        f"on {result['ranks']} ranks "
        f"(benchmarks/first_steps.py, code {result['code']}); the shape at the end, and in "
        f"brackets its change from {result['variants'][0]['variant']}:",
        "",
        "| " + " | ".join(head) + " |",
        "|" + " --- |" * len(head),
    ]
    for v in result["variants"]:
        cells = [
            v["variant"],
            f"{v['substeps']} ({v['rejected']})",
            f"{v['wall_s']:.0f}",
            f"{v['contact_s']:.0f}",
        ]
        cells += [f"{v['end'][k]:.4g} ({v['change'][k]:+.3g})" for k in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("config", help="a run of runs/ (e.g. hinge-3d-share80)")
    parser.add_argument("--steps", type=int, default=1)
    parser.add_argument(
        "--variant",
        nargs="+",
        action="append",
        required=True,
        metavar="NAME KEY=VALUE",
        help="a name and [growth] values",
    )
    parser.add_argument(
        "--mesh", choices=("coarse", "default", "fine"), help="a named mesh level, not the run's"
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/first-steps"))
    parser.add_argument(
        "--results", type=pathlib.Path, default=pathlib.Path(__file__).parent / "results"
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    variants = [parse_variant(v) for v in args.variant]
    out = args.out if args.mesh is None else args.out / args.mesh
    result = study(args.config, variants, args.steps, out, comm, args.mesh)
    if comm.rank == 0:
        level = "" if args.mesh is None else f"-{args.mesh}"
        stem = args.results / f"first-steps-{args.config}{level}-{args.steps}"
        stem.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
        stem.with_suffix(".md").write_text(table(result))
        print(table(result))


if __name__ == "__main__":
    main()
