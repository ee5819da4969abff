"""The paper's nodal sigma_h against the mesh: do the features it grows follow h?

    env/run mpirun -n 2 python3 benchmarks/nodal_meshes.py [--runs NAME ...] [--levels H ...]
    env/run python3 benchmarks/nodal_meshes.py --report-only

Under `growth.stimulus_length_mm = 0` the growth law reads sigma_h at single
nodes (docs/model.md), and the moving 3D joints grow pegs about a cell wide.
If their width follows the mesh size h the feature is numerical; if it does not,
the nodal reading has a length of its own. Each of RUNS runs at each of LEVELS
under the nodal reading: to step 10 on the coarse and shipped meshes, and on a
finer one to one full dynamic step past the contact's collapse (the first step
at which a pose's contact area falls below one contact facet's, an equilateral
triangle of the first mesh's size in its contact zones), or step 4 where it
never collapses.

Each run is resumed where it stopped (`--out`, default out/nodal-meshes), and
its record is kept as it finishes a step: benchmarks/results/nodal-meshes-runs/
<run>-nodal-h<h>/ holds its metrics.csv, config.toml and the profiles of its
whole steps (profiles/step-NNNN.csv), and those profiles measured again from
each step's checkpoint at PROFILE_SAMPLES points (fine/profiles/; --profiles-only
makes them for the runs in --out). From the records, per run and mesh:
the smallest contact area of each pose, the largest peak compression of each
pose, the tallest feature of each articular profile at the last step
(runs/measures/features.py) and the largest growth rate (strain increment per
step), written to benchmarks/results/nodal-meshes.{json,md,png}. Run it alone
on the machine; a study longer than a session runs a run at a time (--runs,
--levels).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import shutil
import sys

from mpi4py import MPI

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import models  # noqa: E402
from runs import checkpoint  # noqa: E402
from runs.config import load, with_options  # noqa: E402
from runs.measures.features import tallest_feature  # noqa: E402
from runs.measures.profiles import ProfileParameters  # noqa: E402
from runs.metrics import read_metrics, read_profile, shape_columns, write_profiles  # noqa: E402
from runs.provenance import code_version  # noqa: E402
from runs.simulate import run, stoppable  # noqa: E402
from runs.zones import rudiments_only, run_zones  # noqa: E402

RUNS = ("hinge-3d-share80", "ball_and_socket-3d-share80")
# (size_mm, contact facets): the 3D study's coarse, shipped and fine levels.
LEVELS = ((0.125, 4), (0.0625, 8), (0.03125, 16))
NODAL = {"growth.stimulus_length_mm": 0.0}
# The nodal reading draws the contact onto a zone smaller than a facet (its collapse),
# which only the set of points sees (solvers/contact.py, active_set); the study's
# records from before the set of facets became the default are on it too, with the
# multipliers from accurate solves, every pose's own prolongators and the Galerkin
# products of the whole operator: on the set of points any of these choices moves the
# set's path (the last by round-off alone), so they are held for the study.
NODAL_CONTACT = {
    "active_set": "points",
    "warm_start": False,
    "loose_multiplier_updates": False,
    "share_prolongators": False,
    "elastic_coarse_operators": False,
}
FULL_STEPS = 10  # on the two coarser levels
FINE_MIN_STEPS = 4
RECORDS = HERE / "results" / "nodal-meshes-runs"
# The runs write their profiles at 81 points of the arc, 16 um apart: a peg of the
# finest mesh's contact facet (8.5 um) would fall between them. Each whole step is
# measured again from its checkpoint at this many, 1.6-2 um apart, into FINE/profiles/.
PROFILE_SAMPLES = 801
FINE = "fine"
FINE_COLUMNS = ("body", "plane", "arc_mm", "t_mm", "h_mm")


def configured(name: str, size_mm: float, facets: int):
    """The shipped run under the nodal reading on the mesh (size_mm, facets), its contact
    on the set of points (NODAL_CONTACT)."""
    config = with_options(load(name), NODAL)
    mesh = models.MeshSize(size_mm=size_mm, contact_facets=facets)
    contact = dataclasses.replace(config.solver.contact, **NODAL_CONTACT)
    config = dataclasses.replace(
        config,
        joint=config.joint.replace(mesh=mesh),
        solver=dataclasses.replace(config.solver, contact=contact),
    )
    return dataclasses.replace(config, name=f"{name}-nodal-h{size_mm:g}")


def facet_area_mm2(facet_mm: float) -> float:
    """The area of an equilateral triangle of side facet_mm."""
    return math.sqrt(3) / 4 * facet_mm**2


def contact_facet_mm(config, comm: MPI.Comm) -> float:
    """The size of the run's first mesh's facets in its contact zones: the smallest over
    the zones of its poses (models/refinement.py), at most the articular size."""
    jm = models.create_mesh(rudiments_only(config.joint), comm)
    mesh = config.joint.mesh
    sizes = [min(mesh.size_mm, z.facet_size_mm(mesh.contact_facets)) for z in run_zones(jm, config)]
    return min(sizes, default=mesh.size_mm)


def _poses(rows: list[dict]) -> list[str]:
    suffix = "_contact_area_mm2"
    return [k[len("pose_") : -len(suffix)] for k in rows[0] if k.endswith(suffix)]


def _number(row: dict, key: str) -> float | None:
    value = row.get(key)
    return None if value in (None, "") else float(value)


def collapse_step(rows: list[dict], facet_mm: float) -> int | None:
    """The step of the first sub-step at which a pose's contact area falls below one
    contact facet's; None if none does."""
    for r in rows[1:]:
        areas = [_number(r, f"pose_{p}_contact_area_mm2") for p in _poses(rows)]
        if any(a is not None and a < facet_area_mm2(facet_mm) for a in areas):
            return int(r["step"])
    return None


