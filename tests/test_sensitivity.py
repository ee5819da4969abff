"""benchmarks/sensitivity.py's table keeps every analysis run so far: running one
(`--only capsule`, as docs/capsule.md says) replaces that analysis's section and
leaves the others as the results file had them, unless the sweep file has since
changed what they are."""

import json
import pathlib

from benchmarks import sensitivity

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
