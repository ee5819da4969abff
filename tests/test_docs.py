"""The documentation: its result tables and the numbers its prose quotes are the
benchmarks' files, every file it links to is there, and its pages stay short."""

import pathlib
import re

import pytest

from benchmarks import docs, tables

ROOT = pathlib.Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", *ROOT.glob("docs/*.md"), *ROOT.glob("env/*.md")])
LINK = re.compile(r"\]\((?!https?://|#|mailto:)([^)#\s]+)")


def test_the_result_tables_are_the_benchmarks_files():
    assert docs.stale() == [], "run: env/run python3 benchmarks/docs.py"


def test_a_results_block_without_its_file_is_named(tmp_path):
    text = "a\n<!-- results: nothing.txt -->\nold\n<!-- /results -->\n"
    with pytest.raises(FileNotFoundError, match="'nothing.txt'"):
        docs.filled(text, tmp_path)
    (tmp_path / "nothing.txt").write_text("| new |")
    assert (
        docs.filled(text, tmp_path)
        == "a\n<!-- results: nothing.txt -->\n| new |\n<!-- /results -->\n"
    )


def test_a_stale_value_is_found_and_rewritten(tmp_path):
    """benchmarks/docs.py's inline values: a JSON path (keys, indices, KEY=VALUE
    selectors), a CSV row and column, arithmetic on several; a page whose value
    is older than its results file is stale until it is filled, and a value
    whose path finds nothing is named."""
    results = tmp_path / "results"
    (results / "runs").mkdir(parents=True)
    (results / "study.json").write_text(
        '{"levels": [{"case": "h0.1", "depth": -5.838}, {"case": "h0.05", "depth": -9.249}]}'
    )
    (results / "runs" / "hinge.csv").write_text("step,wall_s\n1,10.5\n2,20.25\n")
    ref = "study.json#/levels/case=h0.05/depth"
    page = (
        f"The plate ends at <!-- value: {ref} fmt=.1f -->-9.0<!-- /value --> um,\n"
        "<!-- value: abs(study.json#/levels/1/depth / study.json#/levels/0/depth) fmt=.2f -->"
        "1.58<!-- /value --> times the coarse one, in "
        "<!-- value: runs/hinge.csv#/-1/wall_s -->20.25<!-- /value --> s.\n"
    )
    docs_dir = tmp_path / "docs"
    docs_dir.mkdir()
    (docs_dir / "results.md").write_text(page)
    assert docs.stale(docs_dir, results) == ["results.md"]
    new = docs.filled(page, results)
    assert "-->\u22129.2<!-- /value --> um" in new
    assert "-->1.58<!-- /value -->" in new
    assert new.count("<!-- value: ") == 3 and new.count("<!-- /value -->") == 3
    (docs_dir / "results.md").write_text(new)
    assert docs.stale(docs_dir, results) == []
    (results / "study.json").write_text(
        '{"levels": [{"case": "h0.1", "depth": -5.838}, {"case": "h0.05", "depth": -9.31}]}'
    )
    assert docs.stale(docs_dir, results) == ["results.md"]
    with pytest.raises(KeyError, match="h0.025"):
        docs.filled("<!-- value: study.json#/levels/case=h0.025/depth -->1<!-- /value -->", results)
    with pytest.raises(FileNotFoundError, match="gone.json"):
        docs.filled("<!-- value: gone.json#/a -->1<!-- /value -->", results)


# The pages of docs/ when they were cut to what holds now (issue 42): together under
# 2500 lines. A page added since has a subject of its own, and the 400 lines only.
CUT_PAGES = (
    "README.md",
    "benchmarks.md",
    "capsule.md",
    "cluster.md",
    "contact-solver.md",
    "convergence-2d.md",
    "convergence-3d.md",
    "interpretations.md",
    "model.md",
    "report.md",
    "results.md",
    "sensitivity.md",
    "verification.md",
)


def test_every_page_is_short():
    """Every page of docs/ under 400 lines, and the pages cut to what holds now under
    2500 in all: a page says what holds now, not how it was found."""
    lines = {p.name: len(p.read_text().splitlines()) for p in ROOT.glob("docs/*.md")}
    assert {name: n for name, n in lines.items() if n >= 400} == {}
    assert sum(lines[name] for name in CUT_PAGES) < 2500, lines


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_linked_file_is_there(page):
    missing = [
        target for target in LINK.findall(page.read_text()) if not (page.parent / target).exists()
    ]
    assert missing == [], f"{page.relative_to(ROOT)} links to files that are not there"


def test_the_suite_table_reads_pytest_summaries(tmp_path):
    """benchmarks/tables.py suite: each pass's counts and minutes from pytest's own
    summary lines, in order, and their sum; a log without one is refused."""
    log = tmp_path / "ci.log"
    log.write_text(
        "tests/test_a.py ....\n"
        "=========== 401 passed, 11 skipped in 763.21s (0:12:43) ===========\n"
        "noise\n"
        "==== 393 passed, 16 skipped, 3 xfailed in 952.20s (0:15:52) ====\n"
    )
    text = tables.suite(log, "abc1234", tmp_path)
    assert (tmp_path / "suite.md").read_text() == text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    assert rows[1:] == [
        "| serial | 401 passed, 11 skipped | 12.7 min |",
        "| 2 ranks | 393 passed, 16 skipped, 3 xfailed | 15.9 min |",
        "| both | | 28.6 min |",
    ]
    log.write_text("no summary\n")
    with pytest.raises(SystemExit, match="no pytest summary line"):
        tables.suite(log, None, tmp_path)
