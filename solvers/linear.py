"""PETSc Krylov solver set-up, with the options of each solver scoped to it.

Each KSP gets an options prefix of its own, `<prefix><n>_` below the public
prefix of its kind (`contact_`, `growth_`), and its options are written there
as dolfinx's LinearProblem does (prefixPush/prefixPop): first whatever the
user set under the public prefix (say `-contact_pc_type lu` on the command
line), then the defaults for every key the user left alone. So the user's
options always win, two solvers never see each other's defaults, and there is
no state outside PETSc's own options database. The options stay there while
the solver lives (multigrid levels read theirs at set-up time, which is the
first solve) and `destroy` removes them with the solver.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import dolfinx
from dolfinx import fem
from dolfinx.fem import petsc
from mpi4py import MPI
from petsc4py import PETSc

from models.validation import check, choice, is_number, number, whole

METHODS = ("auto", "pmg", "gamg", "mumps", "naive_gamg")

# Chebyshev smooths the spectrum of D^-1 A below its estimated largest eigenvalue (times
# 1.1) and amplifies what lies above. PETSc estimates it by 10 GMRES iterations from a
# random vector. Where a soft body is pressed between penalties, the largest eigenvalues
# sit on its few surface rows; GMRES missed them by more than the 10 % margin and the
# preconditioner turned indefinite (CG stopped with DIVERGED_INDEFINITE_PC). CG, the
# Lanczos process of a symmetric operator, estimates them from below and closer, and 20
# iterations held at far larger contrasts than 10 (docs/contact-solver.md, the capsule).
# Once per preconditioner set-up, it is cheap.
_ESTEIG = {"mg_levels_esteig_ksp_type": "cg", "mg_levels_esteig_ksp_max_it": 20}
# Every multigrid level below the coarse one: 3 Chebyshev/Jacobi steps, with that estimate.
LEVEL_SMOOTHING = {
    "mg_levels_ksp_type": "chebyshev",
    "mg_levels_pc_type": "jacobi",
    "mg_levels_ksp_max_it": 3,
    **_ESTEIG,
}

_DEFAULTS = {
    # Two-level p-multigrid: the quadratic displacement smoothed by Chebyshev/Jacobi, the
    # linear one (the Galerkin product P^T A P, so that it holds the contact coupling)
    # factorised. In 2D at nu = 0.49 smoothed aggregation on P2 needs more iterations as
    # the mesh is refined; with the exact linear level the count is flat. In 3D the
    # factorisation costs more than it saves, so "auto" takes GAMG there
    # (docs/contact-solver.md has the measurements). Where the linear level is too
    # large to factorise, -<prefix>mg_coarse_pc_type gamg works, though without the
    # rotations in its near-nullspace (the Galerkin coarse matrix exists only at set-up).
    "pmg": {
        "ksp_type": "cg",
        "pc_type": "mg",
        "pc_mg_galerkin": "both",
        **LEVEL_SMOOTHING,
        "mg_coarse_ksp_type": "preonly",
        # Every rank factorises the whole linear level: MUMPS's parallel factorisation
        # is not reproducible run to run (its Krylov counts and forces differ), the
        # replicated one is, for a little more time (docs/contact-solver.md).
        "mg_coarse_pc_type": "redundant",
        "mg_coarse_redundant_pc_type": "cholesky",
        "mg_coarse_redundant_pc_factor_mat_solver_type": "mumps",
    },
    # CG + smoothed-aggregation AMG with the rigid-body near-nullspace; Chebyshev/Jacobi
    # smoothing keeps the cost per iteration flat as the mesh grows.
    "gamg": {
        "ksp_type": "cg",
        "pc_type": "gamg",
        "pc_gamg_type": "agg",
        "pc_gamg_agg_nsmooths": 1,
        "pc_gamg_threshold": 0.02,
        "pc_gamg_coarse_eq_limit": 2000,
        "pc_gamg_square_graph": 1,
        **LEVEL_SMOOTHING,
    },
    "naive_gamg": {"ksp_type": "cg", "pc_type": "gamg"},
    "mumps": {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"},
}

# A multigrid on prolongators given by the caller (GAMG's of a related operator,
# solvers/prolongators.py): GAMG's level smoothing and Galerkin coarse operators, so
# that only the aggregation is not formed anew; the coarse level, about a thousand
# equations, factorised on every rank.
_GIVEN_PROLONGATORS = {
    "ksp_type": "cg",
    "pc_type": "mg",
    "pc_mg_galerkin": "both",
    **LEVEL_SMOOTHING,
    "mg_coarse_ksp_type": "preonly",
    "mg_coarse_pc_type": "redundant",
    "mg_coarse_redundant_pc_type": "lu",
}


# PETSc (3.20 on) takes the dot products of one vector with several (VecMDot: the
# null-space projections, GMRES's orthogonalisation) and their combination (VecMAXPY)
# as BLAS gemv calls, whose order of summation in OpenBLAS follows where the vectors
# sit in memory: a null-space projection of the same vector by the same modes came out
# 7e-18 apart from one allocation to the next, the Krylov solves carried that to the
# tenth digit of a run's numbers, and a resumed run, whose heap is laid out otherwise,
# differed from an uninterrupted one (tests/test_simulate.py). PETSc's own loops sum in
# a fixed order. Set once for the process, before any solver; an option the user gave
# on the command line wins.
REPRODUCIBLE_VECTOR_OPTIONS = {"vec_mdot_use_gemv": "false", "vec_maxpy_use_gemv": "false"}


def use_reproducible_vector_kernels() -> None:
    """Have PETSc sum multi-vector products in a fixed order (see above)."""
    options = PETSc.Options()
    for key, value in REPRODUCIBLE_VECTOR_OPTIONS.items():
        if not options.hasName(key):
            options[key] = value
        # Read once here, so that a command that makes no vector (a refused configuration)
        # does not end with PETSc's warning of options set and never used.
        options.getBool(key)


use_reproducible_vector_kernels()


@dataclass(frozen=True)
class LinearSolverParameters:
    """method: "auto" ("pmg" for 2D spaces of degree >= 2, "gamg" otherwise), or one of METHODS.
    rtol: relative residual tolerance, in (0, 1).
    max_iterations: Krylov iteration limit, >= 1.
    options_prefix: the public PETSc options prefix, under which the user's options are read.
    extra_options: more defaults, {PETSc key without the prefix: value}.
    """

    method: str = "auto"
    # 1e-7 moves a joint pose's sigma_h by at most 0.004 % of its peak against 1e-11, 1e-6 by
    # 0.14 % (2D; benchmarks/contact_tolerances.py): 1e-9 bought nothing for its iterations.
    rtol: float = 1e-7
    max_iterations: int = 2000
    options_prefix: str = "contact_"
    extra_options: dict = field(default_factory=dict)

    def __post_init__(self):
        choice("method", self.method, METHODS)
        number("rtol", self.rtol, 0.0, 1.0, low_open=True, high_open=True)
        whole("max_iterations", self.max_iterations, 1)
        check(
            "options_prefix",
            self.options_prefix,
            isinstance(self.options_prefix, str)
            and re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*_", self.options_prefix) is not None,
            "letters, digits and '_', starting with a letter and ending in '_'",
        )
        check("extra_options", self.extra_options, isinstance(self.extra_options, dict), "a table")
        for key, value in self.extra_options.items():
            check(
                f"extra_options.{key}",
                value,
                isinstance(key, str) and (isinstance(value, (str, bool)) or is_number(value)),
                "a string, number or boolean",
            )


def _own_prefix(ksp: PETSc.KSP, public: str) -> str:
    """The prefix of this KSP's options: below the public one, unique among live solvers."""
    return f"{public}{ksp.handle}_"


