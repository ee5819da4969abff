"""Ownership and work on one rank: each entity counted once, a failure on one rank
raised on all."""

import numpy as np
import pytest
from dolfinx import mesh as dmesh

from models.parallel import on_rank, owned, owned_tags


class Failed(RuntimeError):
    pass


def test_a_failure_on_one_rank_is_raised_on_every_rank(comm):
    def work():
        raise OSError("disk full")

    with pytest.raises(Failed, match=r"^writing the metrics: disk full$"):
        on_rank(comm, 0, work, Failed, "writing the metrics")
    comm.barrier()  # every rank got here: none was left waiting


def test_work_on_one_rank_returns_there_only(comm):
    result = on_rank(comm, comm.size - 1, lambda: 42, Failed, "answering")
    assert result == (42 if comm.rank == comm.size - 1 else None)


def test_owned_entities_count_once(comm):
    domain = dmesh.create_unit_square(comm, 6, 6, ghost_mode=dmesh.GhostMode.shared_facet)
    imap = domain.topology.index_map(2)
    local = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    assert comm.allreduce(len(owned(local, imap))) == 72
    tags = dmesh.meshtags(domain, 2, local, np.ones(len(local), dtype=np.int32))
    cells, values = owned_tags(tags, domain)
    assert comm.allreduce(len(cells)) == 72 and np.all(values == 1)
    # Unrolled dofs of a blocked space: the block size scales the bound.
    assert np.array_equal(
        owned(np.array([0, 2 * imap.size_local - 1, 2 * imap.size_local]), imap, 2),
        [0, 2 * imap.size_local - 1],
    )
