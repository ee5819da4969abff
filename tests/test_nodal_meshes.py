"""benchmarks/nodal_meshes.py: how far each run goes, and its table."""

import math

import numpy as np
import pytest

from benchmarks.nodal_meshes import (
    FINE,
    FINE_MIN_STEPS,
    FULL_STEPS,
    PROFILE_SAMPLES,
    RECORDS,
    collapse_step,
    configured,
    facet_area_mm2,
    fine_profiles,
    markdown,
    measure,
    plot,
    steps_wanted,
)
from runs.metrics import read_profile
from runs.simulate import run
from tests.test_capsule import configuration


def rows(areas_by_step):
    """metrics rows: the initial one, then one sub-step a step with pose 45's area."""
    out = [{"step": "0", "pose_45_contact_area_mm2": ""}]
    out += [{"step": str(k), "pose_45_contact_area_mm2": str(a)} for k, a in areas_by_step]
    return out


def test_the_contact_collapses_where_its_area_falls_below_a_facets():
    h = 0.0625
    facet = math.sqrt(3) / 4 * h**2
    assert facet_area_mm2(h) == pytest.approx(facet)
    history = rows([(1, 10 * facet), (2, 2 * facet), (3, 0.5 * facet), (4, 0.1 * facet)])
    assert collapse_step(history, h) == 3
    assert collapse_step(rows([(1, 10 * facet)]), h) is None


def test_the_finest_mesh_goes_one_whole_step_past_the_collapse():
    h = 0.03125
    facet = facet_area_mm2(h)
    late = rows([(k, 10 * facet) for k in range(1, 5)] + [(5, 0.5 * facet)])
    assert steps_wanted(late, h, finest=True) == 6
    early = rows([(1, 0.5 * facet)])
    assert steps_wanted(early, h, finest=True) == FINE_MIN_STEPS
    assert steps_wanted(rows([(1, 10 * facet)]), h, finest=True) == FINE_MIN_STEPS
    assert steps_wanted(late, h, finest=False) == FULL_STEPS


def test_a_run_under_the_nodal_reading_names_its_mesh():
    config = configured("hinge-3d-share80", 0.125, 4)
    assert config.name == "hinge-3d-share80-nodal-h0.125"
    assert config.growth.law.stimulus_length_mm == 0.0
    assert (config.joint.mesh.size_mm, config.joint.mesh.contact_facets) == (0.125, 4)


def test_the_table_gives_each_feature_its_width_in_cells():
    record = {
        "record": "hinge-3d-share80-nodal-h0.125",
        "size_mm": 0.125,
        "steps": 10,
        "contact_facet_mm": 0.05,
        "collapse_step": None,
        "facet_area_mm2": 0.01,
        "smallest_contact_area_mm2": {"45": 0.02, "90": None},
        "largest_peak_compression_MPa": {"45": 0.1},
        "tallest_feature": {
            "distal_sagittal": {"height_um": 12.34, "width_mm": 0.25, "bounded": True},
            "proximal_frontal": {"error": "too short"},
        },
        "largest_growth_rate_per_step": 0.0123,
    }
    text = markdown({"code": "c", "records": [record]})
    row = "| hinge-3d-share80-nodal-h0.125 | 0.125 | 0.0500 | 10 | - | 2.00 | distal_sagittal "
    assert row + "| 12.3 | 0.2500 | 2.00 | 5.00 | 0.0123 |" in text
    assert "proximal_frontal" not in text


def test_a_record_measured_to_an_earlier_step_sees_only_the_steps_to_it(tmp_path):
    # The coarse hinge's record (10 steps) collapses in step 3: measured to step 2, as
    # it is beside a mesh whose run has gone no further, its contact never fell below
    # one facet's area and its profiles are step 2's.
    record = RECORDS / "hinge-3d-share80-nodal-h0.125"
    whole, early = measure(record, 0.125), measure(record, 0.125, step=2)
    assert (whole["steps"], whole["collapse_step"]) == (10, 3)
    assert (early["steps"], early["collapse_step"]) == (2, None)
    # Steps 1-2 are static: the dynamic poses have no area yet.
    early_areas = [a for a in early["smallest_contact_area_mm2"].values() if a is not None]
    assert len(early_areas) == 1 and early_areas[0] >= early["facet_area_mm2"]
    assert min(whole["smallest_contact_area_mm2"].values()) < whole["facet_area_mm2"]
    assert early["tallest_feature"] != whole["tallest_feature"]
    path = tmp_path / "nodal.png"
    plot(path, {"records": [whole], "common": [early]})
    assert path.stat().st_size > 0


def test_the_fine_profiles_hold_the_runs_own_at_every_tenth_point(comm, shared_tmp_path):
    """Each whole step measured again from its checkpoint at PROFILE_SAMPLES points:
    the same arc sampled ten times as densely, so every tenth point is one of the
    run's own 81 (the checkpoint is the mesh the run measured)."""
    assert (PROFILE_SAMPLES - 1) % 80 == 0
    config = configuration(capsule=False)
    folder, record = shared_tmp_path / "run", shared_tmp_path / "record"
    run(config, folder, comm=comm)
    fine_profiles(config, folder, record, comm)
    every = (PROFILE_SAMPLES - 1) // 80
    for step in (1, 2):
        own = read_profile(folder, step)
        fine = read_profile(record / FINE, step)
        assert set(fine) == set(own) == {"proximal", "distal"}
        for body, curve in own.items():
            assert len(fine[body]["h_mm"]) == PROFILE_SAMPLES
            for column in ("t_mm", "h_mm"):
                assert np.allclose(fine[body][column][::every], curve[column], rtol=0, atol=1e-9)
