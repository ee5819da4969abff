"""The CSV files of a run: metrics.csv (one row a sub-step) and the articular
profiles, and the columns a row takes from the poses and the shape.

Floats are written to 10 significant digits; every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import pathlib

import numpy as np

import models
from models.ends import grown_frame
from models.tags import RUDIMENTS
from runs.atomic import write_text_atomically
from runs.config import RunConfig
from runs.measures.morphometrics import rudiment_shape
from runs.measures.profiles import ProfileParameters

TIMING = ("contact_s", "growth_s", "remesh_s", "output_s", "wall_s")


def is_timing(column: str) -> bool:
    """Whether a column of metrics.csv is a time (seconds), which no two runs share:
    the sub-step's parts and each pose's solve."""
    return column in TIMING or (column.startswith("pose_") and column.endswith("_solve_s"))


def columns(config: RunConfig) -> list[str]:
    """The columns of metrics.csv for `config`: per pose, per rudiment (and its
    frontal profile in 3D), then the growth, quality and timing columns."""
    cols = ["step", "substep", "time_steps", "phase"]
    for p in config.poses:
        cols += [
            f"pose_{p}_force_mN",
            f"pose_{p}_peak_compression_MPa",
            f"pose_{p}_peak_contact_MPa",
            f"pose_{p}_peak_support_MPa",
            f"pose_{p}_contact_area_mm2",
            f"pose_{p}_active_set_iterations",
            f"pose_{p}_krylov_iterations",
            f"pose_{p}_solve_s",
            f"pose_{p}_warm_start",
        ]
        if config.joint.capsule is not None:
            cols.append(f"pose_{p}_capsule_force_mN")
    for b in RUDIMENTS:
        n = b.name.lower()
        cols += [
            f"{n}_volume_mm3",
            f"{n}_length_mm",
            f"{n}_width_mm",
            f"{n}_posterior_mm3",
            f"{n}_anterior_mm3",
            f"{n}_biological_share",
        ]
        for prefix in [n] + ([f"{n}_frontal"] if config.joint.dim == 3 else []):
            cols += [
                f"{prefix}_curvature_per_mm",
                f"{prefix}_depth_um",
                f"{prefix}_fit_residual_um",
                f"{prefix}_fit_width_mm",
            ]
    stepping = ["dt_steps", "error_estimate", "rejected_substeps"]
    return cols + [
        "weight_per_MPa",
        "max_strain_increment",
        *stepping,
        "min_quality",
        "remeshed",
        *TIMING,
    ]


def _csv(fieldnames: list[str], rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fieldnames, restval="", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def write_metrics(path: pathlib.Path, cols: list[str], rows: list[dict]) -> None:
    """Write metrics.csv: `rows` under the columns `cols` (missing values empty)."""
    write_text_atomically(path, _csv(cols, rows))


def read_metrics(path: pathlib.Path) -> list[dict]:
    """The rows of metrics.csv as strings by column; none if there is no file."""
    path = pathlib.Path(path)
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_profile(folder: pathlib.Path, step: int, plane: str = "sagittal") -> dict:
    """{body: {column: array}} of one plane's articular profiles of a run's step
    (profiles/step-NNNN.csv, as write_profiles wrote it), in the order of the arc."""
    with open(pathlib.Path(folder) / "profiles" / f"step-{step:04d}.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["plane"] == plane]
    out = {}
    for body in dict.fromkeys(r["body"] for r in rows):
        mine = [r for r in rows if r["body"] == body]
        out[body] = {
            k: np.array([float(r[k]) for r in mine]) for k in mine[0] if k not in ("body", "plane")
        }
    return out


def write_profiles(path: pathlib.Path, rows: list[dict]) -> None:
    """One CSV of the articular profiles of one (sub-)step, for plotting; the
    columns are those of the first row."""
    write_text_atomically(path, _csv(list(rows[0]), rows))


def pose_columns(poses: dict, capsule: bool) -> dict:
    """The metrics.csv columns of a sub-step's poses (solvers.joint_pose.Pose by name)."""
    row = {}
    for name, p in poses.items():
        row.update(
            {
                f"pose_{name}_force_mN": p.force_mN,
                f"pose_{name}_peak_compression_MPa": p.peak_compression_MPa,
                f"pose_{name}_peak_contact_MPa": p.peak_contact_MPa,
                f"pose_{name}_peak_support_MPa": p.peak_support_MPa,
                f"pose_{name}_contact_area_mm2": p.contact_area_mm2,
                f"pose_{name}_active_set_iterations": p.active_set_iterations,
                f"pose_{name}_krylov_iterations": p.krylov_iterations,
                f"pose_{name}_solve_s": p.timings["solve_s"],
                f"pose_{name}_warm_start": int(p.warm),
            }
        )
        if capsule:
            row[f"pose_{name}_capsule_force_mN"] = p.capsule_force_mN
    return row


def shape_columns(
    jm: models.JointMesh,
    frames0: dict,
    radius0: float,
    params: ProfileParameters = ProfileParameters(),
) -> tuple[dict, list[dict]]:
    """The metrics of the joint's shape, and its articular profiles as CSV rows
    (collective); `params` the profiles' widths and samples."""
    row, profile_rows = {}, []
    for body in RUDIMENTS:
        frame = grown_frame(jm.mesh, jm.cell_tags, jm.facet_tags, body, frames0[body])
        shape = rudiment_shape(jm.mesh, jm.cell_tags, jm.facet_tags, body, frame, radius0, params)
        name = body.name.lower()
        row.update(
            {
                f"{name}_volume_mm3": shape.volume_mm3,
                f"{name}_length_mm": shape.length_mm,
                f"{name}_width_mm": shape.width_mm,
                f"{name}_posterior_mm3": shape.posterior_epiphysis_mm3,
                f"{name}_anterior_mm3": shape.anterior_epiphysis_mm3,
            }
        )
        for plane, profile in shape.profiles.items():
            prefix = name if plane == "sagittal" else f"{name}_{plane}"
            row.update(
                {
                    f"{prefix}_curvature_per_mm": profile.midline_curvature_per_mm,
                    f"{prefix}_depth_um": profile.midline_depth_um,
                    # To the picometre: a fit of an exact arc leaves a residual of round-off,
                    # whose last digits would follow the memory layout, not the shape.
                    f"{prefix}_fit_residual_um": round(profile.midline_residual_um, 6),
                    f"{prefix}_fit_width_mm": profile.midline_fit_width_mm,
                }
            )
            profile_rows += profile.rows(body=name, plane=plane)
    return row, profile_rows