def steps_wanted(rows: list[dict], facet_mm: float, finest: bool) -> int:
    """How far the run goes: FULL_STEPS on the coarser levels; on the finest, one whole
    dynamic step past the collapse (FINE_MIN_STEPS without one, or before it)."""
    if not finest:
        return FULL_STEPS
    collapsed = collapse_step(rows, facet_mm) if rows else None
    return FINE_MIN_STEPS if collapsed is None else max(FINE_MIN_STEPS, collapsed + 1)


def keep_record(out: pathlib.Path, record: pathlib.Path) -> None:
    """Copy a run's metrics, configuration and whole-step profiles into its record."""
    (record / "profiles").mkdir(parents=True, exist_ok=True)
    for name in ("metrics.csv", "config.toml"):
        shutil.copy2(out / name, record / name)
    for profile in sorted((out / "profiles").glob("step-????.csv")):
        shutil.copy2(profile, record / "profiles" / profile.name)


def fine_profiles(config, folder: pathlib.Path, record: pathlib.Path, comm: MPI.Comm) -> None:
    """Measure each whole step of the run in `folder` again from its checkpoint, its
    profiles at PROFILE_SAMPLES points, into record/FINE/profiles/ (the steps there
    already are skipped)."""
    frames0 = models.layout(config.joint)
    params = ProfileParameters(samples=PROFILE_SAMPLES)
    target = record / FINE / "profiles"
    for step in sorted(_whole_steps(folder)):
        path = target / f"step-{step:04d}.csv"
        if comm.bcast(path.is_file() if comm.rank == 0 else None):
            continue
        mesh = folder / "checkpoint" / f"step-{step:04d}.msh"
        jm = checkpoint.load(rudiments_only(config.joint), mesh, comm)
        _, rows = shape_columns(jm, frames0, config.joint.rudiment.radius_mm, params)
        if comm.rank == 0:
            target.mkdir(parents=True, exist_ok=True)
            # The curve alone, which the features are measured on: a fifth of the size.
            write_profiles(path, [{k: r[k] for k in FINE_COLUMNS} for r in rows])
        comm.Barrier()


def grow(name: str, size_mm: float, facets: int, out: pathlib.Path, comm: MPI.Comm) -> None:
    """Run (or resume) one run at one level a whole step at a time, its record kept
    after each, until it has gone as far as steps_wanted says."""
    config = configured(name, size_mm, facets)
    finest = size_mm == min(h for h, _ in LEVELS)
    folder, record = out / config.name, RECORDS / config.name
    facet = contact_facet_mm(config, comm)
    if comm.rank == 0:
        record.mkdir(parents=True, exist_ok=True)
        (record / "mesh.json").write_text(json.dumps({"contact_facet_mm": facet}) + "\n")
    while True:
        done = max(_whole_steps(folder), default=0)
        rows = read_metrics(folder / "metrics.csv")
        if done >= min(steps_wanted(rows, facet, finest), config.steps):
            fine_profiles(config, folder, record, comm)
            return
        run(config, folder, resume=True, stop_after=done + 1, comm=comm)
        if comm.rank == 0:
            keep_record(folder, record)
        comm.Barrier()
        fine_profiles(config, folder, record, comm)


