"""benchmarks/midline.py: a 2D run against the midline section of the same 3D run.

The paper found its 2D models to predict "the same geometrical changes as a
midline longitudinal section of the 3D versions". Under biological growth
alone the model says why, to leading order: the growth strain e is isotropic
and depends on the position along the axis only, and the 2D section grows out
of its plane as in it (docs/model.md), so the slab and the cylinder both
follow the free growth u = int e. They part only by the stresses of e's
non-uniformity, which are those of a slender bar's axial temperature field:
an elastic strain of about R^2 e'' against the growth strain e, over the
cap's height R against the rudiment's length L for the displacement. The
bound below is that ratio, R^3 max|Cd''| / (L^3 mean Cd) from the density's
own polynomial (0.27 here), of the 3D change, plus the profiles' own noise
(the largest residual of their local circle fits), within 0.8 radii of the
midline (benchmarks/midline.py says why not further; measured: 1.8 um of a
29 um change, the bound 9 um). A 2D section that
grew otherwise than the 3D one (a wrong out-of-plane strain, a frame turned,
a profile of another plane) misses it by the whole change.
"""

import numpy as np
import pytest

from benchmarks.midline import WITHIN_RADIUS, compare, height_change
from growth.density import CUBIC
from runs import config as run_config
from runs.metrics import read_profile
from runs.simulate import run


def test_compare_sees_an_offset_and_only_the_shared_range():
    t = np.linspace(-0.5, 0.5, 51)
    wider = np.linspace(-0.8, 0.8, 81)
    same = compare(t, 3 * t**2, wider, 3 * wider**2)
    assert same["max_difference_um"] < 1e-3
    assert same["range_mm"] == pytest.approx([-0.5, 0.5])
    off = compare(t, 3 * t**2 + 2.0, wider, 3 * wider**2)
    assert off["max_difference_um"] == pytest.approx(2.0)
    assert off["rms_difference_um"] == pytest.approx(2.0)
    assert off["max_change_3d_um"] == pytest.approx(3 * 0.25, rel=1e-3)


def biological(dim: int):
    return run_config.parse(
        {
            "name": f"bio-{dim}d",
            "geometry": {"kind": "hinge", "dim": dim, "capsule": False, "mesh": "coarse"},
            "poses": {"45": {"sagittal_deg": 45.0}},
            "phases": [{"kind": "biological", "steps": 2}],
            "growth": {"integrator": "fixed", "substeps": 1},
        }
    )


def test_biological_growth_of_the_2d_section_is_the_3d_midline_section(comm, shared_tmp_path):
    runs = {dim: shared_tmp_path / f"bio-{dim}d" for dim in (2, 3)}
    for dim, folder in runs.items():
        run(biological(dim), folder, comm=comm)
    config = biological(3)
    R, L = config.joint.rudiment.radius_mm, config.joint.rudiment.length_mm
    xi = np.linspace(0.0, 1.0, 1001)
    cd = np.polynomial.polynomial.polyval(xi, CUBIC)
    curvature = np.abs(
        np.polynomial.polynomial.polyval(xi, np.polynomial.polynomial.polyder(CUBIC, 2))
    )
    incompatible = R**3 * curvature.max() / (L**3 * cd.mean())
    within = WITHIN_RADIUS * R
    for body in ("proximal", "distal"):
        measured = compare(
            *height_change(runs[2], 2, body), *height_change(runs[3], 2, body), within
        )
        change = measured["max_change_3d_um"]
        assert change > 10.0, body  # two steps of growth are there to compare
        noise = max(
            read_profile(folder, step)[body]["residual_um"].max()
            for folder in runs.values()
            for step in (0, 2)
        )
        assert measured["max_difference_um"] < incompatible * change + noise, body