def _is_own(key: str, public: str) -> bool:
    """Whether an option under `public` belongs to one solver (written by set_options)."""
    return re.match(r"\d+_", key[len(public) :]) is not None


def set_options(ksp: PETSc.KSP, public: str, defaults: dict) -> None:
    """Give `ksp` an options prefix of its own and write its options there: the user's
    under `public` (they win), then `defaults` for the keys the user left alone.

    Args:
        ksp: the solver; call ksp.setFromOptions() afterwards.
        public: the public prefix (say "contact_"), under which the user sets options.
        defaults: {key without prefix: value}.
    """
    options = PETSc.Options()
    prefix = _own_prefix(ksp, public)
    _remove_options(prefix)  # of a destroyed solver that lived at the same address
    users = {
        k[len(public) :]: options.getString(k)
        for k in options.getAll()
        if k.startswith(public) and not _is_own(k, public)
    }
    options.prefixPush(prefix)
    try:
        for key, value in {**defaults, **users}.items():
            options[key] = value
    finally:
        options.prefixPop()
    ksp.setOptionsPrefix(prefix)


def _remove_options(prefix: str) -> None:
    options = PETSc.Options()
    for key in [k for k in options.getAll() if k.startswith(prefix)]:
        options.delValue(key)


def destroy(ksp: PETSc.KSP) -> None:
    """Destroy `ksp` and remove the options set_options wrote for it."""
    prefix = ksp.getOptionsPrefix()
    if prefix:
        _remove_options(prefix)
    ksp.destroy()


