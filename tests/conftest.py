"""Shared fixtures. The suite runs twice: serially and under `mpirun -n 2`."""

import pathlib

import pytest
from mpi4py import MPI


@pytest.fixture
def comm():
    return MPI.COMM_WORLD


@pytest.fixture
def shared_tmp_path(tmp_path_factory):
    """A temporary folder that every rank sees under the same name."""
    comm = MPI.COMM_WORLD
    path = str(tmp_path_factory.mktemp("shared")) if comm.rank == 0 else None
    return pathlib.Path(comm.bcast(path, root=0))
