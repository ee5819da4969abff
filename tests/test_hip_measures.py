"""The hip's shape measures (runs/measures/hip.py) on triangulated surfaces whose
answers are known in closed form: a sphere and a spheroid (sphericity), a head in
a spherical cup (coverage), a cup reaching theta_c from its pole, and one whose
rim is tilted (depth and asymmetry)."""

import math

import numpy as np
import pytest
from scipy.special import j0

from runs.measures.hip import acetabular_depth, coverage, sphere_fit, sphericity

CENTRE = np.array([0.3, -0.2, 1.1])


def surface(radius, theta_max=lambda phi: math.pi, n_theta=80, n_phi=160, stretch=0.0):
    """Triangles of the surface r = radius (1 + stretch cos^2 theta) about CENTRE, over
    polar angles (from the pole -z) 0..theta_max(phi), phi the azimuth from +x."""
    phi = np.linspace(0, 2 * np.pi, n_phi + 1)
    s = np.linspace(0, 1, n_theta + 1)
    P, S = np.meshgrid(phi, s, indexing="ij")
    T = S * np.vectorize(theta_max)(P)
    r = radius * (1 + stretch * np.cos(T) ** 2)
    x = np.stack([r * np.sin(T) * np.cos(P), r * np.sin(T) * np.sin(P), -r * np.cos(T)], axis=-1)
    x = x + CENTRE
    a, b, c, d = x[:-1, :-1], x[1:, :-1], x[1:, 1:], x[:-1, 1:]
    triangles = np.concatenate([np.stack([a, b, c], axis=2), np.stack([a, c, d], axis=2)])
    triangles = triangles.reshape(-1, 3, 3)
    # The pole's degenerate triangles have no area.
    area = np.linalg.norm(
        np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1
    )
    return triangles[area > 1e-14]


def test_a_sphere_fits_its_own_points_from_any_part_of_it():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(200, 3))
    u[:, 2] = -np.abs(u[:, 2])  # a hemisphere only: the algebraic fit alone is biased there
    u /= np.linalg.norm(u, axis=1)[:, None]
    fit = sphere_fit(CENTRE + 0.7 * u)
    assert fit.radius_mm == pytest.approx(0.7, rel=1e-12)
    assert np.allclose(fit.centre, CENTRE, atol=1e-12)
    assert fit.rms_mm < 1e-12
    with pytest.raises(ValueError, match="4 points"):
        sphere_fit(u[:3])


def test_a_sphere_is_spherical_and_a_spheroid_is_not_by_its_closed_form():
    value, fit = sphericity(surface(0.5))
    assert value < 1e-12 and fit.radius_mm == pytest.approx(0.5, rel=1e-12)
    # r = R (1 + e cos^2 theta): the best sphere has R (1 + e / 3), and the RMS of
    # R e (cos^2 - 1/3) over the sphere is R e sqrt(1/5 - 1/9) = 0.298 R e.
    e = 0.02
    value, fit = sphericity(surface(0.5, stretch=e))
    assert value == pytest.approx(e * math.sqrt(4 / 45), rel=0.01)  # second order: 0.3 %
    assert fit.radius_mm == pytest.approx(0.5 * (1 + e / 3), rel=1e-3)


@pytest.mark.parametrize("theta_c_deg", [90.0, 120.0, 150.0])
def test_a_spherical_cup_covers_the_share_of_the_head_its_polar_angle_says(theta_c_deg):
    theta_c = math.radians(theta_c_deg)
    head = surface(0.5)
    cup = surface(0.55, theta_max=lambda phi: theta_c)
    share = coverage(head, cup, CENTRE)
    # A head facet counts whole or not at all: within half a row of facets (0.009).
    assert share == pytest.approx((1 - math.cos(theta_c)) / 2, abs=5e-3)


def test_a_cup_deeper_than_a_hemisphere_by_its_polar_angle():
    for theta_c_deg in (90.0, 130.0):
        theta_c = math.radians(theta_c_deg)
        cup = surface(0.55, theta_max=lambda phi: theta_c)
        measured = acetabular_depth(cup, pole=[0, 0, -1], side=[0, 1, 0])
        assert measured.depth_over_radius == pytest.approx(1 - math.cos(theta_c), abs=1e-9)
        assert abs(measured.asymmetry_deg) < 1e-6
        assert measured.fit.radius_mm == pytest.approx(0.55, rel=1e-9)


def test_a_cup_whose_rim_leans_is_deeper_on_the_side_it_leans_to():
    # The rim reaches theta_c + alpha cos(phi): the mean polar angle on the +x half
    # is theta_c + 2 alpha / pi, on the -x half theta_c - 2 alpha / pi; the rim's
    # mean height is R cos(theta_c) J0(alpha) along the pole.
    theta_c, alpha = math.radians(110.0), math.radians(15.0)
    cup = surface(0.55, theta_max=lambda phi: theta_c + alpha * math.cos(phi), n_phi=400)
    measured = acetabular_depth(cup, pole=[0, 0, -1], side=[1, 0, 0])
    assert measured.asymmetry_deg == pytest.approx(math.degrees(4 * alpha / math.pi), rel=1e-4)
    assert measured.depth_over_radius == pytest.approx(1 - math.cos(theta_c) * j0(alpha), abs=1e-9)
    other = acetabular_depth(cup, pole=[0, 0, -1], side=[0, 1, 0])
    assert abs(other.asymmetry_deg) < 0.05
