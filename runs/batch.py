"""Runs of a sweep: read back when finished, else run (or resumed).

A sweep (benchmarks/interpretations.py, benchmarks/sensitivity.py) changes an
option of a shipped run, which may then grow faster than the shipped sub-steps
allow: its sub-steps are then shortened to growth.max_strain_increment
(growth/integrator.py), and the sweep says how many a step it took.
"""

from __future__ import annotations

import pathlib
from collections import Counter

from mpi4py import MPI

from runs import checkpoint
from runs.config import RunConfig
from runs.metrics import read_metrics
from runs.simulate import run


def finished(folder: pathlib.Path, config: RunConfig) -> bool:
    """Whether `folder` holds a run of `config` that completed every step."""
    state = checkpoint.read_state(folder / "state.json")
    return state is not None and state["completed_steps"] == config.steps


def most_substeps(rows: list[dict]) -> int:
    """The most sub-steps any growth step of a run's metrics took."""
    counts = Counter(int(r["step"]) for r in rows if int(r["step"]) > 0)
    return max(counts.values(), default=0)


def run_or_read(config: RunConfig, folder: pathlib.Path, comm: MPI.Comm) -> tuple[list[dict], int]:
    """The run's metrics, and the most sub-steps a step of it took.

    Args:
        config: the run.
        folder: where it is, or goes (resumed when stopped part way).
        comm: the ranks.

    Returns:
        (the rows of metrics.csv, the most sub-steps of a step).

    Raises:
        RunError: from the run.
    """
    if finished(folder, config):
        rows = read_metrics(folder / "metrics.csv")
    else:
        rows = run(config, folder, resume=True, comm=comm)
    return rows, most_substeps(rows)
