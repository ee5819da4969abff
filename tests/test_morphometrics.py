"""Shape numbers of meshed joints against closed forms: profiles, sizes, epiphyses."""

import math

import pytest

import models
from models import Body
from runs.measures.morphometrics import rudiment_shape
from runs.measures.profiles import ProfileParameters

# The coarse test meshes hold too few articular nodes for the default fit window.
WIDE = ProfileParameters(fit_width_fraction=1.0)
# 3D at the default size takes long to mesh; the closed forms hold at 0.0625 mm.
MEDIUM = models.MeshSize(size_mm=0.0625, contact_facets=8)


@pytest.mark.parametrize(
    "joint",
    [
        models.hinge(dim=2),
        models.hinge(dim=3, capsule=None, mesh=MEDIUM),
        models.ball_and_socket(dim=2, sagittal_deg=40.0),
        models.ball_and_socket(dim=3, capsule=None, mesh=MEDIUM),
    ],
    ids=["hinge-2d", "hinge-3d", "ball-2d", "ball-3d"],
)
def test_initial_shapes(comm, joint):
    """Hemispherical ends: midline curvature 1/R and depth the sagitta across one
    radius within 5 %, in every plane; plate: flat; sizes exact."""
    jm = models.create_mesh(joint, comm)
    frames = models.layout(joint)
    R, L = joint.rudiment.radius_mm, joint.rudiment.length_mm
    sagitta_um = 1e3 * (R - math.sqrt(R**2 - R**2 / 4))
    for body, frame in frames.items():
        shape = rudiment_shape(jm.mesh, jm.cell_tags, jm.facet_tags, body, frame, R, WIDE)
        assert set(shape.profiles) == ({"sagittal", "frontal"} if joint.dim == 3 else {"sagittal"})
        for profile in shape.profiles.values():
            if frame.shape == "plate":
                assert abs(profile.midline_curvature_per_mm) < 1e-6
                assert abs(profile.midline_depth_um) < 1e-6
            else:
                assert profile.midline_curvature_per_mm == pytest.approx(1 / R, rel=0.05)
                assert profile.midline_depth_um == pytest.approx(sagitta_um, rel=0.05)
        if frame.shape == "plate":
            assert shape.length_mm == pytest.approx(joint.plate.thickness_mm, rel=1e-6)
            assert shape.width_mm == pytest.approx(2 * joint.plate.radius_mm, rel=1e-6)
        else:
            assert shape.length_mm == pytest.approx(L, rel=1e-3)
            assert shape.width_mm == pytest.approx(2 * R, rel=1e-3)
        # The proximal rudiment is symmetric about its axis.
        if body == Body.PROXIMAL:
            assert shape.posterior_epiphysis_mm3 == pytest.approx(
                shape.anterior_epiphysis_mm3, rel=0.05
            )
