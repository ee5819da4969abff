"""PETSc Krylov solver set-up.

Defaults are written into the options database under the solver's prefix
only where the user has not set the key, so `-<prefix>ksp_type preonly
-<prefix>pc_type lu` and the like on the command line always win. They stay in the database (multigrid levels read theirs at set-up
time), so give solvers with different methods different prefixes.
"""

from dataclasses import dataclass, field

from petsc4py import PETSc

METHODS = ("gamg", "mumps", "naive_gamg")

_DEFAULTS = {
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


@dataclass(frozen=True)
class LinearSolverParameters:
    method: str = "gamg"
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


def create_ksp(comm, A, parameters=LinearSolverParameters()):
    """A KSP on operator A (which carries the near-nullspace), configured from the options database."""
    options = PETSc.Options()
    prefix = parameters.options_prefix
    defaults = dict(_DEFAULTS[parameters.method])
    defaults.update(ksp_rtol=parameters.rtol, ksp_max_it=parameters.max_iterations)
    defaults.update(parameters.extra_options)
    for key, value in defaults.items():
        if not options.hasName(prefix + key):
            options[prefix + key] = value
    ksp = PETSc.KSP().create(comm)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setFromOptions()
    # Active-set iterations start from the previous solution.
    ksp.setInitialGuessNonzero(True)
    return ksp


def solve(ksp, b, x):
    """Solve, raising if PETSc reports divergence (an SPD operator should never diverge)."""
    ksp.solve(b, x)
    reason = ksp.getConvergedReason()
    if reason < 0:
        raise RuntimeError(
            f"Krylov solver diverged (reason {reason}) after {ksp.getIterationNumber()} "
            f"iterations, residual {ksp.getResidualNorm():.3e}"
        )
    return ksp.getIterationNumber()
