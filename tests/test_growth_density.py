"""Chondrocyte density: the paper's cubic, its linear fit, and xi along a rudiment."""

import dolfinx
import numpy as np
import pytest

from growth.density import (
    CUBIC,
    DensityParameters,
    axial_coordinate,
    density,
    linear_fit,
    set_density,
)
from test_growth_meshes import SPACING, blocks

K = 11e-3


def test_cubic_is_the_papers_polynomial():
    xi = np.linspace(0, 1, 11)
    expected = K * (0.14 - 0.87 * xi + 4.40 * xi**2 - 2.66 * xi**3)
    assert np.allclose(density(xi, DensityParameters()), expected, rtol=1e-14, atol=0)
    assert density(1.0, DensityParameters()) == pytest.approx(K * 1.01, rel=1e-14)


def test_linear_fit_is_the_least_squares_line_on_the_unit_interval():
    a, b = linear_fit(CUBIC)
    # The residual of an L2 fit is orthogonal to 1 and xi: Gauss-Legendre is exact here.
    t, w = np.polynomial.legendre.leggauss(4)
    xi, w = (t + 1) / 2, w / 2
    residual = np.polynomial.polynomial.polyval(xi, CUBIC) - (a + b * xi)
    assert abs(w @ residual) < 1e-14 and abs(w @ (residual * xi)) < 1e-14
    # Hand computation: mean 0.50667, slope 12 int p (xi - 1/2) = 1.136.
    assert (a, b) == pytest.approx((0.50666667 - 1.136 / 2, 1.136), abs=1e-7)
    linear = density(xi, DensityParameters(density="linear"))
    assert np.allclose(linear, K * (a + b * xi), rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_xi_is_one_at_the_articular_end(comm, dim):
    """Two rudiments pointing at each other along x: the articular ends are the
    facing faces x = 1 (proximal) and x = SPACING (distal)."""
    mesh, tags = blocks(comm, dim, n=4)
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    cd = dolfinx.fem.Function(V)
    params = DensityParameters()
    rudiments = {
        1: ([1.0, 0.5, 0.5][:dim], [-1.0, 0, 0][:dim]),
        2: ([SPACING, 0.5, 0.5][:dim], [1.0, 0, 0][:dim]),
    }
    for body, (apex, axis) in rudiments.items():
        set_density(cd, tags, body, apex, axis, 1.0, params)
    x = V.tabulate_dof_coordinates()
    articular = np.isclose(x[:, 0], 1.0) | np.isclose(x[:, 0], SPACING)
    far = np.isclose(x[:, 0], 0.0) | np.isclose(x[:, 0], 1 + SPACING)
    assert np.allclose(cd.x.array[articular], K * 1.01, rtol=1e-13)
    assert np.allclose(cd.x.array[far], K * 0.14, rtol=1e-13)
    # Everywhere: the cubic of the distance from the facing faces.
    xi = np.where(x[:, 0] < SPACING - 0.25, x[:, 0], 1 + SPACING - x[:, 0])
    assert np.allclose(cd.x.array, density(xi, params), rtol=1e-13)


def test_xi_direction_is_a_parameter():
    points = np.array([[0.0, 0, 0], [0.25, 0, 0], [2.0, 0, 0], [-1.0, 0, 0]])
    articular = axial_coordinate(points, [0, 0], [1, 0], 2.0)
    far = axial_coordinate(points, [0, 0], [1, 0], 2.0, xi_one_at="far")
    assert np.allclose(articular, [1, 0.875, 0, 1]) and np.allclose(far, 1 - articular)


@pytest.mark.parametrize(
    "key, value, allowed",
    [
        ("k_per_step", -1.0, r"\(0.0, 1.0\]"),
        ("density", "quartic", "'cubic' or 'linear'"),
        ("xi_one_at", "middle", "'articular' or 'far'"),
    ],
)
def test_bad_parameters_are_named(key, value, allowed):
    with pytest.raises(ValueError, match=f"{key} = {value!r}.*{allowed}"):
        DensityParameters(**{key: value})
