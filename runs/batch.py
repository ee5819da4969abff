"""Runs of a sweep: read back when finished, else run, with the sub-steps the guard asks.

A sweep (benchmarks/interpretations.py, benchmarks/sensitivity.py) changes an
option of a shipped run, which may then grow faster than the shipped sub-steps
allow (runs/simulate.py stops such a run at growth.max_strain_increment). Here
the run is then made again with the sub-steps the guard named: a study keeps
every run within the bound its convergence was shown for, and says where it
needed more. The stopped run is kept beside, renamed, never removed.
"""

from __future__ import annotations

import dataclasses
import pathlib
import re

from mpi4py import MPI

from runs import checkpoint
from runs.config import MAX_SUBSTEPS, RunConfig
from runs.metrics import read_metrics
from runs.simulate import GrowthIncrementError, run


def finished(folder: pathlib.Path, config: RunConfig) -> bool:
    """Whether `folder` holds a run of `config` that completed every step."""
    state = checkpoint.read_state(folder / "state.json")
    return state is not None and state["completed_steps"] == config.steps


def recorded_substeps(folder: pathlib.Path) -> int | None:
    """The sub-steps the run in `folder` was started with (its config.toml), or None."""
    recorded = folder / "config.toml"
    if not recorded.is_file():
        return None
    found = re.search(r"^#   growth\.substeps = (\d+)$", recorded.read_text(), re.MULTILINE)
    return int(found.group(1)) if found else None


def run_within_guard(
    config: RunConfig, folder: pathlib.Path, comm: MPI.Comm
) -> tuple[list[dict], int]:
    """The run's metrics, and the sub-steps it took.

    Args:
        config: the run.
        folder: where it is, or goes (resumed when stopped part way).
        comm: the ranks.

    Returns:
        (the rows of metrics.csv, growth.substeps of the run that finished).

    Raises:
        RunError: any stop but the growth-increment guard, or the guard past
            growth.substeps = MAX_SUBSTEPS.
    """
    n = recorded_substeps(folder)
    if n is not None and n != config.growth.substeps:
        # Raised by an earlier call: go on with what the folder's run was started with.
        config = dataclasses.replace(config, growth=dataclasses.replace(config.growth, substeps=n))
    while True:
        if finished(folder, config):
            return read_metrics(folder / "metrics.csv"), config.growth.substeps
        try:
            return run(config, folder, resume=True, comm=comm), config.growth.substeps
        except GrowthIncrementError as stop:
            n = config.growth.substeps
            if stop.substeps_needed > MAX_SUBSTEPS:
                raise
            if comm.rank == 0:
                folder.rename(folder.with_name(f"{folder.name}.stopped-substeps{n}"))
            comm.barrier()
            growth = dataclasses.replace(config.growth, substeps=stop.substeps_needed)
            config = dataclasses.replace(config, growth=growth)
