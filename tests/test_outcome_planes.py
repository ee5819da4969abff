"""The 3D paralysis is judged on both midlines (runs/measures/outcomes.py): a
surface flattened in the sagittal section but not in the frontal one does not
count as flattened there. Rows made by hand: the judgement, not a run."""

import pytest

from runs.measures.outcomes import assess


def rows(**depths_um):
    """An initial and a final metrics row with the given final depths."""
    first = {k: "67.0" for k in depths_um}
    return [first, {k: str(v) for k, v in depths_um.items()}]


def test_the_frontal_midline_of_the_3d_paralysis_is_judged_on_its_own():
    bio = rows(
        proximal_depth_um=60.0,
        distal_depth_um=61.0,
        proximal_frontal_depth_um=62.0,
        distal_frontal_depth_um=63.0,
    )
    # Sagittal: flatter by 10 and 20 um; frontal: the distal 1 um more convex.
    paralysed = rows(
        proximal_depth_um=50.0,
        distal_depth_um=41.0,
        proximal_frontal_depth_um=50.0,
        distal_frontal_depth_um=64.0,
    )
    found = {
        o.statement: o
        for o in assess({"biological-3d": bio, "paralysis-3d-share80": paralysed}, 3, "-share80")
        if o.run == "paralysis-3d-share80"
    }
    sagittal = found["both surfaces flatter than biological-only"]
    frontal = found["both surfaces flatter than biological-only, frontal midline"]
    assert sagittal.margin == pytest.approx(10.0) and sagittal.holds
    assert frontal.margin == pytest.approx(-1.0) and not frontal.holds


def test_a_2d_paralysis_has_no_frontal_finding():
    bio = rows(proximal_depth_um=60.0, distal_depth_um=61.0)
    paralysed = rows(proximal_depth_um=50.0, distal_depth_um=41.0)
    found = assess({"biological-2d": bio, "paralysis-2d-share80": paralysed}, 2, "-share80")
    assert [o.statement for o in found if o.run == "paralysis-2d-share80"] == [
        "both surfaces flatter than biological-only"
    ]