def _whole_steps(folder: pathlib.Path) -> list[int]:
    """The steps whose last sub-step's profiles are written (profiles/step-NNNN.csv)."""
    return [int(p.stem.split("-")[1]) for p in (folder / "profiles").glob("step-????.csv")]


def measure(record: pathlib.Path, size_mm: float, step: int | None = None) -> dict:
    """The numbers of one record (module docstring) up to `step` (its last whole step
    by default): the features of that step's profiles, the extremes of the steps to it."""
    last = step or max(_whole_steps(record))
    rows = [r for r in read_metrics(record / "metrics.csv") if int(r["step"]) <= last]
    facet = json.loads((record / "mesh.json").read_text())["contact_facet_mm"]
    # The profiles measured again at PROFILE_SAMPLES where they are (fine_profiles).
    fine = (record / FINE / "profiles" / f"step-{last:04d}.csv").is_file()
    features = {}
    for plane in ("sagittal", "frontal"):
        for body, curve in read_profile(record / FINE if fine else record, last, plane).items():
            try:
                feature = dataclasses.asdict(tallest_feature(curve["t_mm"], curve["h_mm"]))
            except ValueError as error:
                feature = {"error": str(error)}
            features[f"{body}_{plane}"] = feature
    poses = _poses(rows)

    def extreme(key, pick):
        values = [v for r in rows[1:] if (v := _number(r, key)) is not None]
        return pick(values) if values else None

    rates = [
        _number(r, "max_strain_increment") / _number(r, "dt_steps")
        for r in rows[1:]
        if _number(r, "max_strain_increment") is not None and _number(r, "dt_steps")
    ]
    return {
        "record": record.name,
        "size_mm": size_mm,
        "steps": last,
        "profile_samples": PROFILE_SAMPLES if fine else ProfileParameters().samples,
        "contact_facet_mm": facet,
        "collapse_step": collapse_step(rows, facet),
        "facet_area_mm2": facet_area_mm2(facet),
        "smallest_contact_area_mm2": {p: extreme(f"pose_{p}_contact_area_mm2", min) for p in poses},
        "largest_peak_compression_MPa": {
            p: extreme(f"pose_{p}_peak_compression_MPa", max) for p in poses
        },
        "tallest_feature": features,
        "largest_growth_rate_per_step": max(rates, default=None),
    }


