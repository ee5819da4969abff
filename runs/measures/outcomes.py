"""The paper's findings (docs/model.md section 5) as numbers read from runs.

Each outcome compares the last row of one run's metrics with its first, or
with the last row of the biological-only run of the same dimension, and says
whether the paper's statement holds, with its margin. Depths are of the
sagittal midline (the 3D paralysis's of the frontal one too) below the chord
across one rudiment radius, um, positive convex; curvatures
are the local fit at the midline, 1/mm, positive convex
(runs/measures/profiles.py).

    env/run python3 -m runs.measures.outcomes out [--dim 2] [--suffix ""]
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
    margin: float  # how far into "holds" the numbers are (negative: does not hold), in `unit`
    unit: str  # "um" for depths, "1" for ratios

    @property
    def holds(self) -> bool:
        return self.margin > 0


def final(rows: list[dict], key: str) -> float:
    return float(rows[-1][key])


def initial(rows: list[dict], key: str) -> float:
    return float(rows[0][key])


def growth_ratio(rows: list[dict], key: str) -> float:
    return final(rows, key) / initial(rows, key)


def read(folder: pathlib.Path) -> list[dict]:
    with open(folder / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def _kinds(dim: int, suffix: str) -> dict[str, str]:
    """Short names of the paper runs of `dim`, and their run names."""
    kinds = {k: f"{k}-{dim}d{suffix}" for k in ("hinge", "ball_and_socket", "paralysis")}
    if dim == 2:
        kinds["paralysis_minus60"] = f"paralysis-2d-minus60{suffix}"
    return kinds


BODIES = ("proximal", "distal")


def assess(
    runs: dict[str, list[dict]], dim: int, suffix: str = "", reference_suffix: str = ""
) -> list[Outcome]:
    """Outcomes for the runs present among {kind}-{dim}d{suffix}; the
    biological-only run biological-{dim}d{reference_suffix} is the reference.
    Shapes are judged by the midline depth across one radius (um, positive
    convex), which a concavity narrower than a fit window does not escape."""
    kinds = _kinds(dim, suffix)
    bio_name = f"biological-{dim}d{reference_suffix}"
    bio = runs.get(bio_name)

    def depth(rows, body):
        return final(rows, f"{body}_depth_um")

    out = []
    if bio is not None:
        d = [depth(bio, b) for b in BODIES]
        out.append(
            Outcome(
                bio_name,
                "both joint surfaces stay convex",
                f"midline depth proximal {d[0]:.2f} um, distal {d[1]:.2f} um",
                min(d),
                "um",
            )
        )
    hinge = runs.get(kinds["hinge"])
    if hinge is not None:
        d, k = depth(hinge, "distal"), final(hinge, "distal_curvature_per_mm")
        out.append(
            Outcome(
                kinds["hinge"],
                "distal surface slightly concave at the midline",
                f"distal midline depth {d:.2f} um, curvature {k:.3f} 1/mm",
                -d,
                "um",
            )
        )
        post = growth_ratio(hinge, "proximal_posterior_mm3")
        ant = growth_ratio(hinge, "proximal_anterior_mm3")
        out.append(
            Outcome(
                kinds["hinge"],
                "more proximal growth posteriorly than anteriorly",
                f"proximal epiphysis grew x{post:.4f} posterior, x{ant:.4f} anterior",
                post / ant - 1,
                "1",
            )
        )
    ball = runs.get(kinds["ball_and_socket"])
    if ball is not None:
        d = [depth(ball, b) for b in BODIES]
        out.append(
            Outcome(
                kinds["ball_and_socket"],
                "the flat proximal surface turns concave",
                f"proximal midline depth {d[0]:.2f} um "
                f"(initially {initial(ball, 'proximal_depth_um'):.2f})",
                -d[0],
                "um",
            )
        )
        out.append(
            Outcome(
                kinds["ball_and_socket"],
                "the distal head stays convex",
                f"distal midline depth {d[1]:.2f} um",
                d[1],
                "um",
            )
        )
    for key in ("paralysis", "paralysis_minus60"):
        paralysed = runs.get(kinds.get(key))
        if paralysed is None or bio is None:
            continue
        # In 3D the paralysis is judged on the frontal midline too: the paper's
        # flattening is of the surface, and the 3D run has both sections.
        planes = [("", "")] + ([("_frontal", ", frontal midline")] if dim == 3 else [])
        for plane, named in planes:
            d = [final(paralysed, f"{b}{plane}_depth_um") for b in BODIES]
            db = [final(bio, f"{b}{plane}_depth_um") for b in BODIES]
            out.append(
                Outcome(
                    kinds[key],
                    f"both surfaces flatter than biological-only{named}",
                    f"midline depth proximal {d[0]:.2f}, distal {d[1]:.2f} um against "
                    f"{db[0]:.2f}, {db[1]:.2f}",
                    min(db[0] - d[0], db[1] - d[1]),
                    "um",
                )
            )
    return out


def _poses(rows: list[dict]) -> list[str]:
    return [
        k[len("pose_") : -len("_force_mN")]
        for k in rows[0]
        if k.startswith("pose_") and k.endswith("_force_mN") and not k.endswith("_capsule_force_mN")
    ]


def _first(rows: list[dict], key: str) -> float | None:
    return next((float(r[key]) for r in rows[1:] if r.get(key) not in (None, "")), None)


def _last(rows: list[dict], key: str) -> float | None:
    return next((float(r[key]) for r in reversed(rows[1:]) if r.get(key) not in (None, "")), None)


def outcome_numbers(
    runs: dict[str, list[dict]], dim: int, suffix: str = "-share80"
) -> dict[str, float]:
    """Every number the paper's findings are judged on, by name: per run, the
    midline depths (and their change from biological-only growth), the change
    of midline curvature from biological-only growth, the posterior/anterior
    growth ratio of the hinge's proximal epiphysis, and per pose the force of
    the last step (mN; the capsule's too, with a capsule) and sigma_h near the
    contact on the pose's first step (kPa, negative in compression). What the
    convergence study follows."""
    kinds = _kinds(dim, suffix)
    bio = runs.get(f"biological-{dim}d")
    planes = ["", "_frontal"] if dim == 3 else [""]
    out = {}
    if bio is not None:
        for b in BODIES:
            for plane in planes:
                out[f"biological_{b}{plane}_depth_um"] = final(bio, f"{b}{plane}_depth_um")
            out[f"biological_{b}_curvature_per_mm"] = final(bio, f"{b}_curvature_per_mm")
    for kind, name in kinds.items():
        rows = runs.get(name)
        if rows is None:
            continue
        for b in BODIES:
            for plane in planes:
                key = f"{b}{plane}_depth_um"
                out[f"{kind}_{key}"] = final(rows, key)
                if bio is not None:
                    out[f"{kind}_{b}{plane}_depth_change_um"] = final(rows, key) - final(bio, key)
            if bio is not None:
                out[f"{kind}_{b}_curvature_change_per_mm"] = final(
                    rows, f"{b}_curvature_per_mm"
                ) - final(bio, f"{b}_curvature_per_mm")
        if kind == "hinge":
            out["hinge_posterior_anterior_ratio"] = growth_ratio(
                rows, "proximal_posterior_mm3"
            ) / growth_ratio(rows, "proximal_anterior_mm3")
        for pose in _poses(rows):
            out[f"{kind}_force_{pose}_mN"] = _last(rows, f"pose_{pose}_force_mN")
            if f"pose_{pose}_capsule_force_mN" in rows[0]:
                out[f"{kind}_capsule_force_{pose}_mN"] = _last(
                    rows, f"pose_{pose}_capsule_force_mN"
                )
            peak = _first(rows, f"pose_{pose}_peak_contact_MPa")
            if peak is not None:
                out[f"{kind}_sigma_contact_{pose}_kPa"] = -1e3 * peak
    return out


def markdown(outcomes: list[Outcome]) -> str:
    """The findings as a table, each with its margin: how far into "holds" the
    numbers are (negative: how far from it), in um or as a ratio's excess."""
    lines = [
        "| run | the paper | measured | margin | holds |",
        "| --- | --- | --- | --- | --- |",
    ]
    for o in outcomes:
        margin = f"{o.margin:+.3g}" + ("" if o.unit == "1" else f" {o.unit}")
        holds = "yes" if o.holds else "**no**"
        lines.append(f"| {o.run} | {o.statement} | {o.measured} | {margin} | {holds} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("out", type=pathlib.Path, help="the folder holding the run folders")
    parser.add_argument("--dim", type=int, default=2, choices=(2, 3))
    parser.add_argument("--suffix", default="", help="run-name suffix of a variant, e.g. -share80")
    parser.add_argument(
        "--reference-suffix", default="", help="run-name suffix of the biological-only run"
    )
    args = parser.parse_args(argv)
    runs = {p.name: read(p) for p in sorted(args.out.iterdir()) if (p / "metrics.csv").is_file()}
    print(markdown(assess(runs, args.dim, args.suffix, args.reference_suffix)), end="")


if __name__ == "__main__":
    main()
