"""benchmarks/results/ holds what is used, and nothing else.

A file there is used when
- a page cites it (`cited`): README.md or a docs/*.md page names it, by its path
  (`benchmarks/results/...`, a link or in code, `{a,b}`, `[optional]`, `<placeholder>`
  and `*` allowed; a folder's path cites all of it), by its bare name, or in a
  `<!-- results: NAME -->` block or a `<!-- value: NAME#... -->` span
  (benchmarks/docs.py);
- a script reads it back (`READ_BACKS`): a benchmark, runs/, the Makefile or a test;
- it is a record of a used table (`RECORDS`): the kept runs or the numbers a table
  is made from are used with the table.
The test fails naming every file nothing uses, and every citation on a page of a
results file or folder that is not there. It reads the pages as they are when it
runs, on every rank alike.
"""

from __future__ import annotations

import pathlib
import re

from benchmarks import docs

ROOT, RESULTS = docs.ROOT, docs.RESULTS
# The dimensions of benchmarks/convergence.py's and interpretations.py's studies (their
# RUNS and LOADED; not imported, which would import the whole simulator for two numbers).
DIMS = (2, 3)
# A path-like token: name characters, with {a,b} alternatives and [optional] parts.
TOKEN = re.compile(r"(?:[\w.\-/*<>]|\{[^}\s]*\}|\[[^\]\s]*\])+")
PREFIX = "benchmarks/results/"

# What scripts read back of benchmarks/results/, whatever the pages say:
# (glob pattern under benchmarks/results/, who reads it, why).
READ_BACKS = [
    (
        "nodal-meshes-runs/**",
        "benchmarks/nodal_meshes.py",
        "each run's record, kept as its steps finish and read back for the table",
    ),
    (
        "sensitivity-*-runs/**",
        "benchmarks/sensitivity.py",
        "each finished run's record, read back by a sweep whose `out` is gone",
    ),
    (
        "sensitivity-2d.json",
        "Makefile, runs/report, benchmarks/sensitivity.py, tests/test_sensitivity.py",
        "the report's table of the sensitivity analyses (make report --sensitivity); "
        "sensitivity.py keeps the analyses it does not run (--only) as this file has them",
    ),
    *(
        (
            f"convergence-{dim}d-runs/**",
            "benchmarks/convergence.py",
            "each finished run's metrics, read back by a study whose `out` is gone",
        )
        for dim in DIMS
    ),
    *(
        (
            f"interpretations-{dim}d-runs/**",
            "benchmarks/interpretations.py",
            "the kept runs of the default --stem, read back and not run again",
        )
        for dim in DIMS
    ),
    *(
        (
            f"interpretations-{dim}d.json",
            "benchmarks/interpretations.py",
            "the table written before: rows of runs not kept are carried on (†)",
        )
        for dim in DIMS
    ),
    ("simulation-*.json", "benchmarks/tables.py simulations", "the rows of simulations.md"),
    ("meshes.csv", "benchmarks/tables.py meshes", "the mesh gallery's summary, kept beside"),
    ("contact_*d_np*.json", "benchmarks/contact.py", "every run of it is a row of summary.md"),
]

# The records a table is made from, used with the table: (table's glob pattern, its
# records' patterns, with {stem} the table's name without its suffix, who makes it).
RECORDS = [
    *(
        (f"convergence-{dim}d*.md", [f"convergence-{dim}d-runs/**"], "benchmarks/convergence.py")
        for dim in DIMS
    ),
    ("interpretations-*.md", ["{stem}-runs/**", "{stem}.json"], "benchmarks/interpretations.py"),
    ("sensitivity-2d*.md", ["sensitivity-2d.json"], "benchmarks/sensitivity.py"),
    ("sensitivity-*.md", ["{stem}-runs/**"], "benchmarks/sensitivity.py"),
    ("simulations.md", ["simulation-*.json"], "benchmarks/tables.py"),
    ("meshes.md", ["meshes.csv"], "benchmarks/tables.py"),
    ("summary.md", ["contact_*d_np*.json"], "benchmarks/contact.py"),
    # Every benchmark writes a table's numbers beside it: the .json of its .md's stem.
    ("**/*.md", ["{stem}.json"], "every benchmark"),
]


def pages(root: pathlib.Path = ROOT) -> dict[str, str]:
    """The pages that cite results, by their path: README.md and docs/*.md."""
    paths = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    return {str(p.relative_to(root)): p.read_text() for p in paths}


def expand(token: str) -> list[str]:
    """Each name a token stands for: `poses.{md,json}` is poses.md and poses.json,
    `convergence-3d-mesh[-steps4].md` is convergence-3d-mesh.md and
    convergence-3d-mesh-steps4.md."""
    found = re.search(r"\{([^}]*)\}|\[([^\]]*)\]", token)
    if found is None:
        return [token]
    options = found[1].split(",") if found[1] is not None else ["", found[2]]
    head, tail = token[: found.start()], token[found.end() :]
    return [name for option in options for name in expand(head + option + tail)]


