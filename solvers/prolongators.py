"""GAMG's aggregation shared by the poses of one shape.

A 3D pose's preconditioner is smoothed-aggregation multigrid whose prolongators
are formed from the operator without the contact coupling (solvers/contact.py,
`aggregate_bodies_apart`); forming them (the strength graph, the aggregates,
the smoothed prolongators and the coarse operators they are made from) was a
fifth of a hinge pose (docs/pose-speed.md). The poses of one shape differ by the
distal rudiment's rigid turn alone: if R turns the first pose into this one, the
rudiment's stiffness here is R K R^T on each of its nodes' blocks, and with
P' = R P (R on those nodes' rows of the finest prolongator)

    P'^T (R K R^T) P' = P^T K P,

the first pose's coarse operators exactly. So the first pose of a shape keeps its
prolongators and the others turn them; each pose still forms its own Galerkin
coarse operators, which hold its own contact coupling.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc


def turned(P: PETSc.Mat, blocks: np.ndarray, block_size: int, R: np.ndarray) -> PETSc.Mat:
    """R P: the rows of P at the owned node blocks `blocks` turned by R, the others kept.

    Args:
        P: a prolongator onto a vector space of `block_size` components a node, its
            rows laid out as the space's owned dofs (block after block).
        blocks: local indices of the owned node blocks of the turned body.
        block_size: components a node (the mesh's dimension).
        R: (block_size, block_size) rotation.

    Returns:
        A new matrix; the caller destroys it.
    """
    n = P.getLocalSize()[0] // block_size
    start = P.getOwnershipRange()[0]
    rotation = np.repeat(np.eye(block_size)[None], n, axis=0)
    rotation[blocks] = R
    rows = np.arange(n * block_size)
    columns = start + block_size * (rows[:, None] // block_size) + np.arange(block_size)
    size = (P.getLocalSize()[0], P.getSize()[0])
    Rb = PETSc.Mat().createAIJ(
        (size, size),
        csr=(
            np.arange(0, n * block_size**2 + 1, block_size, dtype=PETSc.IntType),
            columns.astype(PETSc.IntType).ravel(),
            rotation.reshape(-1),
        ),
        comm=P.getComm(),
    )
    RP = Rb.matMult(P)
    Rb.destroy()
    return RP


class SharedProlongators:
    """The prolongators of the first pose of a shape that formed them, and that pose's
    distal rotation; the later poses of the shape take them turned into theirs.
    Call destroy() when the shape's poses are done."""

    def __init__(self):
        self._prolongators: list[PETSc.Mat] | None = None
        self._rotation: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return self._prolongators is None

    def keep(self, prolongators: list[PETSc.Mat] | None, rotation: np.ndarray) -> None:
        """Keep `prolongators` (coarsest first; taken over, not copied), formed in the pose
        whose distal rudiment is turned by `rotation` from the start pose. None keeps
        nothing."""
        if prolongators is not None:
            self.destroy()
            self._prolongators, self._rotation = prolongators, np.asarray(rotation)

    def for_pose(self, rotation: np.ndarray, blocks: np.ndarray, block_size: int) -> list:
        """The kept prolongators for the pose turned by `rotation` from the start pose
        (new matrices, the caller destroys them); `blocks`: the distal rudiment's owned
        node blocks."""
        R = np.asarray(rotation) @ self._rotation.T
        *coarse, finest = self._prolongators
        return [P.duplicate(copy=True) for P in coarse] + [turned(finest, blocks, block_size, R)]

    def destroy(self) -> None:
        for P in self._prolongators or []:
            P.destroy()
        self._prolongators, self._rotation = None, None
