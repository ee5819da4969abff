"""Chondrocyte density along a rudiment's long axis (Giorgi et al. 2014, eq. 2).

The density is also the biological growth rate, eps_b = Cd(xi), per step.
xi is the normalised distance along the rudiment's long axis; by default
xi = 1 at the articular (joint) end, so that the density is highest at the
joint as the paper says (docs/model.md section 3, Decision).
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import numpy as np

from models.validation import check, choice, number, positive

# Heegaard et al. (1999), coefficients of xi^0 .. xi^3
CUBIC = (0.14, -0.87, 4.40, -2.66)


def linear_fit(coefficients) -> tuple[float, float]:
    """Coefficients (a, b) of the L2([0, 1]) best line a + b xi to a polynomial.

    Normal equations with the exact moments int_0^1 xi^n dxi = 1 / (n + 1).
    For the cubic this gives a < 0: the line is slightly negative at xi = 0.
    """
    rhs = [sum(c / (n + j + 1) for n, c in enumerate(coefficients)) for j in (0, 1)]
    a, b = np.linalg.solve([[1.0, 1.0 / 2], [1.0 / 2, 1.0 / 3]], rhs)
    return float(a), float(b)


PROFILES = {"cubic": CUBIC, "linear": linear_fit(CUBIC)}
XI_ONE_AT = ("articular", "far")


@dataclass(frozen=True)
class DensityParameters:
    """The chondrocyte density, read from the keys of [growth] of the same names.

    density: "cubic" (the paper's polynomial, Heegaard et al. 1999) or "linear"
        (the paper's linear fit: its least-squares line on [0, 1]).
    xi_one_at: where xi = 1 (the highest density): "articular" (the joint end)
        or "far" (the other end).
    k_per_step: the scale k of the density, the biological rate [1/step], in
        (0, 1]; the paper's "k = 11 x 10^3" has no unit and its expansion
        coefficient is not given, so the growth per step is a choice.
    """

    density: str = "cubic"
    xi_one_at: str = "articular"
    k_per_step: float = 11e-3

    def __post_init__(self):
        choice("density", self.density, tuple(PROFILES))
        choice("xi_one_at", self.xi_one_at, XI_ONE_AT)
        number("k_per_step", self.k_per_step, 0.0, 1.0, low_open=True)


def density(xi, params: DensityParameters) -> np.ndarray:
    """Cd(xi) = k p(xi) with p the chosen profile."""
    return params.k_per_step * np.polynomial.polynomial.polyval(xi, PROFILES[params.density])


def axial_coordinate(points, apex, axis, length: float, xi_one_at: str = "articular") -> np.ndarray:
    """xi in [0, 1] of points (n, 3) along a rudiment.

    apex: the articular tip; axis: unit vector from the apex away from the
    joint; length: apex to far end [mm]. Points beyond either end (the rim of
    a plate, round-off) take the end value, so xi stays in the fitted range.
    """
    positive("length", length)
    choice("xi_one_at", xi_one_at, XI_ONE_AT)
    # 2D callers may give (x, y); mesh points always carry three coordinates.
    apex, axis = (np.pad(np.asarray(v, float), (0, 3 - len(v))) for v in (apex, axis))
    check("axis", axis, abs(np.linalg.norm(axis) - 1) < 1e-8, "a unit vector")
    s = np.clip((np.asarray(points)[:, :3] - apex) @ axis / length, 0.0, 1.0)
    return 1.0 - s if xi_one_at == "articular" else s


def set_density(
    cd: dolfinx.fem.Function,
    cell_tags,
    body: int,
    apex,
    axis,
    length: float,
    params: DensityParameters,
) -> None:
    """Write Cd at the nodes of one rudiment (cells tagged body) into the P1 function cd.

    Nodes of other bodies are left as they are: the bodies share no nodes.
    """
    V = cd.function_space
    check(
        "cd element",
        V.element.basix_element.degree,
        V.element.basix_element.degree == 1 and V.dofmap.index_map_bs == 1,
        "a scalar P1 function",
    )
    V.mesh.topology.create_connectivity(cell_tags.dim, cell_tags.dim)
    dofs = dolfinx.fem.locate_dofs_topological(V, cell_tags.dim, cell_tags.find(body))
    xi = axial_coordinate(V.tabulate_dof_coordinates()[dofs], apex, axis, length, params.xi_one_at)
    cd.x.array[dofs] = density(xi, params)
    # Owned nodes all lie in owned cells; this fixes ghosts of untagged ghost cells.
    cd.x.scatter_forward()