def create_ksp(
    comm: MPI.Comm,
    A: PETSc.Mat,
    parameters: LinearSolverParameters = LinearSolverParameters(),
    space: dolfinx.fem.FunctionSpace | None = None,
    prolongators: list[PETSc.Mat] | None = None,
    coarse_operators: list[PETSc.Mat] | None = None,
) -> PETSc.KSP:
    """A KSP on operator A (which carries the near-nullspace), with options of its own
    (see the module docstring).

    Args:
        comm: the communicator of A.
        A: the operator.
        parameters: the method and tolerances; the user's options under
            parameters.options_prefix win over them.
        space: A's vector Lagrange function space: "pmg" interpolates from its linear
            counterpart, "auto" chooses by its dimension and degree.
        prolongators: if given, in place of the method: CG on a multigrid of these
            prolongators, coarsest first (`hierarchy`), with GAMG's smoothing and
            Galerkin coarse operators. The KSP keeps its own references.
        coarse_operators: with `prolongators`, the operators of the levels below the
            finest, coarsest first, one a prolongator, in place of the Galerkin
            products PETSc would form (PCMG's galerkin "none"); the caller forms them
            (solvers/prolongators.py). The KSP keeps its own references.

    Returns:
        The KSP; free it with destroy().
    """
    method = "given" if prolongators else _resolve(parameters.method, space)
    defaults = dict(_GIVEN_PROLONGATORS if prolongators else _DEFAULTS[method])
    if coarse_operators is not None:
        check(
            "coarse_operators",
            len(coarse_operators),
            prolongators is not None and len(coarse_operators) == len(prolongators),
            "one operator a prolongator",
        )
        defaults["pc_mg_galerkin"] = "none"
    defaults.update(ksp_rtol=parameters.rtol, ksp_max_it=parameters.max_iterations)
    defaults.update(parameters.extra_options)
    ksp = PETSc.KSP().create(comm)
    set_options(ksp, parameters.options_prefix, defaults)
    ksp.setOperators(A)
    if prolongators:
        pc = ksp.getPC()
        pc.setType("mg")
        pc.setMGLevels(len(prolongators) + 1)
        for level, P in enumerate(prolongators, start=1):
            pc.setMGInterpolation(level, P)
        for level, A in enumerate(coarse_operators or []):
            (pc.getMGSmoother(level) if level else pc.getMGCoarseSolve()).setOperators(A)
    if method == "pmg":
        try:
            _two_levels(ksp.getPC(), space)
        except ValueError:
            destroy(ksp)
            raise
    ksp.setFromOptions()
    # Active-set iterations start from the previous solution (a direct solve has no use for it).
    ksp.setInitialGuessNonzero(ksp.getType() != PETSc.KSP.Type.PREONLY)
    return ksp


def _degree(V) -> int | None:
    return V.ufl_element().embedded_superdegree if V is not None else None


def _resolve(method, V):
    if method != "auto":
        return method
    return "pmg" if V is not None and V.mesh.geometry.dim == 2 and _degree(V) >= 2 else "gamg"


