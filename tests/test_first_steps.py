"""benchmarks/first_steps.py: its variants read from the command line, and the shape
at the end of a study's steps against its reference."""

import pytest

from benchmarks.first_steps import end_of, parse_variant, table, varied
from models.validation import ParameterError
from runs.config import load


def test_a_variant_reads_numbers_as_numbers_and_words_as_words():
    name, values = parse_variant(["fixed-0.1", "integrator=fixed", "max_strain_increment=0.1"])
    assert name == "fixed-0.1"
    assert values == {"integrator": "fixed", "max_strain_increment": 0.1}
    with pytest.raises(SystemExit, match="tolerance"):
        parse_variant(["bad", "tolerance"])


def test_a_variant_sets_a_key_everywhere_or_for_a_kind_of_phase():
    base = load("hinge-2d")
    base = varied(base, {"static.integrator": "fixed", "static.substeps": 2})
    assert base.control_of_step(1).integrator == "fixed"
    assert base.control_of_step(3).integrator == "heun"
    everywhere = varied(base, {"integrator": "heun", "tolerance": 0.02})
    static, dynamic = everywhere.control_of_step(1), everywhere.control_of_step(3)
    assert (static.integrator, static.tolerance) == (dynamic.integrator, dynamic.tolerance)
    assert (static.substeps, dynamic.substeps) == (2, 4)  # a key the variant left alone
    with pytest.raises(ParameterError, match="growth.tolerance"):
        varied(base, {"dynamic.tolerance": -1.0})


def row(step, post, ant, curvature):
    return {
        "step": str(step),
        "proximal_posterior_mm3": str(post),
        "proximal_anterior_mm3": str(ant),
        "distal_curvature_per_mm": str(curvature),
        "distal_depth_um": "40",
        "pose_45_force_mN": "" if step == 0 else "0.46",
    }


def test_the_end_holds_the_growth_ratio_from_the_first_row_and_the_last_force():
    rows = [row(0, 1.0, 2.0, 2.0), row(1, 1.5, 2.5, 0.5)]
    end = end_of(rows)
    assert end["proximal_posterior_anterior"] == pytest.approx(1.5 / 1.25)
    assert end["distal_curvature_per_mm"] == 0.5 and end["pose_45_force_mN"] == 0.46
    reference = {
        "variant": "a",
        "substeps": 3,
        "rejected": 0,
        "wall_s": 10.0,
        "contact_s": 8.0,
        "end": end,
        "change": {k: 0.0 for k in end},
    }
    other = dict(reference, variant="b", change={k: 0.1 for k in end})
    text = table(
        {"config": "x", "steps": 1, "ranks": 2, "code": "c", "variants": [reference, other]}
    )
    assert "| b | 3 (0) |" in text and "(+0.1)" in text
