"""The documentation: its result tables are the benchmarks' files, and every
file it links to is there."""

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
