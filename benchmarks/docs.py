"""Put the benchmarks' results into the docs, so that they cannot drift.

    env/run python3 benchmarks/docs.py            # rewrite the blocks and values
    env/run python3 benchmarks/docs.py --check    # exit 1 naming each stale page

Tables. Every block of a docs/*.md page between the lines

    <!-- results: NAME -->
    <!-- /results -->

holds benchmarks/results/NAME as that benchmark wrote it.

Numbers in the prose. Every inline span

    <!-- value: EXPR fmt=SPEC -->TEXT<!-- /value -->

holds EXPR, evaluated on the results files and formatted by Python's
format(x, SPEC) (`fmt=` is optional: `.4g` by default; a negative number is
written with the minus sign U+2212, as the pages' prose writes it). EXPR is
one reference to a number in a results file, or arithmetic on several
(+ - * /, parentheses, abs, min, max and number literals), e.g.

    <!-- value: convergence-3d-mesh.json#/summary/mesh_levels/numbers/x/values/0 -->6<!-- /value -->
    <!-- value: abs(A / B) fmt=.1f -->2.7<!-- /value -->   (A, B references)

A reference is FILE#PATH, FILE relative to benchmarks/results/ (sub-folders
allowed), PATH a list of steps each after a '/':
- in a .json file, a key of an object, an index of a list (negative from
  the end), or KEY=VALUE: the element of a list of objects whose KEY is
  VALUE (`/mesh_levels/case=h0.03125-n16-sub1/numbers/...`);
- in a .csv file, first the row (an index, negative from the end, or
  COLUMN=VALUE: the first row with that value), then the column's name
  (`hinge-3d-share80.csv#/-1/step`).
A step may hold %-escapes (%20 for a space, %2F for '/').

A benchmark that is run again rewrites its file; this command then rewrites
the page, and tests/test_docs.py fails while a page holds an older copy. A
block, value or reference whose file or path is missing raises an error that
names it.
"""

from __future__ import annotations

import argparse
import ast
import csv
import json
import operator
import pathlib
import re
import sys
import urllib.parse

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
BLOCK = re.compile(r"(<!-- results: (?P<name>[^ ]+) -->\n)(?P<body>.*?)(<!-- /results -->)", re.S)
VALUE = re.compile(
    r"(<!-- value: (?P<expr>.+?)(?: fmt=(?P<fmt>\S+))? -->)(?P<text>.*?)(<!-- /value -->)", re.S
)
REFERENCE = re.compile(r"(?P<file>\w[\w./-]*?\.(?:json|csv))#(?P<path>/[^\s(),]*)")
OPERATORS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
}
FUNCTIONS = {"abs": abs, "min": min, "max": max}


def _step(node, step: str, where: str):
    """One step of a JSON path into `node`."""
    step = urllib.parse.unquote(step)
    if isinstance(node, dict):
        if step not in node:
            raise KeyError(f"{where}: no key {step!r}")
        return node[step]
    if isinstance(node, list):
        if "=" in step:
            key, value = step.split("=", 1)
            for item in node:
                if isinstance(item, dict) and str(item.get(key)) == value:
                    return item
            raise KeyError(f"{where}: no element with {key} = {value!r}")
        try:
            return node[int(step)]
        except (ValueError, IndexError):
            raise KeyError(f"{where}: no element {step!r}") from None
    raise KeyError(f"{where}: {step!r} steps into a {type(node).__name__}")


def reference(file: str, path: str, results: pathlib.Path = RESULTS) -> float:
    """The number at `path` of the results file `file`.

    Raises:
        FileNotFoundError: the file is not in `results`.
        KeyError: naming the step of `path` that finds nothing.
    """
    where = f"{file}#{path}"
    target = results / file
    if not target.is_file():
        raise FileNotFoundError(f"value {where!r}: no {target}")
    steps = path.strip("/").split("/")
    if target.suffix == ".json":
        node = json.loads(target.read_text())
        for step in steps:
            node = _step(node, step, where)
    else:
        rows = list(csv.DictReader(target.read_text().splitlines()))
        if len(steps) != 2:
            raise KeyError(f"{where}: a .csv path is /ROW/COLUMN")
        row = _step(rows, steps[0], where)
        node = _step(row, steps[1], where)
    try:
        return float(node)
    except (TypeError, ValueError):
        raise KeyError(f"{where}: {node!r} is not a number") from None


def evaluate(expr: str, results: pathlib.Path = RESULTS) -> float:
    """The number `expr` (references and arithmetic) stands for."""
    names: dict[str, float] = {}

    def name(match: re.Match) -> str:
        key = f"_v{len(names)}"
        names[key] = reference(match["file"], match["path"], results)
        return key

    try:
        tree = ast.parse(REFERENCE.sub(name, expr).strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"value {expr!r}: not a reference or arithmetic") from None

    def value(node):
        if isinstance(node, ast.Expression):
            return value(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return node.value
        if isinstance(node, ast.Name) and node.id in names:
            return names[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in OPERATORS:
            return OPERATORS[type(node.op)](value(node.left), value(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in OPERATORS:
            return OPERATORS[type(node.op)](value(node.operand))
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in FUNCTIONS
            and not node.keywords
        ):
            return FUNCTIONS[node.func.id](*(value(a) for a in node.args))
        raise ValueError(f"value {expr!r}: {ast.dump(node)} is not a reference or arithmetic")

    return float(value(tree))


def formatted(x: float, fmt: str | None) -> str:
    """`x` as a page writes it: format(x, fmt), the minus sign U+2212."""
    text = format(x, fmt or ".4g")
    return text.replace("-", "\u2212") if text.startswith("-") else text


def filled(text: str, results: pathlib.Path = RESULTS) -> str:
    """`text` with every results block holding its file and every value its number.

    Raises:
        FileNotFoundError: naming a block or a value whose file is not in `results`.
        KeyError: naming a value whose path finds nothing.
    """

    def fill(match: re.Match) -> str:
        path = results / match["name"]
        if not path.is_file():
            raise FileNotFoundError(f"results block {match['name']!r}: no {path}")
        body = path.read_text()
        return match.group(1) + body + ("" if body.endswith("\n") else "\n") + match.group(4)

    def fill_value(match: re.Match) -> str:
        number = formatted(evaluate(match["expr"], results), match["fmt"])
        return match.group(1) + number + match.group(5)

    return VALUE.sub(fill_value, BLOCK.sub(fill, text))


def stale(docs: pathlib.Path = ROOT / "docs", results: pathlib.Path = RESULTS) -> list[str]:
    """The pages whose blocks or values differ from their files."""
    return [
        p.name for p in sorted(docs.glob("*.md")) if filled(p.read_text(), results) != p.read_text()
    ]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only say which pages are stale")
    args = parser.parse_args(argv)
    pages = stale()
    if args.check:
        for name in pages:
            print(f"docs/{name}: a block or value differs from benchmarks/results/", flush=True)
        return 1 if pages else 0
    for name in pages:
        path = ROOT / "docs" / name
        path.write_text(filled(path.read_text()))
        print(f"rewrote docs/{name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
