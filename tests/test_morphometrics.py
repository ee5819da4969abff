"""Shape numbers against closed forms: curvature of circles, flat plates, sizes."""

import numpy as np
import pytest

import models
from models import Body
from runs.morphometrics import midline_curvature, rudiment_shape


@pytest.mark.parametrize("radius", [0.3, 1.0, 4.0])
@pytest.mark.parametrize("sign", [1, -1])
def test_curvature_of_circular_arcs(radius, sign):
    """A convex arc (towards -axis) has curvature +1/R, a concave one -1/R,
    whatever the orientation of the axis; the circle fit is exact for them."""
    t = np.linspace(-0.6 * radius, 0.6 * radius, 41)
    s = sign * (radius - np.sqrt(radius**2 - t**2))
    angle = 0.7
    axis = np.array([np.sin(angle), np.cos(angle)])
    lateral = np.array([-axis[1], axis[0]])
    origin = np.array([0.3, -0.2])
    outline = origin + 1.5 * axis + np.outer(s, axis) + np.outer(t, lateral)
    assert midline_curvature(outline, origin, axis, 0.5 * radius) == pytest.approx(sign / radius, rel=1e-9)


def test_straight_outline_is_flat():
    t = np.linspace(-1, 1, 30)
    outline = np.column_stack([t, np.full_like(t, 0.1)])
    assert abs(midline_curvature(outline, np.array([0, 1.0]), np.array([0, 1.0]), 0.5)) < 1e-9


def test_too_few_points_is_an_error():
    outline = np.array([[0.0, 0.0], [0.1, 0.01], [5.0, 1.0], [-3.0, 2.0]])
    with pytest.raises(ValueError, match="half_width_mm"):
        midline_curvature(outline, np.zeros(2), np.array([0, 1.0]), 0.2)


@pytest.mark.parametrize("joint", [models.hinge(dim=2), models.hinge(dim=3, capsule=None),
                                   models.ball_and_socket(dim=2, sagittal_deg=40.0),
                                   models.ball_and_socket(dim=3, capsule=None)],
                         ids=["hinge-2d", "hinge-3d", "ball-2d", "ball-3d"])
def test_initial_shapes(comm, joint):
    """Hemispherical ends: curvature 1/R within 5 %; plate: flat; sizes exact."""
    jm = models.create_mesh(joint, comm)
    frames = models.layout(joint)
    R, L = joint.rudiment.radius_mm, joint.rudiment.length_mm
    for body, frame in frames.items():
        shape = rudiment_shape(jm.mesh, jm.cell_tags, jm.facet_tags, body, frame, 0.5 * R)
        if frame.shape == "plate":
            assert abs(shape.curvature_per_mm) < 1e-6
            assert shape.length_mm == pytest.approx(joint.plate.thickness_mm, rel=1e-6)
            assert shape.width_mm == pytest.approx(2 * joint.plate.radius_mm, rel=1e-6)
        else:
            assert shape.curvature_per_mm == pytest.approx(1 / R, rel=0.05)
            assert shape.length_mm == pytest.approx(L, rel=1e-3)
            assert shape.width_mm == pytest.approx(2 * R, rel=1e-3)
        # The proximal rudiment is symmetric about its axis.
        if body == Body.PROXIMAL:
            assert shape.posterior_epiphysis_mm3 == pytest.approx(shape.anterior_epiphysis_mm3, rel=0.05)
