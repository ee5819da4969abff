"""The tallest feature of a profile (runs/measures/features.py) on profiles whose
feature is known: a Gaussian bump of height H and standard deviation sigma, laid
along the normal of a circular arc, stands H high and 2 sqrt(2 ln 2) sigma wide at
half height."""

import math

import numpy as np
import pytest

from runs.measures.features import tallest_feature

FWHM_PER_SIGMA = 2 * math.sqrt(2 * math.log(2))


def arc_with_bump(radius_mm, height_mm, sigma_mm, at_mm, concave=False, n=601, half_mm=0.45):
    """A circular arc about t = 0 (convex: centre below; concave: above), h outward,
    with a Gaussian bump of the given height (along the arc's outward normal, h > 0
    side) centred at arc length at_mm from the midline."""
    theta = np.linspace(-half_mm / radius_mm, half_mm / radius_mm, n)
    side = -1.0 if concave else 1.0
    # Points of the circle and their outward (+h) normals.
    t = radius_mm * np.sin(theta)
    h = side * radius_mm * np.cos(theta)
    normal = np.column_stack([side * np.sin(theta), np.cos(theta)])
    bump = height_mm * np.exp(-0.5 * ((radius_mm * theta - at_mm) / sigma_mm) ** 2)
    p = np.column_stack([t, h]) + bump[:, None] * normal
    return p[:, 0], p[:, 1]


@pytest.mark.parametrize("concave", [False, True])
@pytest.mark.parametrize("height_mm", [0.02, -0.01])
def test_a_gaussian_bump_is_measured_at_its_height_and_half_width(concave, height_mm):
    sigma = 0.03
    t, h = arc_with_bump(0.5, height_mm, sigma, at_mm=0.1, concave=concave)
    feature = tallest_feature(t, h)
    assert feature.bounded
    assert feature.height_um == pytest.approx(1e3 * height_mm, rel=0.03)
    assert feature.width_mm == pytest.approx(FWHM_PER_SIGMA * sigma, rel=0.03)
    assert feature.t_mm == pytest.approx(0.5 * math.sin(0.1 / 0.5), abs=0.005)


def test_the_width_follows_the_bump_not_the_sampling():
    """Twice and half the sampling density: the same width (the measure interpolates
    the half height between points)."""
    widths = [
        tallest_feature(*arc_with_bump(0.5, 0.02, 0.03, 0.1, n=n)).width_mm for n in (151, 1201)
    ]
    assert widths[0] == pytest.approx(widths[1], rel=0.03)


def test_a_plain_arc_has_no_feature_of_any_height():
    t, h = arc_with_bump(0.5, 0.0, 0.03, 0.1)
    assert abs(tallest_feature(t, h).height_um) < 1e-6


def test_a_feature_at_the_end_is_not_bounded():
    t, h = arc_with_bump(0.5, 0.02, 0.03, at_mm=0.45)
    assert not tallest_feature(t, h).bounded


def test_too_short_a_curve_is_refused():
    with pytest.raises(ValueError, match="more than 4 finite points"):
        tallest_feature([0.0, 0.1, 0.2, 0.3], [0.0, 0.01, 0.0, 0.01])
