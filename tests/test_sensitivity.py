"""benchmarks/sensitivity.py's table keeps every analysis run so far: running one
(`--only capsule`, as docs/capsule.md says) replaces that analysis's section and
leaves the others as the results file had them, unless the sweep file has since
changed what they are."""

import json
import pathlib

import pytest

from benchmarks import sensitivity
from runs.config import ConfigError

RESULTS = pathlib.Path(sensitivity.__file__).parent / "results" / "sensitivity-2d.json"
SWEEPS = pathlib.Path(sensitivity.__file__).parents[1] / "runs" / "sensitivity" / "paper.toml"


def analysis(name: str, values: list) -> dict:
    return {
        "name": name,
        "statement": f"{name} changes little",
        "runs": ["hinge-2d-share80"],
        "reference": "biological-2d",
        "option": f"growth.{name}",
        "values": values,
        "judge": "similar",
    }


def test_one_analysis_run_replaces_its_section_only():
    a, b, c = analysis("a", [1, 2]), analysis("b", [1, 2]), analysis("c", [1, 2])
    before = [{**a, "holds": True}, {**b, "holds": True}, {**c, "holds": True}]
    fresh = [{**b, "holds": False}]
    table = sensitivity.merged([a, b, c], fresh, before)
    assert [(r["name"], r["holds"]) for r in table] == [("a", True), ("b", False), ("c", True)]


def test_an_analysis_changed_since_its_result_is_not_carried():
    """Its values changed in the sweep file: the old section would describe other
    runs, so it goes; an analysis never run has no section."""
    a, b = analysis("a", [1, 2]), analysis("b", [1, 2])
    before = [{**a, "holds": True}, {**b, "holds": True}]
    table = sensitivity.merged([analysis("a", [1, 3]), b, analysis("new", [0])], [], before)
    assert [r["name"] for r in table] == ["b"]


def test_the_committed_table_is_of_the_sweep_file_as_it_is():
    """Every analysis of runs/sensitivity/paper.toml has its section in the
    committed results, run as the file defines it today."""
    analyses = sensitivity.load_analyses(SWEEPS)
    table = sensitivity.merged(analyses, [], json.loads(RESULTS.read_text()))
    assert [r["name"] for r in table] == [a["name"] for a in analyses]


def test_each_section_names_the_code_its_runs_were_made_on(tmp_path):
    """A section carried on from an earlier results file shows its age: the commits
    of its runs' versions.json, or that they were not recorded."""
    (tmp_path / "versions.json").write_text(json.dumps({"code": "abc123", "mpi_ranks": 2}))
    assert sensitivity.run_code(tmp_path) == "abc123"
    a = analysis("a", [1, 2])
    effects = {"hinge_distal_depth_change_um": (0.1, "um")}
    per_value = [
        {"value": v, "effects": effects, "verdicts": {}, "substeps": {"x": 1}, "code": code}
        for v, code in ((1, {"x": "abc123", "y": "abc123"}), (2, {"x": "def456"}))
    ]
    fresh = {**a, "per_value": per_value, "holds": True, "why": "w"}
    assert "Its runs' code: abc123, def456." in sensitivity.markdown([fresh])
    old = {**fresh, "per_value": [{k: v for k, v in p.items() if k != "code"} for p in per_value]}
    assert "Its runs' code: not recorded" in sensitivity.markdown([old])


def test_a_sweep_file_names_its_tables_and_keeps_each_analysis_to_one_dimension(tmp_path):
    """runs/sensitivity/stimulus-length-3d.toml is of 3D runs and names its own tables;
    an analysis that mixes 2D and 3D runs, or a results name that is a path, is
    refused naming the key."""
    three = SWEEPS.parent / "stimulus-length-3d.toml"
    assert sensitivity.results_name(three) == "sensitivity-3d-length"
    assert sensitivity.results_name(SWEEPS) == sensitivity.DEFAULT_RESULTS
    assert [sensitivity.dim_of(a) for a in sensitivity.load_analyses(three)] == [3]
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(
        '[[analysis]]\nname = "m"\nstatement = "s"\nruns = ["hinge-3d-share80"]\n'
        'reference = "biological-2d"\noption = "growth.density"\nvalues = ["cubic"]\n'
        'judge = "similar"\n'
    )
    with pytest.raises(ConfigError, match=r"analysis\[0\]\.runs.*one dimension"):
        sensitivity.load_analyses(mixed)
    bad = tmp_path / "bad.toml"
    bad.write_text('results = "../elsewhere"\n' + mixed.read_text())
    with pytest.raises(ConfigError, match="results"):
        sensitivity.results_name(bad)
