"""PETSc Krylov solver set-up.

Defaults are written into the options database under the solver's prefix
only where the user has not set the key, so `-<prefix>ksp_type preonly
-<prefix>pc_type lu` and the like on the command line always win. They stay in
the database (multigrid levels read theirs at set-up time) until the next
solver under the same prefix replaces them.
"""

from dataclasses import dataclass, field

from dolfinx import fem
from dolfinx.fem import petsc
from petsc4py import PETSc

METHODS = ("auto", "pmg", "gamg", "mumps", "naive_gamg")

_DEFAULTS = {
    # Two-level p-multigrid: the quadratic displacement smoothed by Chebyshev/Jacobi, the
    # linear one (the Galerkin product P^T A P, so that it holds the contact coupling)
    # factorised. In 2D at nu = 0.49, smoothed aggregation on P2 needs 1.6x the iterations
    # on a 4x finer mesh; with the exact linear level the count is flat and the solve 4x
    # faster. In 3D the factorisation costs more than it saves (5.6 s of a 9.6 s elastic
    # solve at 104 k dofs), so "auto" takes GAMG there. Where the linear level is too
    # large to factorise, -<prefix>mg_coarse_pc_type gamg works, though without the
    # rotations in its near-nullspace (the Galerkin coarse matrix exists only at set-up).
    "pmg": {
        "ksp_type": "cg",
        "pc_type": "mg",
        "pc_mg_galerkin": "both",
        "mg_levels_ksp_type": "chebyshev",
        "mg_levels_pc_type": "jacobi",
        "mg_levels_ksp_max_it": 3,
        "mg_coarse_ksp_type": "preonly",
        # Every rank factorises the whole linear level: MUMPS's parallel factorisation
        # is not reproducible (2D benchmark on 2 ranks, run to run: 30 or 33 Krylov
        # iterations, force 4e-8 apart), the replicated one is, for 17 % more time.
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
        "mg_levels_ksp_type": "chebyshev",
        "mg_levels_pc_type": "jacobi",
        "mg_levels_ksp_max_it": 3,
    },
    "naive_gamg": {"ksp_type": "cg", "pc_type": "gamg"},
    "mumps": {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"},
}


# Per options prefix, the defaults create_ksp wrote (key: value as stored), not the user's.
_WRITTEN: dict[str, dict] = {}


@dataclass(frozen=True)
class LinearSolverParameters:
    method: str = "auto"  # "pmg" for 2D spaces of degree >= 2, "gamg" otherwise
    rtol: float = 1e-9
    max_iterations: int = 2000
    options_prefix: str = "contact_"
    extra_options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if not 0 < self.rtol < 1:
            raise ValueError(f"rtol must be in (0, 1), got {self.rtol}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")


def create_ksp(comm, A, parameters=LinearSolverParameters(), space=None):
    """A KSP on operator A (which carries the near-nullspace), configured from the options database.

    `space` is A's vector Lagrange function space: "pmg" interpolates from its linear
    counterpart, "auto" chooses by its dimension and degree."""
    method = _resolve(parameters.method, space)
    options = PETSc.Options()
    prefix = parameters.options_prefix
    defaults = dict(_DEFAULTS[method])
    defaults.update(ksp_rtol=parameters.rtol, ksp_max_it=parameters.max_iterations)
    defaults.update(parameters.extra_options)
    # A solver of another method under the same prefix (say, "auto" in 2D, then in 3D)
    # must not inherit this one's defaults: drop those written before, unless the user
    # has since set the key to a value of their own.
    written = _WRITTEN.setdefault(prefix, {})
    for key, value in written.items():
        if options.getString(prefix + key, None) == value:
            options.delValue(prefix + key)
    written.clear()
    for key, value in defaults.items():
        if not options.hasName(prefix + key):
            options[prefix + key] = value
            written[key] = options.getString(prefix + key)
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    if method == "pmg":
        _two_levels(ksp.getPC(), space)
    ksp.setFromOptions()
    # Active-set iterations start from the previous solution (a direct solve has no use for it).
    ksp.setInitialGuessNonzero(ksp.getType() != PETSc.KSP.Type.PREONLY)
    return ksp


def _degree(V):
    return V.ufl_element().embedded_superdegree if V is not None else None


def _resolve(method, V):
    if method != "auto":
        return method
    return "pmg" if V is not None and V.mesh.geometry.dim == 2 and _degree(V) >= 2 else "gamg"


def _two_levels(pc, V):
    """Make pc a two-level multigrid from V's degree down to 1."""
    degree = _degree(V)
    if degree is None or degree < 2:
        raise ValueError(f"method 'pmg' needs a space of degree >= 2 (got {degree}); "
                         f"for linear elements use method 'gamg'")
    mesh = V.mesh
    V1 = fem.functionspace(mesh, ("Lagrange", 1, (mesh.geometry.dim,)))
    P = petsc.interpolation_matrix(V1, V)
    P.assemble()
    pc.setType("mg")
    pc.setMGLevels(2)
    pc.setMGInterpolation(1, P)
    P.destroy()  # the PC holds its own reference


def keep_prolongators(ksp):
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
    if ours:  # for this PC only, not for the next solver under the prefix
        options.delValue(key)
    ksp.setUp()
    return True


def set_up_afresh(ksp):
    """Make the next solve set the preconditioner up from scratch, prolongators and all."""
    pc = ksp.getPC()
    if pc.getType() == PETSc.PC.Type.GAMG:
        A, P = ksp.getOperators()
        pc.reset()  # drops the operators too
        ksp.setOperators(A, P)
    pc.setReusePreconditioner(False)


class KrylovError(RuntimeError):
    """A linear solve that stopped without converging."""


_REASONS = {getattr(PETSc.KSP.ConvergedReason, name): name for name in dir(PETSc.KSP.ConvergedReason)
            if name.startswith("DIVERGED")}


def solve(ksp, b, x):
    """Solve, raising KrylovError if PETSc stops short of the tolerance, with its reason:
    DIVERGED_MAX_IT is the iteration cap, the others a breakdown (an SPD operator should
    never need them)."""
    ksp.solve(b, x)
    reason = ksp.getConvergedReason()
    if reason < 0:
        rtol, _, _, max_it = ksp.getTolerances()
        raise KrylovError(
            f"Krylov solver stopped with {_REASONS.get(reason, reason)} after {ksp.getIterationNumber()} "
            f"iterations (max_iterations {max_it}), residual {ksp.getResidualNorm():.3e} "
            f"(rtol {rtol:g} of |b| = {b.norm():.3e})"
        )
    return ksp.getIterationNumber()
