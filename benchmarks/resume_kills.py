"""Kill a run at many points, resume it, and count the resumes that match exactly.

    env/run python3 benchmarks/resume_kills.py [--kills 20] [--ranks 1]

A coarse 2D hinge of six static steps (one sub-step each, the share set on the
first step) runs once uninterrupted. Then, `--kills` times, the same run starts
in a child process of its own (`python3 -m runs.simulate`, under `mpirun` for
more than one rank) and is sent SIGKILL at one of a grid of points: once its
state says k steps are done (k = 0 to 4 in turn), after a fraction 0, 1/4, 1/2
or 3/4 of the uninterrupted run's mean step (so inside the solve, the growth,
or the writing of step k + 1's files). A second child resumes it with
`--resume`, as a user would.
A resume matches when every number of its metrics.csv (less the timings) is
the uninterrupted run's digit for digit and every checkpoint mesh is the same
file byte for byte. The counts and each kill's point (the steps completed
when it struck) go to benchmarks/results/resume-kills.json and .md.

Run it alone on the machine: its kill points are times.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from runs.metrics import is_timing, read_metrics  # noqa: E402
from runs.provenance import code_version  # noqa: E402

CONFIG = """name = "killed"
[geometry]
kind = "hinge"
dim = 2
capsule = false
mesh = "coarse"
[poses]
45 = { sagittal_deg = 45.0 }
[[phases]]
kind = "static"
steps = 6
poses = ["45"]
[growth]
biological_share = 0.8
substeps = 1
max_strain_increment = 0.25
"""


def command(toml: pathlib.Path, out: pathlib.Path, ranks: int, resume: bool) -> list[str]:
    args = [sys.executable, "-m", "runs.simulate", str(toml), "--out", str(out)]
    args += ["--resume"] if resume else []
    return (["mpirun", "-n", str(ranks)] if ranks > 1 else []) + args


def numbers(folder: pathlib.Path) -> list[dict]:
    return [
        {k: v for k, v in row.items() if not is_timing(k)}
        for row in read_metrics(folder / "metrics.csv")
    ]


def meshes(folder: pathlib.Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "checkpoint").glob("step-*.msh"))}


def completed(folder: pathlib.Path, missing: int | None = None) -> int | None:
    """The steps the run's state says are done; `missing` where there is no state yet."""
    try:
        return json.loads((folder / "state.json").read_text())["completed_steps"]
    except (OSError, ValueError, KeyError):
        return missing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--ranks", type=int, default=1)
    parser.add_argument("--output", type=pathlib.Path, default=HERE / "results" / "resume-kills")
    args = parser.parse_args()

    work = pathlib.Path(tempfile.mkdtemp(prefix="resume-kills-"))
    toml = work / "killed.toml"
    toml.write_text(CONFIG)
    started = time.perf_counter()
    subprocess.run(command(toml, work / "whole", args.ranks, False), check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    duration = time.perf_counter() - started
    whole = work / "whole" / "killed"
    want_numbers, want_meshes = numbers(whole), meshes(whole)

    step_s = sum(float(r["wall_s"]) for r in read_metrics(whole / "metrics.csv")
                 if r["wall_s"]) / (len(want_numbers) - 1)
    kills = []
    for i in range(args.kills):
        out = work / f"kill-{i:02d}"
        after_steps, fraction = i % 5, (i // 5 % 4) / 4
        child = subprocess.Popen(command(toml, out, args.ranks, False), cwd=ROOT,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while child.poll() is None and completed(out / "killed", missing=-1) < after_steps:
            time.sleep(0.005)
        time.sleep(fraction * step_s)
        finished_first = child.poll() is not None
        child.send_signal(signal.SIGKILL)
        child.wait()
        struck_at = completed(out / "killed")
        subprocess.run(command(toml, out, args.ranks, True), check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL)
        got_numbers, got_meshes = numbers(out / "killed"), meshes(out / "killed")
        differing = sorted(
            {k for g, w in zip(got_numbers, want_numbers) for k in w if g.get(k) != w[k]}
        )
        kills.append(
            {
                "after_steps": after_steps,
                "after_fraction_of_a_step": fraction,
                "completed_steps_at_kill": struck_at,
                "ended_before_kill": finished_first,
                "numbers_match": got_numbers == want_numbers,
                "meshes_match": got_meshes == want_meshes,
                "differing_columns": differing,
            }
        )
        print(json.dumps(kills[-1]), flush=True)

    exact = sum(k["numbers_match"] and k["meshes_match"] for k in kills)
    result = {
        "code": code_version(),
        "ranks": args.ranks,
        "uninterrupted_s": duration,
        "mean_step_s": step_s,
        "kills": len(kills),
        "exact": exact,
        "per_kill": kills,
    }
    args.output.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [
        f"Resumes after SIGKILL (benchmarks/resume_kills.py, code {result['code']}, "
        f"{args.ranks} rank(s)): **{exact} of {len(kills)} match exactly** (every number of "
        "metrics.csv but the timings, and every checkpoint byte for byte).",
        "",
        f"Kill points: once k steps were done, after a fraction of the mean step "
        f"({step_s:.2f} s).",
        "",
        "| kill | k | fraction | steps done at the kill | numbers | meshes |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for i, k in enumerate(kills):
        lines.append(
            f"| {i} | {k['after_steps']} | {k['after_fraction_of_a_step']} | "
            f"{k['completed_steps_at_kill']} | "
            f"{'same' if k['numbers_match'] else 'differ: ' + ', '.join(k['differing_columns'])} | "
            f"{'same' if k['meshes_match'] else 'differ'} |"
        )
    args.output.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"{exact} of {len(kills)} resumes match exactly")
    return 0 if exact == len(kills) else 1


if __name__ == "__main__":
    raise SystemExit(main())
