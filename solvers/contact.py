"""Frictionless contact of several bodies: coupling assembly and the active-set loop.

Per paired slave quadrature point q the linearised gap is
g_q(u) = g0_q + N_q . u, N_q = [phi_slave n, -phi_master n] on the dofs of
both facets. Each slave facet f (area A_f) carries one constraint, on its
points in contact: all its points where the facet is in the set (by default,
active_set "facets"), or those of its points that press (active_set "points").
With W_f the weight of those points, the facet's gap is their mean
G_f = G0_f + N_f . u and its force
A_f p_f, p_f = max(0, lambda_f - eps_f G_f): a penalty with augmented-
Lagrangian (Uzawa) multipliers lambda, so that the penetration shrinks with
the updates instead of with a larger, worse conditioned eps. The penalty
weighs the whole facet, not W_f: a facet touching with one point would
otherwise be a soft spring and its multiplier converge slowly. A facet is in
contact where lambda_f - eps_f G_f > 0 over all its points; in the set of
points, a point is where lambda_f - eps_f g_q > 0. With the active set fixed
the problem is linear:

    (K + sum_f A_f eps_f N_f^T N_f) u = sum_f A_f (lambda_f - eps_f G0_f) N_f^T.

p_f is the facet's force over its whole area; the contact area sums W_f.

Any number of bodies, in contact across any number of (slave, master) surface
pairs: each pair's facets are rows of their own (pairing.concatenate), so
each pair has its own points in the set and its own multipliers, and the set
settles pair by pair (a soft body's pressures, thousands of times smaller
than the rudiments', would otherwise never count). The penalty of a facet
scales with the harmonic mean of the two bodies' moduli (pairing.pair says
why: it follows the softer body). The bodies are held (u = 0) on any number
of surfaces, or on rollers (one component held), and displaced on one.

The active-set iterations come in two phases. First the penalty alone, with
loose linear solves (unsettled_rtol) warm-started from each other: these only
move the set, mostly shedding a ring of rim facets per iteration after the
first set overshoots. Once the set has settled the multiplier updates start,
by default still on loose solves (loose_multiplier_updates) until the
penetration is met, and an accurate solve ends; otherwise on accurate solves
alone. A set of points follows the path: a preconditioner that moves the loose
solves differently (another smoother; GAMG on another number of ranks) may
settle on a neighbouring set, within active_set_tolerance (docs/contact-solver.md
gives the measured spread); a set of facets settles on the one state of its
multipliers. One preconditioner, built for the first set, serves all of them.

dolfinx has no form for the coupling, so it is added to the assembled PETSc
matrix with global dof numbers. The union of the elastic sparsity and the
coupling of every candidate pair is built once per pairing; each active-set
iteration then only adds values into allocated entries.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import dolfinx
import numpy as np
from dolfinx import fem
from dolfinx.fem import petsc
from mpi4py import MPI
from petsc4py import PETSc

from models.parallel import owned, owned_tags, stop_point
from models.validation import check, choice, flag, is_whole, number, positive, whole
from solvers import linear, pairing, warm_start
from solvers.elasticity import Elasticity, dirichlet, displacement_space, rigid_body_modes
from solvers.prolongators import Hierarchy
from solvers.stress import HydrostaticStress
from solvers.warm_start import ContactState

# Gaps below this fraction of the load's size count as closed in the first active set.
_TOUCHING = 1e-9
# Multiplier updates from loose solves count as stalled where one leaves the penetration
# above this fraction of the last one's: what is left is taken to be the loose solves' own
# error, which a bound tighter than it (tests/test_contact.py) would wait on for ever.
_STALLED = 0.5


class ActiveSetError(RuntimeError):
    """The active set did not settle within max_active_set_iterations."""


@dataclass(frozen=True)
class ContactParameters:
    penalty_factor: float = 30.0  # eps = penalty_factor * E / h_slave_facet (pairing.pair)
    augmented_lagrangian: bool = True
    # Allowed penetration / |applied displacement|. The penalty turns a gap error G into a
    # pressure error eps G, eps = 30 E / h: at 2e-3 that moved sigma_h at some node of a
    # joint's pose by 0.7 % (2D) and 2.1 % (3D) of its peak; at 1e-4, by 0.001 %
    # (benchmarks/contact_tolerances.py, docs/contact-solver.md).
    penetration_rtol: float = 1e-4
    max_active_set_iterations: int = 30
    # Points at the rim of the contact zone, with pressure ~ 0, may flip state forever; the
    # set counts as settled when the points that change state carry at most this fraction
    # of the contact load (|pressure| x point weight, the would-be pressure of a joining one).
    active_set_tolerance: float = 0.002
    # Krylov tolerance of the first active-set iterations, with the penalty alone: they only
    # find which points press. Once that set has settled, the solves are to the linear
    # solver's own rtol, and the augmented-Lagrangian updates start.
    unsettled_rtol: float = 1e-5
    quadrature_degree: int = 4
    search_radius_mm: float = 0.3  # slave points farther than this from the master never pair
    displacement_degree: int = 2
    # The first active set: where the gap is closed once the loaded body has moved rigidly by
    # this fraction of the load (1/2 gives the Hertz radius in 3D). Start small: all points
    # that press join at once, but a facet sheds its points one solve at a time (in 2D,
    # 1/2 took 13-15 active-set iterations, 1/4 takes 4).
    initial_overlap_fraction: float = 0.25
    # Where a rank owns cells of two bodies, let GAMG aggregate the operator without the
    # contact coupling (ContactSolver._bodies_share_a_rank says why).
    aggregate_bodies_apart: bool = True
    # Update the augmented-Lagrangian multipliers from the loose solves too, once the set
    # has settled, and solve accurately once they meet penetration_rtol (then checked as
    # every solve is): one accurate solve where there were three. On the set of facets the
    # state of given multipliers is unique, so the loose path does not move where the solve
    # ends: a 3D pose's sigma_h 0.01 % of its peak from the accurate updates', in 0.8 of
    # their time (docs/pose-speed.md). On the set of points it moved the set's path.
    loose_multiplier_updates: bool = True
    # Take the first augmented-Lagrangian update from the loose solve that settled the set
    # (its penalty pressures), then solve accurately: one accurate solve fewer than from
    # zero multipliers. The multipliers' fixed point is the same; their start, and the
    # set's path from there, carry that solve's error (its preconditioner's, its ranks').
    first_update_loose: bool = False
    # Start a solve from the state a solve of a nearby problem left (solvers/warm_start.py):
    # the same pose a sub-step earlier. With the set of facets it ends where a cold solve
    # does: the 2D hinge-share80 grew the cold run's shape to 1e-3 in half its active-set
    # passes and 0.7 of its time (docs/contact-solver.md); a 3D pose a whole step later
    # takes about as many passes as cold. False starts every solve from the rigid guess.
    warm_start: bool = True
    # What the active set is made of. "facets": a facet is in contact, with all its points,
    # where its whole mean gap would press (lambda_f - eps_f G_f > 0): the problem of fixed
    # multipliers is convex, its state unique, so a solve settles where it would from any
    # start (a warm one included), in fewer passes (a 3D hinge run: 5.8 a pose against
    # 7.9). A contact zone within one facet is not seen: its points pass into the other
    # body (ContactResult.unseen_penetration_mm). "points": a facet holds its paired points
    # that press (they join singly, and leave only with their whole facet: singly they
    # cycled), its constraint the mean gap over them; a zone smaller than a facet still
    # presses, but a facet keeps points that no longer press, so the settled set follows
    # where the passes started (the rigid guess, or a warm start's last set).
    active_set: str = "facets"
    # With the set of facets, the deepest a paired point outside the settled set may lie in
    # the other body, as a fraction of |applied displacement|: past it the solve goes on
    # from its state on the set of points (ContactResult.on_points). A zone within one facet
    # let a coarse sphere pass 57 % into a block.
    max_point_penetration: float = 0.25
    # The poses of one shape solve on the multigrid prolongators the first of them formed,
    # turned with the distal rudiment into each pose (solvers/prolongators.py; where GAMG
    # aggregates the bodies apart): the aggregation is formed once a shape, not once a
    # pose. Read by the caller that solves the poses (growth/joint.py); False forms them
    # in every pose.
    share_prolongators: bool = True
    # Where the hierarchy is formed without the coupling (aggregate_bodies_apart, or
    # shared), form the coarse operators as the elastic operator's, kept from the
    # aggregation, plus the Galerkin products of the contact coupling alone
    # (solvers/prolongators.py): the same operators to round-off, for a fraction of the
    # products. False: every set-up forms P^T A P of the whole operator.
    elastic_coarse_operators: bool = True

    def __post_init__(self):
        positive("penalty_factor", self.penalty_factor)
        flag("augmented_lagrangian", self.augmented_lagrangian)
        number("penetration_rtol", self.penetration_rtol, 0.0, 1.0, low_open=True, high_open=True)
        whole("max_active_set_iterations", self.max_active_set_iterations, 1)
        number("active_set_tolerance", self.active_set_tolerance, 0.0, 1.0, high_open=True)
        number("unsettled_rtol", self.unsettled_rtol, 0.0, 1.0, low_open=True, high_open=True)
        whole("quadrature_degree", self.quadrature_degree, 1, 10)
        positive("search_radius_mm", self.search_radius_mm)
        choice("displacement_degree", self.displacement_degree, (1, 2, 3))
        number("initial_overlap_fraction", self.initial_overlap_fraction, 0.0, 1.0)
        flag("aggregate_bodies_apart", self.aggregate_bodies_apart)
        flag("loose_multiplier_updates", self.loose_multiplier_updates)
        flag("first_update_loose", self.first_update_loose)
        flag("warm_start", self.warm_start)
        flag("share_prolongators", self.share_prolongators)
        flag("elastic_coarse_operators", self.elastic_coarse_operators)
        choice("active_set", self.active_set, ("points", "facets"))
        number("max_point_penetration", self.max_point_penetration, 0.0, 1.0, low_open=True)
        # A set of points settles where it started: warm, it follows the last solve's set.
        check(
            "warm_start",
            self.warm_start,
            not (self.warm_start and self.active_set == "points"),
            'false with active_set = "points" (its settled set follows its start)',
        )


def multiplier_errors(
    G: np.ndarray, pressed: np.ndarray, flips: np.ndarray, multiplier: np.ndarray
) -> tuple[float, np.ndarray]:
    """How far this rank's augmented-Lagrangian multipliers are from converged.

    The multipliers have converged where every facet that holds one meets the
    penetration bound; a facet may also be held open, so both signs of its gap count.
    Facets whose points change state now, and facets that joined since the last
    update (no multiplier yet), carry the penalty's pressure alone: their error is the
    set's, and their whole load is weighed against active_set_tolerance with that of
    the points that change state. Without that, a rim facet that joins or sheds a
    point at each update (a 3D hinge pose: 0.04-0.09 % of the load) held the
    penetration above the bound for ever (docs/contact-solver.md).

    Args:
        G: each facet's mean gap over its points in contact [mm].
        pressed: the facets with points in contact.
        flips: (facets, points) the points whose state changes now.
        multiplier: each facet's multiplier [MPa].

    Returns:
        The largest |G| over the pressed facets that hold a multiplier and keep their
        points (0 if none), and the mask of the other pressed facets.
    """
    unsettled = pressed & (flips.any(axis=1) | (multiplier == 0.0))
    held = pressed & ~unsettled
    return float(np.max(np.abs(G[held]), initial=0.0)), unsettled


@dataclass
class ContactResult:
    u: fem.Function
    sigma_h: fem.Function
    contact_force: np.ndarray  # force on the slave bodies from the masters, summed over pairs, N
    reaction: np.ndarray  # force of the supports on all held surfaces (fixed and rollers), N
    contact_area_mm2: float  # of all pairs
    # |mean gap| of the facets that hold a multiplier (multiplier_errors; -gap without them)
    max_penetration_mm: float
    peak_pressure_mpa: float
    pressure_mpa: np.ndarray  # per facet row here (solver.pairs), < 0 on a leaving rim facet
    active_set_iterations: int
    krylov_iterations: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    dofs: int = 0
    active: np.ndarray = None  # final active set and multipliers, per facet row of this rank
    multiplier: np.ndarray = None
    touch_offset_mm: float = 0.0  # rigid approach the paired points still needed (solve_past_touch)
    pair_forces: np.ndarray = None  # (pairs, gdim): force on each pair's slave from its master, N
    pair_areas_mm2: np.ndarray = None  # (pairs,): contact area of each pair
    reactions: dict = field(default_factory=dict)  # {held tag: force of its support}, N
    load_force: np.ndarray = None  # force of the loading on the loaded surface, N
    state: ContactState = None  # this rank's part of the solve's end, for a warm start
    warm: bool = False  # whether the solve started from a given state
    # The largest -gap of a paired point outside the settled set: how deep a contact zone
    # that no constraint sees (on the set of facets, a zone within one facet) let the bodies
    # pass into each other. Points of a facet in the set may lie deeper or open, their mean
    # gap held.
    unseen_penetration_mm: float = 0.0
    # Whether a set of facets left a point deeper than max_point_penetration and the solve
    # went on from there on the set of points.
    on_points: bool = False


def _add_outer(A, dofs, N, scale, chunk=256):
    """A[dofs[f], dofs[f]] += scale[f] N[f] N[f]^T for every f (dofs, N (n, m), global dofs):
    per chunk of facets one call, the rows of its blocks as one CSR matrix whose row
    numbers repeat."""
    n, m = dofs.shape
    for lo in range(0, n, chunk):
        d, v = dofs[lo : lo + chunk].astype(PETSc.IntType), N[lo : lo + chunk]
        blocks = scale[lo : lo + chunk, None, None] * v[:, :, None] * v[:, None, :]
        rows = np.arange(0, blocks.size + 1, m, dtype=PETSc.IntType)
        A.setValuesIJV(
            rows,
            np.repeat(d, m, axis=0).ravel(),
            blocks.ravel(),
            addv=PETSc.InsertMode.ADD,
            rowmap=d.ravel(),
        )


def _outer_matrix(comm, sizes, dofs, N, scale):
    """The AIJ matrix of sizes `sizes` that is the sum of `_add_outer`'s blocks, with
    their sparsity alone."""
    pattern = PETSc.Mat().create(comm)
    pattern.setSizes(sizes)
    pattern.setType(PETSc.Mat.Type.PREALLOCATOR)
    pattern.setUp()
    _add_outer(pattern, dofs, np.zeros(dofs.shape), np.zeros(len(dofs)))
    pattern.assemble()
    C = PETSc.Mat().create(comm)
    C.setSizes(sizes)
    C.setType(PETSc.Mat.Type.AIJ)
    pattern.preallocatorPreallocate(C, fill=True)
    pattern.destroy()
    _add_outer(C, dofs, N, scale)
    C.assemble()
    return C


def _tags(key: str, tags) -> tuple[int, ...]:
    """One tag or several, as a tuple of ints; anything else is refused naming `key`."""
    many = tags if isinstance(tags, (tuple, list)) else (tags,)
    check(key, tags, len(many) > 0 and all(is_whole(t) for t in many), "a tag or a tuple of tags")
    return tuple(int(t) for t in many)


class ContactSolver:
    """Elastic bodies in one mesh, held on some surfaces, displaced on another,
    in frictionless contact across the given (slave tag, master tag) pairs. A master
    may be a tuple of tags, projected onto as one surface (say, a cap and its shaft).

    Args:
        mesh, cell_tags, facet_tags: the bodies and their surfaces.
        materials: {cell tag: Material} of the bodies in the mechanics; the
            cells of other bodies are held at zero.
        contact_pairs: [(slave tag, master tag or tags)], at least one; a body may
            take part in several pairs, as slave or as master.
        fixed_tag: the held surface (u = 0), or a tuple of them (say, the proximal
            rudiment's far end and the capsule's outer surface).
        loaded_tag: the surface whose displacement is imposed.
        parameters: the contact algorithm's.
        linear_parameters: the Krylov solver's.
        rollers: {surface tag: axis}: surfaces on rollers, held along one coordinate
            axis (u[axis] = 0) and free to slide along the others (a plane of
            symmetry, a confined side); none by default.

    Every body must be held, by a support or by contacts that press on it, or its
    linear systems are singular.

    Call destroy() when done: it frees the PETSc objects and the solver's options.
    """

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        cell_tags: dolfinx.mesh.MeshTags,
        facet_tags: dolfinx.mesh.MeshTags,
        materials: dict,
        contact_pairs: list,
        fixed_tag: int | tuple[int, ...],
        loaded_tag: int,
        parameters: ContactParameters = ContactParameters(),
        linear_parameters: linear.LinearSolverParameters = linear.LinearSolverParameters(),
        rollers: dict | None = None,
    ):
        t0 = time.perf_counter()
        self.parameters = parameters
        self.comm = mesh.comm
        self.V = displacement_space(mesh, parameters.displacement_degree)
        self.elasticity = Elasticity(self.V, cell_tags, materials)
        self.facet_tags, self.loaded_tag = facet_tags, loaded_tag
        self.fixed_tags = _tags("fixed_tag", fixed_tag)
        self.rollers = dict(rollers or {})
        self._check_surfaces(contact_pairs)
        self._supports = self._support_conditions()
        self.u = fem.Function(self.V, name="displacement")
        self._internal_force = self.elasticity.internal_force(self.u)
        self.stress = HydrostaticStress(self.elasticity, self.u)
        self.pairs = pairing.concatenate(
            [
                pairing.pair(
                    self.V,
                    facet_tags,
                    s,
                    m,
                    self.elasticity.young,
                    parameters.quadrature_degree,
                    parameters.search_radius_mm,
                    parameters.penalty_factor,
                )
                for s, m in contact_pairs
            ]
        )
        self.contact_pairs = list(contact_pairs)
        t1 = time.perf_counter()
        self.A = petsc.assemble_matrix(self.elasticity.a)
        self.A.assemble()
        self.K0 = self._with_coupling_pattern(self.A)
        self.K = self.K0.duplicate(copy=True)
        self.K.setOption(PETSc.Mat.Option.KEEP_NONZERO_PATTERN, True)
        self.K.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        self.nullspace, self._modes = rigid_body_modes(self.V)
        self.K.setNearNullSpace(self.nullspace)
        self.linear_parameters = linear_parameters
        self.ksp = linear.create_ksp(self.comm, self.K, linear_parameters, self.V)
        self._aggregate_apart = parameters.aggregate_bodies_apart and self._bodies_share_a_rank(
            cell_tags, materials
        )
        self._hierarchy: Hierarchy | None = None  # formed apart here, or given
        self.b = self.K.createVecLeft()
        self._gap_scatter, self._gap_index = self._scatter_for(self.pairs.dofs)
        self._dof_keys, self._dofs_named = None, False  # named by solve() for a warm start
        self._row_keys = np.column_stack([self.pairs.pair, self.pairs.vertex_ids])
        self._loaded_body_dofs = self._dofs_of_body_with(cell_tags, loaded_tag)
        self._idle_rows = self._rows_without_material(cell_tags, materials)
        self.setup_times = {"pairing_s": t1 - t0, "elastic_assembly_s": time.perf_counter() - t1}

    @property
    def loaded_body_blocks(self) -> np.ndarray:
        """Local indices of the owned node blocks of the loaded body (bodies)."""
        return self._loaded_body_dofs[self._loaded_body_dofs < self.V.dofmap.index_map.size_local]

    def use_hierarchy(self, hierarchy: Hierarchy) -> None:
        """Solve on this multigrid hierarchy (taken over, not copied: the solver destroys
        it) instead of forming one: that of another pose of the same shape, turned into
        this one (solvers/prolongators.py). Before the first solve."""
        self._hierarchy = hierarchy
        self._aggregate_apart = False  # the hierarchy's aggregation is formed already
        if hierarchy.elastic is None:
            self._new_ksp(self._hierarchy.prolongators)

    def hierarchy(self) -> Hierarchy | None:
        """A copy of the hierarchy this solver formed from the operator without the contact
        coupling (aggregate_bodies_apart) or was given, the caller's to destroy; None where
        the aggregation saw the coupling, or none was formed yet."""
        return None if self._hierarchy is None else self._hierarchy.copy()

    def _new_ksp(self, prolongators=None, coarse_operators=None):
        linear.destroy(self.ksp)
        self.ksp = linear.create_ksp(
            self.comm, self.K, self.linear_parameters, self.V, prolongators, coarse_operators
        )

    def destroy(self) -> None:
        """Free the PETSc objects and the solver's options now. Dropping the solver is
        not enough in parallel: petsc4py defers collective destruction, and a run that
        builds a solver per pose would grow by one solver's memory each time."""
        linear.destroy(self.ksp)
        for obj in (self.K, self.K0, self.A, self.b, self.nullspace, *self._gap_scatter):
            obj.destroy()
        if self._hierarchy is not None:
            self._hierarchy.destroy()
        self.stress.destroy()

    def _check_surfaces(self, contact_pairs):
        """Refuse an empty list of pairs, a roller axis outside the mesh's, a surface both
        fixed and on rollers, and a tag that marks no facet (a typo would hold nothing)."""
        gdim = self.V.mesh.geometry.dim
        check("contact_pairs", contact_pairs, len(contact_pairs) > 0, "at least one pair")
        for tag, axis in self.rollers.items():
            _tags("rollers", tag)
            whole(f"rollers[{tag}]", axis, 0, gdim - 1)
            check(f"rollers[{tag}]", axis, tag not in self.fixed_tags, "a tag not in fixed_tag")
        named = [("fixed_tag", t) for t in self.fixed_tags]
        named += [("rollers", t) for t in self.rollers] + [("loaded_tag", self.loaded_tag)]
        for k, (s, m) in enumerate(contact_pairs):
            named += [(f"contact_pairs[{k}]", t) for t in (*_tags("slave", s), *_tags("master", m))]
        counts = self.comm.allreduce(
            np.array([len(self.facet_tags.find(int(t))) for _, t in named]), op=MPI.SUM
        )
        for (key, tag), n in zip(named, counts):
            check(key, int(tag), n > 0, "a tag of some facet of the mesh")

    def _support_conditions(self):
        """{tag: condition} of the held surfaces: u = 0 on the fixed ones, u[axis] = 0 on
        rollers."""
        fdim = self.V.mesh.topology.dim - 1
        supports = {
            t: dirichlet(self.V, self.facet_tags, t, np.zeros(self.V.mesh.geometry.dim))
            for t in self.fixed_tags
        }
        for tag, axis in self.rollers.items():
            sub = self.V.sub(axis)
            dofs = fem.locate_dofs_topological(sub, fdim, self.facet_tags.find(int(tag)))
            supports[tag] = fem.dirichletbc(PETSc.ScalarType(0.0), dofs, sub)
        return supports

    def _with_coupling_pattern(self, A):
        """A copy of A whose sparsity also holds every candidate pair's coupling block."""
        dofs = self.pairs.dofs
        coupling = _outer_matrix(
            self.comm, A.getSizes(), dofs, np.zeros(dofs.shape), np.zeros(len(dofs))
        )
        K0 = A.duplicate(copy=True)
        K0.axpy(1.0, coupling, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        coupling.destroy()
        return K0

    def _bodies_share_a_rank(self, cell_tags, materials):
        """Whether some rank owns cells of two bodies. Smoothed aggregation there, on the
        operator with the contact coupling, forms aggregates across the interface, whose
        rigid modes tie both bodies together exactly where they press into each other:
        for the hinge at 45 degrees on 1 rank that took 299 Krylov iterations instead
        of 164 with aggregates formed without the coupling."""
        _, values = owned_tags(cell_tags, self.V.mesh)
        here = set(np.unique(values).tolist()) & {int(b) for b in materials}
        return self.comm.allreduce(len(here) > 1, op=MPI.LOR)

    def _prepare_preconditioner(self, bcs, active):
        """Make the next linear solve set its preconditioner up. Where bodies share a rank,
        GAMG first aggregates the operator without the coupling, once per solver (or per
        fresh start); each set-up then only forms the coarse operators, which hold it.
        Where every rank owns one body, aggregates cannot cross the interface, so the
        extra set-up is skipped (docs/contact-solver.md says what it saves)."""
        if self._aggregate_apart and self._hierarchy is None:
            self._assemble(np.zeros_like(active), np.zeros(len(self.pairs.penalty)))
            self._apply_dirichlet(bcs)
            if linear.keep_prolongators(self.ksp):
                split = self.parameters.elastic_coarse_operators
                self._hierarchy = Hierarchy(
                    linear.hierarchy(self.ksp), linear.coarse_operators(self.ksp) if split else None
                )
        if self._hierarchy is not None and self._hierarchy.elastic is not None:
            coupling = self._coupling(active, bcs)
            operators = self._hierarchy.coarse_operators(coupling)
            self._new_ksp(self._hierarchy.prolongators, operators)
            for M in (coupling, *operators):
                M.destroy()
        self.ksp.getPC().setReusePreconditioner(False)

    def _coupling(self, active, bcs):
        """The contact coupling alone (the penalty of the set `active`), held at the
        Dirichlet rows and columns as zero, in a matrix of its own sparsity."""
        W, _, N = self.pairs.restricted(active)
        dofs, N, scale = self._pressed(W, N)
        C = _outer_matrix(self.comm, self.K.getSizes(), dofs, N, scale)
        C.zeroRowsColumns(self._held_rows(bcs), 0.0)
        return C

    def _dofs_of_body_with(self, cell_tags, facet_tag):
        """Block dofs of the bodies (cell tags) that own the facets tagged facet_tag."""
        mesh = self.V.mesh
        tdim = mesh.topology.dim
        mesh.topology.create_connectivity(tdim - 1, tdim)
        f2c = mesh.topology.connectivity(tdim - 1, tdim)
        tag_of = dict(zip(cell_tags.indices, cell_tags.values))
        local = {int(tag_of[f2c.links(f)[0]]) for f in self.facet_tags.find(int(facet_tag))}
        bodies = set().union(*self.comm.allgather(local))
        cells = np.concatenate([cell_tags.find(b) for b in bodies] + [np.zeros(0, np.int32)])
        return np.unique(self.V.dofmap.list[cells])

    def _rows_without_material(self, cell_tags, materials):
        """Owned global rows of bodies left out of `materials` (say, the capsule when it is
        not modelled): they have no stiffness, so they are held at zero."""
        mesh = self.V.mesh
        n_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        with_material = np.concatenate([cell_tags.find(int(t)) for t in materials])
        idle = np.setdiff1d(np.arange(n_cells, dtype=np.int32), with_material)
        imap, bs = self.V.dofmap.index_map, self.V.dofmap.index_map_bs
        blocks = owned(np.unique(self.V.dofmap.list[idle]), imap)
        return (bs * imap.local_to_global(blocks)[:, None] + np.arange(bs)).ravel()

    def _rigid_guess(self, displacement, fraction):
        """u = fraction * displacement on the loaded body, 0 elsewhere."""
        self.u.x.array[:] = 0.0
        bs = self.V.dofmap.index_map_bs
        self.u.x.array.reshape(-1, bs)[self._loaded_body_dofs] = fraction * np.asarray(displacement)

    def _scatter_for(self, dofs):
        """Scatter from the global displacement vector to the dofs of all pairs."""
        unique, inverse = np.unique(dofs, return_inverse=True)
        index = PETSc.IS().createGeneral(unique.astype(PETSc.IntType), comm=PETSc.COMM_SELF)
        target = PETSc.Vec().createSeq(len(unique), comm=PETSc.COMM_SELF)
        scatter = PETSc.Scatter().create(self.u.x.petsc_vec, index, target, None)
        return (scatter, target), inverse.reshape(dofs.shape)

    def gaps(self) -> np.ndarray:
        """Gaps (facets, points) of the current displacement."""
        scatter, target = self._gap_scatter
        scatter.scatter(
            self.u.x.petsc_vec, target, addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD
        )
        u = (
            target.getArray(readonly=True)[self._gap_index]
            if self._gap_index.size
            else np.zeros(self.pairs.dofs.shape)
        )
        return self.pairs.gaps(u)

    def _pressed(self, W, N):
        """The coupling's terms of a set (its `pairs.restricted` W and N): the pressed
        facets' dofs, their constraint rows N and penalty scales (area * penalty)."""
        P = self.pairs
        pressed = np.flatnonzero(W > 0)
        scale = P.weights.sum(axis=1) * P.penalty
        return P.dofs[pressed], N[pressed], scale[pressed]

    def _assemble(self, active, multiplier):
        P = self.pairs
        W, G0, N = P.restricted(active)
        self.K0.copy(self.K, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        _add_outer(self.K, *self._pressed(W, N))
        self.K.assemble()
        self.b.set(0.0)
        pressed = np.flatnonzero(W > 0)
        area = P.weights.sum(axis=1)
        load = (area * (multiplier - P.penalty * G0))[pressed, None] * N[pressed]
        self.b.setValues(P.dofs[pressed].ravel(), load.ravel(), addv=PETSc.InsertMode.ADD)
        self.b.assemble()

    def _held_rows(self, bcs):
        """Owned global rows held by the Dirichlet conditions `bcs`, and those of bodies
        without material."""
        imap, bs = self.V.dofmap.index_map, self.V.dofmap.index_map_bs
        held = [self._idle_rows]
        for bc in bcs:
            dofs = self._owned(bc)
            held.append(bs * imap.local_to_global(dofs // bs) + dofs % bs)
        return np.unique(np.concatenate(held)).astype(PETSc.IntType)

    def _apply_dirichlet(self, bcs):
        """Clamp rows and columns of K at the Dirichlet dofs, lifting the load into b."""
        x = fem.Function(self.V)
        for bc in bcs:
            bc.set(x.x.array)
        self.K.zeroRowsColumns(self._held_rows(bcs), 1.0, x.x.petsc_vec, self.b)

    def solve(
        self,
        load_displacement_mm: np.ndarray,
        label: str = "",
        monitor: Callable | None = None,
        warm: ContactState | None = None,
    ) -> ContactResult:
        """Solve with `load_displacement_mm` (gdim vector) on the loaded surface.

        `label` names the load case in the errors raised when the active set does
        not settle within `max_active_set_iterations` (ActiveSetError) and when a
        linear solve stops short of its tolerance (linear.KrylovError). `monitor(iteration, krylov
        iterations, points changed, points active, gap error)` is called per iteration.
        `warm`, the whole state of a solve of a nearby problem on a mesh of the same
        topology, is where the solve starts (with parameters.warm_start).
        """
        p = self.parameters
        if p.warm_start and not self._dofs_named:
            # Named on the first solve that may start warm, not at construction: the
            # parameters may be set after it (a few array passes over the cells).
            self._dof_keys, self._dofs_named = warm_start.block_dof_keys(self.V), True
        warm = warm if p.warm_start else None
        result = self._settle(load_displacement_mm, label, monitor, warm, p.active_set)
        scale = float(np.linalg.norm(load_displacement_mm))
        if p.active_set == "points" or result.unseen_penetration_mm <= (
            p.max_point_penetration * scale
        ):
            return result
        # A contact zone within one facet, which no facet's whole mean gap sees: its points
        # went into the other body. The set of points sees it; it starts from this state.
        start = warm_start.gathered(result.state, self.comm)
        on_points = self._settle(load_displacement_mm, label, monitor, start, "points")
        on_points.on_points = True
        on_points.active_set_iterations += result.active_set_iterations
        on_points.krylov_iterations = result.krylov_iterations + on_points.krylov_iterations
        on_points.timings["passes"] = result.timings["passes"] + on_points.timings["passes"]
        for key in ("assembly_s", "solve_s", "postprocess_s"):
            on_points.timings[key] += result.timings[key]
        on_points.warm = result.warm
        return on_points

    def _settle(self, load_displacement_mm, label, monitor, warm, mode) -> ContactResult:
        """The active-set passes of one solve on the set `mode`, from `warm` or, if None,
        from the rigid guess."""
        p = self.parameters
        bcs = self._conditions(load_displacement_mm)
        scale = float(np.linalg.norm(load_displacement_mm))
        P = self.pairs
        if warm is None:
            self._rigid_guess(load_displacement_mm, p.initial_overlap_fraction)
            # Surfaces built touching (a capsule about the rudiments, a layer on a block) start
            # in the set: their gaps are zero to round-off, of either sign, and a body held by
            # such contacts alone would otherwise float free in the first solve.
            active = self._as_set(self.gaps() < _TOUCHING * scale, mode)
            multiplier = np.zeros(len(P.penalty))
            self._rigid_guess(load_displacement_mm, 1.0)
        else:
            active, multiplier = self._start_from(warm, load_displacement_mm, bcs, scale, mode)
        # The preconditioner of the first solve serves the whole solve: the active-set
        # iterations change the operator only by the penalty of rim facets.
        self._prepare_preconditioner(bcs, active)
        tight = self.ksp.getTolerances()[0]
        rtol = max(tight, p.unsettled_rtol)
        krylov, t_assemble, t_solve, passes = [], 0.0, 0.0, []
        loose_penetration = np.inf
        try:
            for iteration in range(1, p.max_active_set_iterations + 1):
                stop_point(self.comm)  # a stop asked for drops the pose here
                self.ksp.setTolerances(rtol=rtol)
                try:
                    try:
                        its, dt_assemble, dt_solve = self._linear_solve(bcs, active, multiplier)
                    except linear.KrylovError:
                        if iteration == 1:
                            raise
                        # The preconditioner kept from the first iteration smooths with that
                        # operator's eigenvalue estimate; where the set changed a soft body's
                        # penalty rows (a capsule's), this operator's may lie above it and the
                        # preconditioner turn indefinite. Set it up on this operator, once.
                        self._prepare_preconditioner(bcs, active)
                        self.ksp.setTolerances(rtol=rtol)  # a new KSP, on a split hierarchy
                        its, dt_assemble, dt_solve = self._linear_solve(bcs, active, multiplier)
                except linear.KrylovError as error:
                    raise linear.KrylovError(
                        f"contact solve of load case {label!r}, active-set "
                        f"iteration {iteration}: {error}"
                    ) from None
                self.ksp.getPC().setReusePreconditioner(True)
                krylov.append(its)
                passes.append({"krylov": its, "assembly_s": dt_assemble, "solve_s": dt_solve})
                t_assemble, t_solve = t_assemble + dt_assemble, t_solve + dt_solve
                g = self.gaps()
                W, G = P.mean(active, g)
                pressed = W > 0
                # Facets not enforced in this solve keep a zero multiplier: their gap is
                # the unconstrained overlap, and a multiplier from it would overshoot.
                trial = multiplier - P.penalty * G
                if mode == "facets":
                    # A facet's pressure from its whole mean gap, in or out of the set.
                    _, G_whole = P.mean(P.weights > 0, g)
                    outside = np.broadcast_to((multiplier - P.penalty * G_whole)[:, None], g.shape)
                    new_active = outside > 0
                else:
                    # Points join where they would press; they leave only with their whole
                    # facet. Letting single points leave made rim facets cycle.
                    outside = (
                        multiplier[:, None] - P.penalty[:, None] * g
                    )  # pressure a point would take
                    joining = outside > 0
                    new_active = (active & (pressed & (trial > 0))[:, None]) | joining
                flips = new_active != active
                point_pressure = np.where(active, trial[:, None], outside)
                changed, n_active = (
                    self.comm.allreduce(int(np.count_nonzero(x)), op=MPI.SUM)
                    for x in (flips, new_active)
                )
                # Per pair: a soft body's pressures would not count beside the rudiments'.
                pressing = P.weights * np.maximum(point_pressure, 0.0) * active
                changed_load, load = (
                    self._per_pair(np.sum(x, axis=1))
                    for x in (P.weights * np.abs(point_pressure) * flips, pressing)
                )
                unsettled = np.flatnonzero(changed_load > p.active_set_tolerance * load)
                set_settled = len(unsettled) == 0
                if p.augmented_lagrangian:
                    gap_error, unsettled_facets = multiplier_errors(G, pressed, flips, multiplier)
                    penetration = self.comm.allreduce(gap_error, op=MPI.MAX)
                    unsettled_load = self._per_pair(np.sum(pressing, axis=1) * unsettled_facets)
                    settled = (
                        set_settled
                        and penetration <= p.penetration_rtol * scale
                        and np.all(changed_load + unsettled_load <= p.active_set_tolerance * load)
                    )
                else:
                    penetration = self.comm.allreduce(
                        float(np.max(-G[pressed], initial=0.0)), op=MPI.MAX
                    )
                    settled = set_settled
                passes[-1].update(
                    accurate=rtol <= tight,
                    changed=changed,
                    active=n_active,
                    penetration_mm=penetration,
                )
                if monitor is not None:
                    monitor(iteration, krylov[-1], changed, n_active, penetration)
                if rtol > tight:
                    updating = p.loose_multiplier_updates and set_settled and not settled
                    seeding = p.first_update_loose and set_settled and not updating
                    if not updating and not seeding:
                        # Loose solves move the set. With loose_multiplier_updates the
                        # multipliers then follow the loose solves until the penetration is
                        # met, and an accurate solve ends the solve, checked as any other;
                        # without, they are updated from accurate solves alone.
                        rtol = tight if set_settled else rtol
                        active = new_active
                        continue
                    # A bound tighter than the loose solves' error is never met on them:
                    # their updates stall, and the accurate ones take over.
                    stalled = updating and penetration > _STALLED * loose_penetration
                    loose_penetration = penetration if updating else loose_penetration
                    if seeding or stalled:
                        rtol = tight
                elif settled:
                    break
                if p.augmented_lagrangian:
                    multiplier = np.where(
                        pressed & new_active.any(axis=1), np.maximum(trial, 0.0), 0.0
                    )
                active = new_active
            else:
                k = unsettled[0] if len(unsettled) else int(np.argmax(changed_load))
                raise ActiveSetError(
                    f"contact active set did not settle for load case {label!r}: after iteration "
                    f"{iteration} {changed} points changed state; in pair {k} "
                    f"{self.contact_pairs[k]} those carry "
                    f"{changed_load[k] / max(load[k], 1e-300):.2%} "
                    f"of its load, max penetration {penetration:.3e} mm "
                    f"(allowed {p.penetration_rtol * scale:.3e} mm)"
                )
        finally:
            self.ksp.setTolerances(rtol=tight)
        t0 = time.perf_counter()
        # The pressure of the state solved for, so that the force balances the support's
        # reaction: points that would join at the settled iteration carry none, and facets
        # that would leave (within active_set_tolerance of the load) keep their slight tension.
        pressure = np.where(pressed, trial, 0.0)
        result = self._result(pressure, active, W, penetration, iteration, krylov)
        result.active, result.multiplier = active, multiplier
        result.load_displacement_mm = np.asarray(load_displacement_mm, dtype=float)
        result.state, result.warm = self._state(active, multiplier), warm is not None
        result.unseen_penetration_mm = self.comm.allreduce(
            float(np.max(-g[~active], initial=0.0)), op=MPI.MAX
        )
        result.timings = dict(
            self.setup_times,
            assembly_s=t_assemble,
            solve_s=t_solve,
            postprocess_s=time.perf_counter() - t0,
            passes=passes,
        )
        return result

    @staticmethod
    def _as_set(points: np.ndarray, mode: str) -> np.ndarray:
        """The active set of these points (facets, points) on the set `mode`: themselves,
        or on "facets" every point of a facet that has one."""
        if mode == "facets":
            return np.repeat(points.any(axis=1)[:, None], points.shape[1], axis=1)
        return points

    def _start_from(self, warm, load_displacement_mm, bcs, scale, mode):
        """Set u from a warm state, the loaded surface to this load; (active set,
        multipliers) from the state's rows, and for rows it lacks as a cold start does
        (from the gaps of that u, multipliers 0). The displacement is taken only where the
        state names every block dof of this mesh; otherwise u is the rigid guess."""
        bs = self.V.dofmap.index_map_bs
        blocks = (
            warm_start.match(warm.dof_keys, self._dof_keys)
            if warm.u is not None and self._dof_keys is not None
            else np.full(1, -1)
        )
        if self.comm.allreduce(bool(np.all(blocks >= 0)), op=MPI.LAND):
            self.u.x.array.reshape(-1, bs)[:] = warm.u[blocks]
        else:
            self._rigid_guess(load_displacement_mm, 1.0)
        for bc in bcs:
            bc.set(self.u.x.array)
        rows = warm_start.match(warm.row_keys, self._row_keys)
        found, rows = rows >= 0, np.maximum(rows, 0)
        touching = self.gaps() < _TOUCHING * scale
        if not len(warm.multiplier):
            return self._as_set(touching, mode), np.zeros(len(found))
        active = np.where(found[:, None], warm.active[rows], touching)
        return self._as_set(active, mode), np.where(found, warm.multiplier[rows], 0.0)

    def _state(self, active, multiplier) -> ContactState:
        """This rank's part of the solve's end (its owned block dofs and its rows)."""
        n, bs = self.V.dofmap.index_map.size_local, self.V.dofmap.index_map_bs
        kept = self._dof_keys is not None
        return ContactState(
            self._dof_keys[:n] if kept else None,
            self.u.x.array.reshape(-1, bs)[:n].copy() if kept else None,
            self._row_keys,
            active.copy(),
            multiplier.copy(),
        )

    def touch_offset(self, direction: np.ndarray, pairs: tuple[int, ...] | None = None) -> float:
        """How much farther the loaded body must move rigidly along `direction` before
        the gap of one of the paired slave points closes (0 if one already has).

        The geometric first touch may be a corner, say the rim of a flattened cap,
        pressing between the slave points of its facets: from there a small
        indentation would close no gap the solver sees, and the bodies would pass
        through each other. Measured from this touch instead, the indentation is
        one the solver carries.

        Args:
            direction: of the loaded body's motion.
            pairs: the indices (in contact_pairs) of the pairs whose touch counts;
                all by default. A capsule about the rudiments touches them already:
                the indentation is measured from the rudiments' touch alone.
        """
        d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        P = self.pairs
        closing = -(P.normal @ d)  # gap closed per unit of motion, per point
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(closing > 0, P.gap0 / closing, np.inf)
        if pairs is not None:
            t = t[np.isin(P.pair, pairs)]
        first = self.comm.allreduce(float(t.min(initial=np.inf)), op=MPI.MIN)
        return max(first, 0.0) if np.isfinite(first) else 0.0

    def solve_past_touch(
        self,
        direction: np.ndarray,
        indentation_mm: float,
        label: str = "",
        pairs: tuple[int, ...] | None = None,
        warm: ContactState | None = None,
    ) -> ContactResult:
        """Solve with the loaded end moved `indentation_mm` along `direction` past the
        first touch of the paired points of `pairs` (touch_offset), from `warm` (solve)."""
        d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
        offset = self.touch_offset(d, pairs)
        result = self.solve((offset + indentation_mm) * d, label=label, warm=warm)
        result.touch_offset_mm = offset
        return result

    def _conditions(self, load_displacement_mm):
        loaded = dirichlet(self.V, self.facet_tags, self.loaded_tag, load_displacement_mm)
        return [*self._supports.values(), loaded]

    def _linear_solve(self, bcs, active, multiplier):
        """One linear solve with the active set fixed: (Krylov iterations, assembly s, solve s)."""
        t0 = time.perf_counter()
        self._assemble(active, multiplier)
        self._apply_dirichlet(bcs)
        t1 = time.perf_counter()
        its = linear.solve(self.ksp, self.b, self.u.x.petsc_vec)
        self.u.x.scatter_forward()
        return its, t1 - t0, time.perf_counter() - t1

    def solve_fixed_set(
        self, load_displacement_mm: np.ndarray, active: np.ndarray, multiplier: np.ndarray
    ) -> tuple[int, float, float]:
        """The linear elastic solve of the system with a given active set, from u = 0 and a fresh
        preconditioner: what one elastic solve of this mesh costs (benchmarks)."""
        self.u.x.array[:] = 0.0
        if self._aggregate_apart and self._hierarchy is not None:  # formed here: anew
            self._hierarchy.destroy()
            self._hierarchy = None
            self._new_ksp()
        linear.set_up_afresh(self.ksp)
        bcs = self._conditions(load_displacement_mm)
        self._prepare_preconditioner(bcs, active)
        return self._linear_solve(bcs, active, multiplier)

    def _per_pair(self, values: np.ndarray) -> np.ndarray:
        """Sums of per-facet-row `values` (rows, ...) over each pair's rows, on every rank."""
        P = self.pairs
        out = np.zeros((len(self.contact_pairs),) + values.shape[1:])
        np.add.at(out, P.pair, values)
        return self.comm.allreduce(out, op=MPI.SUM)

    def _result(self, pressure, active, contact_measure, penetration, iterations, krylov):
        """`pressure` per facet is its force over its area, acting on its points in `active`,
        whose weight is `contact_measure`."""
        P, comm = self.pairs, self.comm
        sigma_h = self.stress.project()
        force = P.weights.sum(axis=1) * pressure
        pair_forces = self._per_pair(force[:, None] * P.normal_over(active))
        pair_areas = self._per_pair(np.where(pressure > 0, contact_measure, 0.0))
        peak = comm.allreduce(float(pressure.max(initial=0.0)), op=MPI.MAX)
        reactions, reaction, load_force = self._support_forces(force, active)
        return ContactResult(
            self.u,
            sigma_h,
            pair_forces.sum(axis=0),
            reaction,
            float(pair_areas.sum()),
            penetration,
            peak,
            pressure,
            iterations,
            krylov,
            dofs=self.V.dofmap.index_map.size_global * self.V.dofmap.index_map_bs,
            pair_forces=pair_forces,
            pair_areas_mm2=pair_areas,
            reactions=reactions,
            load_force=load_force,
        )

    def _owned(self, bc):
        """Owned unrolled dofs of a condition (dof_indices' ghost offset is not in
        unrolled units)."""
        dofs, _ = bc.dof_indices()
        return owned(dofs, self.V.dofmap.index_map, self.V.dofmap.index_map_bs)

    def _support_forces(self, facet_force, active):
        """The forces of the supports and of the loading on the bodies: ({held tag: force},
        their total, the loaded surface's). At a held dof the support balances the elastic
        internal force less the contact force there: where a held surface meets a contact
        surface (the rim of a clamped end inside a capsule), part of the contact goes
        straight into the support. `facet_force` is A_f p_f per facet row."""
        r = petsc.assemble_vector(self._internal_force)
        r.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        contact = r.duplicate()
        contact.set(0.0)
        _, _, N = self.pairs.restricted(active)
        values = facet_force[:, None] * N
        contact.setValues(self.pairs.dofs.ravel(), values.ravel(), addv=PETSc.InsertMode.ADD)
        contact.assemble()
        net = r.getArray(readonly=True) - contact.getArray(readonly=True)
        r.destroy()
        contact.destroy()
        bs = self.V.dofmap.index_map_bs

        def total(dofs):
            local = np.bincount(dofs % bs, weights=net[dofs], minlength=bs)
            return self.comm.allreduce(local, op=MPI.SUM)

        held = {tag: self._owned(bc) for tag, bc in self._supports.items()}
        loaded = dirichlet(self.V, self.facet_tags, self.loaded_tag, np.zeros(bs))
        all_held = np.unique(np.concatenate([np.zeros(0, np.int32), *held.values()]))
        return (
            {tag: total(dofs) for tag, dofs in held.items()},
            total(all_held),
            total(self._owned(loaded)),
        )
