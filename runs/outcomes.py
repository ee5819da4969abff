"""The paper's findings (docs/model.md section 5) as numbers read from runs.

Each outcome compares the last row of one run's metrics with its first, or
with the last row of the biological-only run of the same dimension, and says
whether the paper's statement holds. Curvatures are at the sagittal midline,
1/mm, positive convex.

    env/run python3 -m runs.outcomes out [--dim 2] [--suffix ""]
"""

from __future__ import annotations

import argparse
import csv
import pathlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    run: str
    statement: str  # the paper's, as a claim about the numbers
    measured: str  # the numbers it was judged on
    holds: bool


def final(rows: list[dict], key: str) -> float:
    return float(rows[-1][key])


def initial(rows: list[dict], key: str) -> float:
    return float(rows[0][key])


def growth_ratio(rows: list[dict], key: str) -> float:
    return final(rows, key) / initial(rows, key)


def read(folder: pathlib.Path) -> list[dict]:
    with open(folder / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def assess(runs: dict[str, list[dict]], dim: int, suffix: str = "", reference_suffix: str = "") -> list[Outcome]:
    """Outcomes for the runs present among {kind}-{dim}d{suffix}; the
    biological-only run biological-{dim}d{reference_suffix} is the reference."""
    name = lambda kind: f"{kind}-{dim}d{suffix}"
    bio_name = f"biological-{dim}d{reference_suffix}"
    bio = runs.get(bio_name)
    out = []
    if bio is not None:
        k = [final(bio, f"{b}_curvature_per_mm") for b in ("proximal", "distal")]
        out.append(Outcome(bio_name, "both joint surfaces stay convex",
                           f"curvature proximal {k[0]:.3f}, distal {k[1]:.3f}", min(k) > 0))
    hinge = runs.get(name("hinge"))
    if hinge is not None and bio is not None:
        kd, kb = final(hinge, "distal_curvature_per_mm"), final(bio, "distal_curvature_per_mm")
        out.append(Outcome(name("hinge"), "distal surface flatter than biological-only, or concave",
                           f"distal curvature {kd:.3f} against {kb:.3f}", kd < kb))
    if hinge is not None:
        post = growth_ratio(hinge, "proximal_posterior_mm3")
        ant = growth_ratio(hinge, "proximal_anterior_mm3")
        out.append(Outcome(name("hinge"), "more proximal growth posteriorly than anteriorly",
                           f"proximal epiphysis grew x{post:.4f} posterior, x{ant:.4f} anterior", post > ant))
    ball = runs.get(name("ball_and_socket"))
    if ball is not None:
        kp = final(ball, "proximal_curvature_per_mm")
        out.append(Outcome(name("ball_and_socket"), "the flat proximal surface turns concave",
                           f"proximal curvature {kp:.3f} (initially {initial(ball, 'proximal_curvature_per_mm'):.3f})",
                           kp < 0))
    paralysis_runs = [name("paralysis")] + ([f"paralysis-2d-minus60{suffix}"] if dim == 2 else [])
    for run_name in paralysis_runs:
        paralysed = runs.get(run_name)
        if paralysed is None or bio is None:
            continue
        k = [final(paralysed, f"{b}_curvature_per_mm") for b in ("proximal", "distal")]
        kb = [final(bio, f"{b}_curvature_per_mm") for b in ("proximal", "distal")]
        out.append(Outcome(run_name, "both surfaces flatter than biological-only",
                           f"curvature proximal {k[0]:.3f}, distal {k[1]:.3f} against {kb[0]:.3f}, {kb[1]:.3f}",
                           k[0] < kb[0] and k[1] < kb[1]))
    return out


def markdown(outcomes: list[Outcome]) -> str:
    lines = ["| run | the paper | measured | holds |", "| --- | --- | --- | --- |"]
    lines += [f"| {o.run} | {o.statement} | {o.measured} | {'yes' if o.holds else '**no**'} |" for o in outcomes]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=pathlib.Path, help="the folder holding the run folders")
    parser.add_argument("--dim", type=int, default=2, choices=(2, 3))
    parser.add_argument("--suffix", default="", help="run-name suffix of a variant, e.g. -share80")
    parser.add_argument("--reference-suffix", default="", help="run-name suffix of the biological-only run")
    args = parser.parse_args(argv)
    runs = {p.name: read(p) for p in sorted(args.out.iterdir()) if (p / "metrics.csv").is_file()}
    print(markdown(assess(runs, args.dim, args.suffix, args.reference_suffix)), end="")


if __name__ == "__main__":
    main()
