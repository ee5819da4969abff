"""Put the benchmarks' result tables into the docs, so that they cannot drift.

    env/run python3 benchmarks/docs.py            # rewrite the blocks
    env/run python3 benchmarks/docs.py --check    # exit 1 naming each stale block

Every block of a docs/*.md page between the lines

    <!-- results: NAME -->
    <!-- /results -->

holds benchmarks/results/NAME as that benchmark wrote it. A benchmark that is
run again rewrites its file; this command then rewrites the page, and
tests/test_docs.py fails while a page holds an older copy.
"""

from __future__ import annotations

import argparse
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BLOCK = re.compile(r"(<!-- results: (?P<name>[^ ]+) -->\n)(?P<body>.*?)(<!-- /results -->)", re.S)


def filled(text: str, results: pathlib.Path = RESULTS) -> str:
    """`text` with every results block holding its file.

    Raises:
        FileNotFoundError: naming a block whose file is not in `results`.
    """

    def fill(match: re.Match) -> str:
        path = results / match["name"]
        if not path.is_file():
            raise FileNotFoundError(f"results block {match['name']!r}: no {path}")
        body = path.read_text()
        return match.group(1) + body + ("" if body.endswith("\n") else "\n") + match.group(4)

    return BLOCK.sub(fill, text)


def stale(docs: pathlib.Path = ROOT / "docs") -> list[str]:
    """The pages whose blocks differ from their files."""
    return [p.name for p in sorted(docs.glob("*.md")) if filled(p.read_text()) != p.read_text()]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only say which pages are stale")
    args = parser.parse_args(argv)
    pages = stale()
    if args.check:
        for name in pages:
            print(f"docs/{name}: a results block differs from benchmarks/results/", flush=True)
        return 1 if pages else 0
    for name in pages:
        path = ROOT / "docs" / name
        path.write_text(filled(path.read_text()))
        print(f"rewrote docs/{name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
