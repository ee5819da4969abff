"""What each rank owns, and work done on one rank that every rank must hear about.

dolfinx numbers the entities (and dofs) a rank owns before its ghosts, so the
owned ones are those below the index map's local size: counting only those
counts each entity once, whatever the number of ranks.

Gmsh and the files of a run are handled on one rank while the others wait in
a collective call; an exception there would leave them waiting forever.
`on_rank` turns it into the same named error on every rank.
"""

from __future__ import annotations

from typing import Callable, TypeVar

import numpy as np
from mpi4py import MPI

T = TypeVar("T")


def owned(indices: np.ndarray, index_map, block_size: int = 1) -> np.ndarray:
    """The entries of `indices` (local entity numbers, or unrolled dofs with
    `block_size`) that this rank owns, in their order.

    Args:
        indices: local numbers.
        index_map: the dolfinx IndexMap they number.
        block_size: 1 for entities and blocked dofs; the block size for unrolled dofs.

    Returns:
        The owned subset of `indices`.
    """
    indices = np.asarray(indices)
    return indices[indices < index_map.size_local * block_size]


def owned_tags(meshtags, mesh) -> tuple[np.ndarray, np.ndarray]:
    """The owned entities of `meshtags` on `mesh`, and their values.

    Returns:
        (indices, values), each entity once over all ranks.
    """
    keep = meshtags.indices < mesh.topology.index_map(meshtags.dim).size_local
    return meshtags.indices[keep], meshtags.values[keep]


def on_rank(
    comm: MPI.Comm, rank: int, work: Callable[[], T], error: type[Exception], context: str
) -> T | None:
    """Call work() on `rank` only; if it raises, raise error(f"{context}: ...") on every rank.

    Collective: every rank of `comm` must call it, and may go on to a
    collective call that needs what `rank` did.

    Args:
        comm: the ranks that wait for `rank`.
        rank: where the work is done.
        work: what to do there.
        error: the exception type raised everywhere on failure (one taking a message).
        context: what was being done, to open the message.

    Returns:
        What work() returned, on `rank`; None elsewhere.
    """
    result, message, original = None, None, None
    if comm.rank == rank:
        try:
            result = work()
        except Exception as exc:  # any failure: the other ranks must hear of it
            original = exc
            message = f"{context}: {exc}" if str(exc) else f"{context}: {type(exc).__name__}"
    message = comm.bcast(message, root=rank)
    if message is not None:
        raise error(message) from original
    return result


# A stop asked for by a signal. Every rank hears the signal at its own moment, in
# the middle of different work; a rank that stopped there alone would leave the
# others waiting. So the handler only notes it, and the ranks stop together at the
# next stop point, a collective call between two pieces of work (an active-set
# pass, a sub-step), where nothing is half written. mpirun kills its ranks soon
# after it passes SIGTERM or SIGINT on, but passes SIGUSR1 and SIGUSR2 without
# killing them: env/run turns the first two into the second two.
STOP_SIGNALS = {"SIGTERM": "SIGTERM", "SIGINT": "SIGINT", "SIGUSR1": "SIGTERM", "SIGUSR2": "SIGINT"}
_asked: list[str] = []
_listening = False


class StopRequested(Exception):
    """A stop asked for by `signal` (its name), raised on every rank alike."""

    def __init__(self, signal: str):
        super().__init__(f"stopped on {signal}")
        self.signal = signal


def listen_for_stop() -> None:
    """Note the stop signals (STOP_SIGNALS) instead of dying of them, from now on
    (on every rank: stop_point is collective once any rank listens)."""
    import signal

    global _listening

    def note(signum, frame):
        _asked.append(STOP_SIGNALS[signal.Signals(signum).name])

    for name in STOP_SIGNALS:
        signal.signal(getattr(signal, name), note)
    _listening = True


def stop_listening() -> None:
    """Ignore the stop signals from now on: once the work has ended, a stop has
    nothing to stop (and Python's own end would otherwise die of one)."""
    import signal

    for name in STOP_SIGNALS:
        signal.signal(getattr(signal, name), signal.SIG_IGN)


def stop_point(comm: MPI.Comm) -> None:
    """Raise StopRequested on every rank if a stop was asked for on any (collective
    where listen_for_stop was called; nothing otherwise)."""
    if not _listening:
        return
    asked = comm.allgather(_asked[0] if _asked else None)
    signal = next((a for a in asked if a is not None), None)
    if signal is not None:
        raise StopRequested(signal)
