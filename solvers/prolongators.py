"""GAMG's hierarchy shared by the poses of one shape, its coarse operators split into
the elastic part, kept, and the contact coupling's.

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
prolongators and the others turn them.

The coarse operators are formed with the contact coupling C, which changes from
pose to pose. But they are linear in the operator: P^T (K + C) P = P^T K P + P^T C P,
and the elastic part is the same in every pose of a shape (the identity above). GAMG
forms it with the aggregates (it aggregates K alone); a set-up then forms only P^T C
P, whose rows are the few contact dofs', down the levels, and adds it to the kept
P^T K P. On a ball and socket pose the Galerkin products of the whole operator were
most of the set-up's time (docs/pose-speed.md).
"""

from __future__ import annotations

from dataclasses import dataclass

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


def _galerkin(C: PETSc.Mat, P: PETSc.Mat) -> PETSc.Mat:
    """P^T C P, formed on the rows C has alone: the coupling's are the contact dofs', a
    few thousand of the finest level's hundreds of thousands, and PETSc's product of the
    whole P would cost as much as a product of the whole operator."""
    ai, _, _ = C.getValuesCSR()
    rows = C.getOwnershipRange()[0] + np.flatnonzero(np.diff(ai))
    comm = C.getComm()
    held = PETSc.IS().createGeneral(rows.astype(PETSc.IntType), comm=comm)
    lo, hi = P.getOwnershipRangeColumn()
    columns = PETSc.IS().createStride(hi - lo, lo, 1, comm=comm)
    P_held, C_held = P.createSubMatrix(held, columns), C.createSubMatrix(held, held)
    product = C_held.ptap(P_held)
    for obj in (held, columns, P_held, C_held):
        obj.destroy()
    return product


@dataclass
class Hierarchy:
    """A multigrid hierarchy formed from the operator without the contact coupling.

    Attributes:
        prolongators: coarsest first.
        elastic: the coarse operators of that operator, P^T K P level by level, coarsest
            first; None where the set-ups form the Galerkin products of the whole operator.
    """

    prolongators: list[PETSc.Mat]
    elastic: list[PETSc.Mat] | None = None

    def coarse_operators(self, coupling: PETSc.Mat) -> list[PETSc.Mat]:
        """The coarse operators of K + coupling, coarsest first (new matrices, the caller
        destroys them): the elastic ones plus the Galerkin products of `coupling`."""
        C, operators = coupling, []
        for P, E in zip(reversed(self.prolongators), reversed(self.elastic)):
            coarser = _galerkin(C, P)
            if C is not coupling:
                C.destroy()
            A = E.duplicate(copy=True)
            A.axpy(1.0, coarser, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            operators.append(A)
            C = coarser
        if C is not coupling:
            C.destroy()
        return operators[::-1]

    def copy(self) -> Hierarchy:
        """A copy of its own (new matrices), for another owner."""
        elastic = None if self.elastic is None else [E.duplicate(copy=True) for E in self.elastic]
        return Hierarchy([P.duplicate(copy=True) for P in self.prolongators], elastic)

    def turned(self, blocks: np.ndarray, block_size: int, R: np.ndarray) -> Hierarchy:
        """A copy for the pose whose distal rudiment (its owned node blocks `blocks`) is
        turned by R from this hierarchy's pose: only the finest prolongator changes."""
        *coarse, finest = self.prolongators
        elastic = None if self.elastic is None else [E.duplicate(copy=True) for E in self.elastic]
        prolongators = [P.duplicate(copy=True) for P in coarse]
        return Hierarchy([*prolongators, turned(finest, blocks, block_size, R)], elastic)

    def destroy(self) -> None:
        for M in [*self.prolongators, *(self.elastic or [])]:
            M.destroy()


class SharedHierarchy:
    """The hierarchy of the first pose of a shape that formed one, and that pose's
    distal rotation; the later poses of the shape take it turned into theirs.
    Call destroy() when the shape's poses are done."""

    def __init__(self):
        self._hierarchy: Hierarchy | None = None
        self._rotation: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return self._hierarchy is None

    def keep(self, hierarchy: Hierarchy | None, rotation: np.ndarray) -> None:
        """Keep `hierarchy` (taken over, not copied), formed in the pose whose distal
        rudiment is turned by `rotation` from the start pose. None keeps nothing."""
        if hierarchy is not None:
            self.destroy()
            self._hierarchy, self._rotation = hierarchy, np.asarray(rotation)

    def for_pose(self, rotation: np.ndarray, blocks: np.ndarray, block_size: int) -> Hierarchy:
        """The kept hierarchy for the pose turned by `rotation` from the start pose (new
        matrices, the caller destroys them); `blocks`: the distal rudiment's owned node
        blocks."""
        R = np.asarray(rotation) @ self._rotation.T
        return self._hierarchy.turned(blocks, block_size, R)

    def destroy(self) -> None:
        if self._hierarchy is not None:
            self._hierarchy.destroy()
        self._hierarchy, self._rotation = None, None
