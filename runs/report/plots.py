"""The plots of a run's report (docs/report.md), with matplotlib: the outcome
measures and the force per pose against the growth step, and the sagittal
profiles of the articular surfaces, of one run or of several overlaid.

Every function takes rows as read from a run's CSV files (strings by
column; an empty cell is a value the step did not have) and returns a
runs.report.pictures.Picture.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from models.tags import RUDIMENTS
from runs.report.pictures import Picture

DPI = 100
BODIES = tuple(b.name.lower() for b in RUDIMENTS)
BODY_STYLES = dict(zip(BODIES, ("-", "--")))


def column(rows: list[dict], key: str) -> np.ndarray:
    """The values of one column as floats, NaN where a row has none."""
    return np.array([float(r[key]) if r.get(key) not in (None, "") else np.nan for r in rows])


def _time(rows: list[dict]) -> np.ndarray:
    return column(rows, "time_steps")


def _finish(fig: Figure, axes) -> Picture:
    for ax in np.ravel(axes):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return Picture.figure(fig, DPI)


def _epiphyseal_ratio(rows: list[dict], body: str) -> np.ndarray | None:
    """Posterior over anterior epiphyseal growth, (V_p / V_p0) / (V_a / V_a0);
    None where an epiphysis starts empty (a 2D distal shaft turned posteriorly)."""
    post, ant = column(rows, f"{body}_posterior_mm3"), column(rows, f"{body}_anterior_mm3")
    if not (post[0] > 0 and ant[0] > 0):
        return None
    return (post / post[0]) / (ant / ant[0])


def measures(runs: dict[str, list[dict]], dim: int) -> Picture:
    """Every outcome measure against the step, for each run (one colour a run,
    one line style a rudiment): the midline depth and curvature of each
    articular profile (3D: the frontal one too, dotted), the posterior over
    anterior epiphyseal growth and the biological share.

    Args:
        runs: metrics rows by run name.
        dim: the runs' dimension.
    """
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2)
    planes = ("", "_frontal") if dim == 3 else ("",)
    for k, (name, rows) in enumerate(runs.items()):
        colour = f"C{k % 10}"
        t = _time(rows)
        for body in BODIES:
            for plane in planes:
                style = ":" if plane else BODY_STYLES[body]
                label = f"{name} {body}{plane.replace('_', ' ')}"
                for ax, measure in zip(axes[0], ("depth_um", "curvature_per_mm")):
                    ax.plot(
                        t,
                        column(rows, f"{body}{plane}_{measure}"),
                        style,
                        color=colour,
                        label=label,
                        marker=".",
                        ms=3,
                    )
            ratio = _epiphyseal_ratio(rows, body)
            if ratio is not None:
                axes[1, 0].plot(t, ratio, BODY_STYLES[body], color=colour, label=f"{name} {body}")
            share = column(rows, f"{body}_biological_share")
            axes[1, 1].plot(
                t, share, BODY_STYLES[body], color=colour, label=f"{name} {body}", marker=".", ms=3
            )
    axes[0, 0].axhline(0.0, color="k", lw=0.5)
    titles = (
        ("midline depth (um), + convex", "midline curvature (1/mm), + convex"),
        ("posterior / anterior epiphyseal growth", "biological share of growth"),
    )
    for row, names in zip(axes, titles):
        for ax, title in zip(row, names):
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("growth step")
    return _finish(fig, axes)


def forces(rows: list[dict], poses: list[str]) -> Picture:
    """The contact force and the peak compression near the contact of each pose
    against the step (a pose is loaded only in the steps of its phases)."""
    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    t = _time(rows)
    for pose in poses:
        axes[0].plot(t, column(rows, f"pose_{pose}_force_mN"), "o-", ms=3, label=f"pose {pose}")
        axes[1].plot(
            t, 1e3 * column(rows, f"pose_{pose}_peak_contact_MPa"), "o-", ms=3, label=f"pose {pose}"
        )
    axes[0].set_title("contact force (mN)", fontsize=10)
    axes[1].set_title("peak compression -sigma_h near the contact (kPa)", fontsize=10)
    for ax in axes:
        ax.set_xlabel("growth step")
        ax.set_ylim(bottom=0)
    return _finish(fig, axes)


def profiles(curves: dict[str, list[dict]]) -> Picture:
    """Sagittal profiles of the articular surfaces overlaid: each rudiment's
    outward height h relative to its midline against the lateral t, and the
    local curvature along the arc.

    Args:
        curves: rows of profiles/step-NNNN.csv by label (a run and a step, say).
    """
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, len(BODIES), squeeze=False)
    for k, (label, rows) in enumerate(curves.items()):
        for j, body in enumerate(BODIES):
            mine = [r for r in rows if r["body"] == body and r["plane"] == "sagittal"]
            if not mine:
                continue
            arc, t, h = (column(mine, c) for c in ("arc_mm", "t_mm", "h_mm"))
            midline = np.interp(0.0, arc, h)
            axes[0, j].plot(t, 1e3 * (h - midline), color=f"C{k % 10}", label=label)
            axes[1, j].plot(arc, column(mine, "curvature_per_mm"), color=f"C{k % 10}", label=label)
    for j, body in enumerate(BODIES):
        axes[0, j].set_title(f"{body}: height below the midline (um)", fontsize=10)
        axes[0, j].set_xlabel("t (mm), lateral")
        axes[1, j].set_title(f"{body}: local curvature (1/mm), + convex", fontsize=10)
        axes[1, j].set_xlabel("arc from the midline (mm)")
    return _finish(fig, axes)


def summary(
    name: str, first: np.ndarray, last: np.ndarray, last_step: int, rows: list[dict]
) -> Picture:
    """The run at a glance (its report.png): the sagittal outline at step 0 and
    at its last step, and the midline depth of each joint surface step by step.

    Args:
        name: the run's.
        first, last: outline segments (n, 2, 2) of (x, z), runs.report.figures.outline_segments.
        last_step: the step of `last`.
        rows: the metrics rows.
    """
    from matplotlib.collections import LineCollection

    fig = Figure(figsize=(12, 5.5))
    shape, depth = fig.subplots(1, 2)
    for segments, colour, label in (
        (first, "0.6", "step 0"),
        (last, "tab:red", f"step {last_step}"),
    ):
        shape.add_collection(LineCollection(segments, colors=colour, linewidths=1.2, label=label))
    shape.autoscale()
    shape.set_aspect("equal")
    shape.set_xlabel("x (mm), + anterior")
    shape.set_ylabel("z (mm)")
    shape.set_title(f"{name}: sagittal section", fontsize=10)
    t = _time(rows)
    for body in BODIES:
        depth.plot(t, column(rows, f"{body}_depth_um"), "o" + BODY_STYLES[body], ms=3, label=body)
    depth.axhline(0.0, color="k", lw=0.5)
    depth.set_xlabel("growth step")
    depth.set_ylabel("midline depth of the joint surface across one radius (um), + convex")
    return _finish(fig, [shape, depth])
