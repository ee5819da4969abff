"""The documentation: its result tables are the benchmarks' files, and every
file it links to is there."""

import pathlib
import re

import pytest

from benchmarks import docs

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
