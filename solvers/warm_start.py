"""What one contact solve leaves for the next solve of a nearby problem: its
displacement, its active set and its multipliers (a warm start).

A growing joint solves the same pose once a sub-step, on a mesh whose nodes
have moved a little and whose topology has not. Started from the last
solution, the active-set iterations begin with the set and the multipliers
they would otherwise take several passes to find (docs/contact-solver.md
gives the measured saving). A run checkpoints the state with each sub-step,
so a resumed run starts its poses from the numbers the uninterrupted run
used.

The state is named by the mesh's input node ids, not by the dof numbers of
one distribution: a displacement block dof by the sorted ids of the vertices
of the entity it sits on (a vertex, an edge), a contact row by its surface
pair and the sorted ids of its slave facet's vertices. It thus carries over
between meshes of one topology on any number of ranks, and is written as one
rank-independent file. A mesh of another topology (a remesh) must not be
given an old state: node ids of a new mesh name other nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import basix
import dolfinx
import numpy as np
from mpi4py import MPI

_FIELDS = ("dof_keys", "u", "row_keys", "active", "multiplier")


@dataclass
class ContactState:
    """A contact solve's end, by keys (module docstring); each rank holds what it owns,
    or, read from a file, all of it.

    dof_keys: (n, k) the key of each displacement block dof (None: the displacement
        is not kept, for elements with more than one dof on an entity).
    u: (n, gdim) its displacement, mm.
    row_keys: (m, fdim + 2) each contact row's pair index and slave facet vertex ids.
    active: (m, q) which of the row's points were in contact.
    multiplier: (m,) the row's augmented-Lagrangian multiplier, MPa.
    """

    dof_keys: np.ndarray | None
    u: np.ndarray | None
    row_keys: np.ndarray
    active: np.ndarray
    multiplier: np.ndarray


def block_dof_keys(V: dolfinx.fem.FunctionSpace) -> np.ndarray | None:
    """The key of each block dof of V (owned and ghosts): the sorted input ids of the
    vertices of the entity it sits on, padded with -1; None where an entity holds
    more than one dof (their order along it would follow the distribution)."""
    mesh = V.mesh
    layout = V.dofmap.dof_layout
    tdim = mesh.topology.dim
    topology = basix.topology(basix.CellType[mesh.topology.cell_name()])
    entities = [
        (d, i, layout.entity_dofs(d, i))
        for d in range(tdim + 1)
        for i in range(len(topology[d]))
        if layout.entity_dofs(d, i)
    ]
    if any(len(dofs) > 1 for _, _, dofs in entities):
        return None
    width = max(len(topology[d][i]) for d, i, _ in entities)
    vertex_ids = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)
    cell_vertices = vertex_ids[mesh.geometry.dofmap[:, : tdim + 1]]
    n_blocks = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
    keys = np.full((n_blocks, width), -1, dtype=np.int64)
    cells = V.dofmap.list
    for d, i, (k,) in entities:
        ids = np.sort(cell_vertices[:, topology[d][i]], axis=1)
        keys[cells[:, k], : ids.shape[1]] = ids
    return keys


def match(known: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """For each row of `wanted`, the index of the equal row of `known`, or -1."""
    if len(known) == 0 or len(wanted) == 0:
        return np.full(len(wanted), -1, dtype=np.int64)
    both = np.concatenate([known, wanted])
    _, inverse = np.unique(both, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    where = np.full(inverse.max() + 1, -1, dtype=np.int64)
    where[inverse[: len(known)]] = np.arange(len(known))
    return where[inverse[len(known) :]]


def gathered(state: ContactState, comm: MPI.Comm) -> ContactState:
    """Every rank's part of a state as one, on every rank (collective)."""

    def join(name):
        parts = comm.allgather(getattr(state, name))
        return None if parts[0] is None else np.concatenate(parts)

    return ContactState(**{name: join(name) for name in _FIELDS})


def to_arrays(states: dict[str, ContactState]) -> dict[str, np.ndarray]:
    """Whole states by pose name as named arrays, for one .npz file (runs/checkpoint.py)."""
    return {
        f"{name}/{field}": getattr(s, field)
        for name, s in states.items()
        for field in _FIELDS
        if getattr(s, field) is not None
    }


def from_arrays(arrays: dict[str, np.ndarray]) -> dict[str, ContactState]:
    """The states that `to_arrays` gave, by pose name."""
    names = sorted({key.rsplit("/", 1)[0] for key in arrays})
    return {name: ContactState(**{f: arrays.get(f"{name}/{f}") for f in _FIELDS}) for name in names}