def markdown(result: dict) -> str:
    lines = [
        "The nodal sigma_h (growth.stimulus_length_mm = 0) against the mesh "
        f"(benchmarks/nodal_meshes.py, code {result['code']}): the tallest feature of "
        "each articular profile at the run's last step, its height (um) and width at "
        "half height (mm).",
        "",
        "| run | h (mm) | contact facet (mm) | steps | collapse | smallest area / facet "
        "| feature | height (um) | width (mm) | width / h | width / facet | growth rate / step "
        "| profile samples |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in result["records"]:
        areas = [a for a in c["smallest_contact_area_mm2"].values() if a is not None]
        area = f"{min(areas) / c['facet_area_mm2']:.2f}" if areas else "-"
        rate = c["largest_growth_rate_per_step"]
        for where, f in c["tallest_feature"].items():
            if "error" in f:
                continue
            lines.append(
                f"| {c['record']} | {c['size_mm']:g} | {c['contact_facet_mm']:.4f} | "
                f"{c['steps']} | {c['collapse_step'] or '-'} | {area} | {where} | "
                f"{f['height_um']:.1f} | {f['width_mm']:.4f}{'' if f['bounded'] else ' (open)'} | "
                f"{f['width_mm'] / c['size_mm']:.2f} | "
                f"{f['width_mm'] / c['contact_facet_mm']:.2f} | {rate:.4f} | "
                f"{c.get('profile_samples', ProfileParameters().samples)} |"
            )
    return "\n".join(lines) + "\n"


# The panels of the plot: (title, y label, the value of a record's feature or record).
PANELS = (
    ("tallest feature: width at half height", "mm", lambda c, f: f["width_mm"]),
    ("tallest feature: height", "um", lambda c, f: f["height_um"]),
    ("smallest contact area of a pose", "mm^2", lambda c, f: _smallest_area(c)),
    ("largest peak compression of a pose", "MPa", lambda c, f: _largest_peak(c)),
    ("largest growth rate", "strain / step", lambda c, f: c["largest_growth_rate_per_step"]),
)


def _smallest_area(c: dict) -> float | None:
    areas = [a for a in c["smallest_contact_area_mm2"].values() if a is not None]
    return min(areas) if areas else None


def _largest_peak(c: dict) -> float | None:
    peaks = [a for a in c["largest_peak_compression_MPa"].values() if a is not None]
    return max(peaks) if peaks else None


def plot(path: pathlib.Path, result: dict) -> None:
    """Each panel of PANELS against h, a line per run (and profile), each run's records
    measured to the same step (result["common"]); h itself and the contact facet's
    size on the width panel, one facet's area on the area panel: a numerical feature
    follows them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    axes = axes.ravel()
    axes[-1].set_axis_off()
    for ax, (title, unit, value) in zip(axes, PANELS):
        for name in RUNS:
            records = sorted(
                (c for c in result["common"] if c["record"].startswith(f"{name}-")),
                key=lambda c: c["size_mm"],
            )
            # A feature's panel has a line per profile, the others one per run.
            profiles = {w for c in records for w in c["tallest_feature"]}
            for where in sorted(profiles) if title.startswith("tallest") else [None]:
                points = []
                for c in records:
                    feature = c["tallest_feature"].get(where, {}) if where else {}
                    v = None if "error" in feature else value(c, feature)
                    if v is not None and (where is None or feature):
                        points.append((c["size_mm"], v))
                if points:
                    label = f"{name.split('-')[0]} to step {records[0]['steps']}"
                    label += f" {where}" if where else ""
                    ax.plot(*zip(*points), "o-", label=label)
        hs = sorted({c["size_mm"] for c in result["records"]})
        if title.endswith("width at half height") and hs:
            facets = {c["size_mm"]: c["contact_facet_mm"] for c in result["records"]}
            ax.plot(hs, hs, "k--", lw=0.8, label="h")
            ax.plot(hs, [facets[h] for h in hs], "k:", lw=0.8, label="contact facet")
        if title.startswith("smallest contact area") and hs:
            areas = {c["size_mm"]: c["facet_area_mm2"] for c in result["records"]}
            ax.plot(hs, [areas[h] for h in hs], "k:", lw=0.8, label="one contact facet")
        ax.set(xscale="log", xlabel="h (mm)", ylabel=unit, title=title)
        ax.set_xticks(hs, [f"{h:g}" for h in hs])
        ax.minorticks_off()
        ax.title.set_fontsize(9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(results: pathlib.Path) -> None:
    """The table and plot of every record there is, to nodal-meshes.{json,md,png}."""
    records, common = [], []
    for name in RUNS:
        found = [
            (RECORDS / f"{name}-nodal-h{size_mm:g}", size_mm)
            for size_mm, _ in LEVELS
            if _whole_steps(RECORDS / f"{name}-nodal-h{size_mm:g}")
        ]
        records += [measure(record, size_mm) for record, size_mm in found]
        # The meshes compared at the same time: the last step all of them have.
        step = min((max(_whole_steps(record)) for record, _ in found), default=None)
        common += [measure(record, size_mm, step) for record, size_mm in found]
    result = {"code": code_version(), "records": records, "common": common}
    (results / "nodal-meshes.json").write_text(json.dumps(result, indent=1) + "\n")
    (results / "nodal-meshes.md").write_text(markdown(result))
    plot(results / "nodal-meshes.png", result)
    print(markdown(result), flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--runs", nargs="+", choices=RUNS, default=list(RUNS))
    sizes = [h for h, _ in LEVELS]
    parser.add_argument("--levels", nargs="+", type=float, choices=sizes, default=sizes)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/nodal-meshes"))
    parser.add_argument("--report-only", action="store_true", help="run nothing: the table")
    parser.add_argument(
        "--profiles-only",
        action="store_true",
        help="run nothing: measure the whole steps in --out again at PROFILE_SAMPLES",
    )
    args = parser.parse_args(argv)
    comm = MPI.COMM_WORLD
    if not args.report_only:
        for name in args.runs:
            for size_mm, facets in LEVELS:
                if size_mm not in args.levels:
                    continue
                if args.profiles_only:
                    config = configured(name, size_mm, facets)
                    folder, record = args.out / config.name, RECORDS / config.name
                    fine_profiles(config, folder, record, comm)
                else:
                    grow(name, size_mm, facets, args.out, comm)
    if comm.rank == 0:
        report(HERE / "results")


if __name__ == "__main__":
    stoppable(main, "nodal_meshes")