def block_names(text: str) -> list[str]:
    """The files the page's results blocks hold and its values read (benchmarks/docs.py:
    a value's expression may read several, FILE#PATH each)."""
    values = [
        ref["file"] for m in docs.VALUE.finditer(text) for ref in docs.REFERENCE.finditer(m["expr"])
    ]
    return [m["name"] for m in docs.BLOCK.finditer(text)] + values


def path_citations(text: str) -> list[tuple[str, str]]:
    """The page's `benchmarks/results/...` paths: (as written, its glob pattern under
    benchmarks/results/), one for each name it stands for; `<placeholder>` is any name.
    The bare folder, where the benchmarks write, cites no file."""
    found = []
    for token in TOKEN.findall(text):
        for path in expand(token.rstrip(".")) if PREFIX in token else []:
            name = path.split(PREFIX, 1)[1] if PREFIX in path else ""
            if name:
                found.append((PREFIX + name, re.sub(r"<[^>]*>", "*", name)))
    return found


def name_citations(text: str) -> list[str]:
    """The page's bare names, as glob patterns under benchmarks/results/: each token (a
    name matching no file names nothing), and an elided `...-tail` for any name
    ending in -tail."""
    found = []
    for token in TOKEN.findall(text):
        for name in expand(token.rstrip(".")):
            if name.startswith("...-"):
                found.append("*" + name[3:])
            elif name and not any(c in name for c in "*<>"):
                found.append(name)
    return found


def matches(pattern: str, results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """The files a glob pattern under `results` names; a folder names every file in it."""
    found = set()
    for path in results.glob(pattern.rstrip("/")):
        found |= {p for p in path.rglob("*") if p.is_file()} if path.is_dir() else {path}
    return found


def cited(texts: dict[str, str], results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """The files the pages cite: by block, by path or by bare name."""
    every, found = files(results), set()
    for text in texts.values():
        for name in block_names(text) + name_citations(text):
            found |= matches(name, results) if "*" in name else {results / name} & every
        for _, pattern in path_citations(text):
            found |= matches(pattern, results)
    return found


def read_back(results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """The files a script reads back (READ_BACKS)."""
    return {path for pattern, _, _ in READ_BACKS for path in matches(pattern, results)}


def records(tables: set[pathlib.Path], results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """The records of the used tables `tables` (RECORDS)."""
    found = set()
    for table, patterns, _ in RECORDS:
        for path in set(results.glob(table)) & tables:
            stem = str(path.relative_to(results).with_suffix(""))
            for pattern in patterns:
                found |= matches(pattern.format(stem=stem), results)
    return found


def files(results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """Every file in benchmarks/results/."""
    return {p for p in results.rglob("*") if p.is_file()}


def used(texts: dict[str, str], results: pathlib.Path = RESULTS) -> set[pathlib.Path]:
    """The files the pages `texts`, the scripts and the used tables use."""
    direct = cited(texts, results) | read_back(results)
    return direct | records(direct, results)


def missing(texts: dict[str, str], results: pathlib.Path = RESULTS) -> list[str]:
    """Each citation, as `page: name`, of a results file or folder that is not there."""
    out = []
    for page, text in texts.items():
        for name in block_names(text):
            if not (results / name).is_file():
                out.append(f"{page}: {name}")
        for written, pattern in path_citations(text):
            if not list(results.glob(pattern.rstrip("/"))):
                out.append(f"{page}: {written}")
    return sorted(set(out))


def test_every_results_file_is_used():
    unused = sorted(str(p.relative_to(ROOT)) for p in files() - used(pages()))
    assert unused == [], (
        f"{len(unused)} files in benchmarks/results/ that no page cites, no script reads "
        "back and no used table is made from (tests/test_results_used.py): delete them "
        "(git rm) or cite them:\n" + "\n".join(unused)
    )


def test_every_cited_results_file_is_there():
    absent = missing(pages())
    assert absent == [], "pages cite results that are not in benchmarks/results/:\n" + "\n".join(
        absent
    )


def test_the_citations_are_read_as_written(tmp_path):
    """The forms a page cites results in, each naming the files it stands for."""
    a, ab = "convergence-3d-mesh", "convergence-3d-mesh-steps4"
    for name in (f"{a}.md", f"{a}.json", f"{ab}.md", "contact_2d_np1.json", "d/e.csv"):
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("")
    for name in ("f-x-tail.csv", "g.json"):
        (tmp_path / name).write_text("")
    # Built, so that the tree itself names no absent file.
    absent = "benchmarks/results/no-such-table" + ".md"
    text = (
        f"`benchmarks/results/{a}.{{md,json}}`, [b](../benchmarks/results/{a}[-steps4].md), "
        "`benchmarks/results/contact_<dim>d_np1.json`, `benchmarks/results/d/`, `...-tail.csv`, "
        f"`benchmarks/results/`, `{absent}`\n"
        f"<!-- value: abs(g.json#/x / {a}.json#/y) fmt=.1f -->2<!-- /value -->\n"
    )
    page = "docs/results.md"
    assert used({page: text}, tmp_path) == files(tmp_path)
    assert missing({page: text}, tmp_path) == [f"{page}: {absent}"]