def _two_levels(pc, V):
    """Make pc a two-level multigrid from V's degree down to 1."""
    degree = _degree(V)
    if degree is None or degree < 2:
        raise ValueError(
            f"method 'pmg' needs a space of degree >= 2 (got {degree}); "
            f"for linear elements use method 'gamg'"
        )
    mesh = V.mesh
    V1 = fem.functionspace(mesh, ("Lagrange", 1, (mesh.geometry.dim,)))
    P = petsc.interpolation_matrix(V1, V)
    P.assemble()
    pc.setType("mg")
    pc.setMGLevels(2)
    pc.setMGInterpolation(1, P)
    P.destroy()  # the PC holds its own reference


def keep_prolongators(ksp: PETSc.KSP) -> bool:
    """Set up ksp's GAMG hierarchy now, from its operator's present values, and keep those
    prolongators: later set-ups (the same sparsity, other values) only form the coarse
    operators P^T A P anew (PETSc's pc_gamg_reuse_interpolation, unless the user set it).
    False, and nothing done, when the preconditioner is not GAMG."""
    pc = ksp.getPC()
    if pc.getType() != PETSc.PC.Type.GAMG:
        return False
    options = PETSc.Options()
    key = ksp.getOptionsPrefix() + "pc_gamg_reuse_interpolation"
    ours = not options.hasName(key)
    if ours:
        options[key] = True
    pc.setFromOptions()
    if ours:  # the PC has read it: it was for this set-up, not a default of the solver's
        options.delValue(key)
    ksp.setUp()
    return True


def _multigrid(ksp: PETSc.KSP) -> PETSc.PC | None:
    pc = ksp.getPC()
    is_multigrid = pc.getType() in (PETSc.PC.Type.GAMG, PETSc.PC.Type.MG)
    return pc if is_multigrid and pc.getMGLevels() >= 2 else None


def hierarchy(ksp: PETSc.KSP) -> list[PETSc.Mat] | None:
    """The prolongators of ksp's multigrid (GAMG's, or a PCMG's), coarsest first, once set
    up (new references: they outlive the KSP, and the caller destroys them); None for
    another preconditioner or one not set up."""
    pc = _multigrid(ksp)
    if pc is None:
        return None
    return [pc.getMGInterpolation(level) for level in range(1, pc.getMGLevels())]


def coarse_operators(ksp: PETSc.KSP) -> list[PETSc.Mat] | None:
    """The operators of the levels below the finest of ksp's multigrid, coarsest first,
    as its last set-up formed them: copies, which the caller destroys (GAMG writes its
    next set-up's into the matrices themselves). None as for `hierarchy`."""
    pc = _multigrid(ksp)
    if pc is None:
        return None
    levels = [pc.getMGCoarseSolve()] + [pc.getMGSmoother(k) for k in range(1, pc.getMGLevels() - 1)]
    return [level.getOperators()[0].duplicate(copy=True) for level in levels]


def set_up_afresh(ksp: PETSc.KSP) -> None:
    """Make the next solve set the preconditioner up from scratch, prolongators and all."""
    pc = ksp.getPC()
    if pc.getType() == PETSc.PC.Type.GAMG:
        A, P = ksp.getOperators()
        pc.reset()  # drops the operators too
        ksp.setOperators(A, P)
    pc.setReusePreconditioner(False)


class KrylovError(RuntimeError):
    """A linear solve that stopped without converging."""


_REASONS = {
    getattr(PETSc.KSP.ConvergedReason, name): name
    for name in dir(PETSc.KSP.ConvergedReason)
    if name.startswith("DIVERGED")
}


def solve(ksp: PETSc.KSP, b: PETSc.Vec, x: PETSc.Vec) -> int:
    """Solve, raising KrylovError if PETSc stops short of the tolerance, with its reason:
    DIVERGED_MAX_IT is the iteration cap, the others a breakdown (an SPD operator should
    never need them).

    Returns:
        The number of Krylov iterations.
    """
    ksp.solve(b, x)
    reason = ksp.getConvergedReason()
    if reason < 0:
        rtol, _, _, max_it = ksp.getTolerances()
        raise KrylovError(
            f"Krylov solver stopped with {_REASONS.get(reason, reason)} "
            f"after {ksp.getIterationNumber()} "
            f"iterations (max_iterations {max_it}), residual {ksp.getResidualNorm():.3e} "
            f"(rtol {rtol:g} of |b| = {b.norm():.3e})"
        )
    return ksp.getIterationNumber()
