"""Runs of a sweep: read back when finished, else run (or resumed).

A sweep (benchmarks/interpretations.py, benchmarks/sensitivity.py) changes an
option of a shipped run, which may then grow faster than the shipped sub-steps
allow: its sub-steps are then shortened to growth.max_strain_increment
(growth/integrator.py), and the sweep says how many a step it took.

A study longer than a session keeps a record of each run it finishes in a
folder that is committed: <record>.csv (its metrics), <record>.toml (its
configuration) and <record>.versions.json (the code and stack that made it).
A run whose own folder is gone (a new machine, a cleaned `out`) is read back
from its record.
"""

from __future__ import annotations

import pathlib
import shutil
from collections import Counter

from mpi4py import MPI

from runs import checkpoint
from runs.config import RunConfig
from runs.metrics import read_metrics, write_metrics
from runs.simulate import run


def finished(folder: pathlib.Path, config: RunConfig) -> bool:
    """Whether `folder` holds a run of `config` that completed every step."""
    state = checkpoint.read_state(folder / "state.json")
    return state is not None and state["completed_steps"] == config.steps


def most_substeps(rows: list[dict]) -> int:
    """The most sub-steps any growth step of a run's metrics took."""
    counts = Counter(int(r["step"]) for r in rows if int(r["step"]) > 0)
    return max(counts.values(), default=0)


def read_record(record: pathlib.Path | None, comm: MPI.Comm) -> list[dict]:
    """A record's metrics rows, [] where there is none; read on rank 0 and sent to
    all, since rank 0 rewrites a record while the others might be reading it."""
    found = read_metrics(record) if record is not None and comm.rank == 0 else []
    return comm.bcast(found)


def keep_record(
    record: pathlib.Path, folder: pathlib.Path, rows: list[dict], comm: MPI.Comm
) -> None:
    """Write a run's metrics `rows` as `record` (.csv), with its folder's config.toml
    and versions.json beside it (.toml, .versions.json): what made the numbers, since
    the shipped defaults and the code may change. Rank 0 writes; every rank returns
    once the record is there."""
    if comm.rank == 0:
        record.parent.mkdir(parents=True, exist_ok=True)
        write_metrics(record, list(rows[0]), rows)
        for made, kept_as in (("config.toml", ".toml"), ("versions.json", ".versions.json")):
            if (folder / made).is_file():
                shutil.copyfile(folder / made, record.with_suffix(kept_as))
    comm.barrier()


def run_or_read(
    config: RunConfig, folder: pathlib.Path, comm: MPI.Comm, record: pathlib.Path | None = None
) -> tuple[list[dict], int]:
    """The run's metrics, and the most sub-steps a step of it took.

    Args:
        config: the run.
        folder: where it is, or goes (resumed when stopped part way).
        comm: the ranks.
        record: where its record is kept once it has finished (module docstring),
            and read back from when `folder` holds no finished run; None keeps none.

    Returns:
        (the rows of metrics.csv, the most sub-steps of a step).

    Raises:
        RunError: from the run.
    """
    kept = read_record(record, comm)
    if finished(folder, config):
        rows = read_metrics(folder / "metrics.csv")
    elif kept and int(kept[-1]["step"]) == config.steps:
        return kept, most_substeps(kept)
    else:
        rows = run(config, folder, resume=True, comm=comm)
    if record is not None and len(rows) > len(kept):
        keep_record(record, folder, rows, comm)
    return rows, most_substeps(rows)
