"""The joint kinds table (models/kinds.py): every entry builds, and a joint is
refused a kind that has no entry and an angle its kind does not move in."""

import dataclasses

import numpy as np
import pytest

import models
from models.kinds import ANGLES, HINGE, KINDS
from models.layout import first_touch, layout
from models.tags import SURFACES_OF, Body

COARSE = models.MeshSize.level("coarse")


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", list(KINDS))
def test_every_kind_builds_its_frames_and_a_mesh(comm, name, dim):
    kind = KINDS[name]
    joint = models.Joint(kind=name, dim=dim, sagittal_deg=0.0, capsule=None, mesh=COARSE)
    frames = layout(joint)
    for body, shape in kind.shapes.items():
        assert frames[body].shape == shape.name
        assert frames[body].apex.shape == (dim,)
    # Aligned, the head is pressed straight onto the proximal body's apex.
    assert first_touch(joint).load_angle_deg == pytest.approx(0.0, abs=1e-9)
    jm = models.create_mesh(joint, comm)
    for body in (Body.PROXIMAL, Body.DISTAL):
        assert comm.allreduce(int(np.sum(jm.cell_tags.values == body))) > 0, body.name
        for surface in SURFACES_OF[body]:
            assert comm.allreduce(int(np.sum(jm.facet_tags.values == surface))) > 0, surface.name


def test_a_kind_without_an_entry_is_refused_naming_the_kinds():
    allowed = ", ".join(repr(k) for k in list(KINDS)[:-1]) + f" or {list(KINDS)[-1]!r}"
    with pytest.raises(models.ParameterError, match=rf"^kind = 'knee' .* allowed {allowed}$"):
        models.Joint(kind="knee")


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("name", list(KINDS))
def test_only_the_angles_a_kind_moves_in_are_allowed(name, dim):
    kind = KINDS[name]
    for angle in ANGLES:
        if angle in kind.moves_in(dim):
            models.Joint(kind=name, dim=dim, **{angle: kind.limit_deg})
            with pytest.raises(models.ParameterError, match=rf"^{angle} = .* allowed \["):
                models.Joint(kind=name, dim=dim, **{angle: kind.limit_deg + 1.0})
        else:
            with pytest.raises(models.ParameterError, match=rf"^{angle} = 10.0 .* allowed 0 "):
                models.Joint(kind=name, dim=dim, **{angle: 10.0})
    assert "sagittal_deg" in kind.moves_in(2)  # the 2D model is the sagittal section
    assert ("frontal_deg" in kind.moves_in(3)) == (name == "ball_and_socket")


def test_a_new_kind_is_one_entry(monkeypatch):
    monkeypatch.setitem(KINDS, "stiff_hinge", dataclasses.replace(HINGE, limit_deg=30.0))
    joint = models.Joint(kind="stiff_hinge", sagittal_deg=30.0, capsule=None)
    hinge = models.hinge(angle_deg=30.0, capsule=None)
    for body, frame in layout(joint).items():
        np.testing.assert_array_equal(frame.apex, layout(hinge)[body].apex)
    with pytest.raises(models.ParameterError, match=r"^sagittal_deg = 31.0 .* allowed \[-30.0"):
        models.Joint(kind="stiff_hinge", sagittal_deg=31.0)
