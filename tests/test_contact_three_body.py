"""Two stiff blocks in direct contact with soft pads beside them: three bodies, the
soft one held on its outer sides as the capsule is on its outer surface.

The upper block is a plate with a central boss that presses on the lower block;
beside the boss, a soft pad on each side lies between the lower block and the
plate's shoulders, held at its outer side. With the pads' modulus taken towards
zero, the blocks' forces must tend to those of the two-body contact without them,
linearly in the modulus.
"""

import gmsh
import numpy as np
import pytest
from mpi4py import MPI

from models.mesh import gmsh_session
from models.parameters import CAPSULE_TISSUE, CARTILAGE, Material
from models.tags import Body, Surface
from solvers.contact import ContactParameters, ContactSolver
from solvers.linear import KrylovError, LinearSolverParameters
from tests.test_contact_layer import box, mesh_bodies, tag_faces

PAD_BOTTOM, PAD_TOP, PAD_INNER = 34, 35, 36
SHOULDER = 24
HALF_WIDTH_MM, BOSS_MM, CLEARANCE_MM = 1.0, 0.3, 0.1
BLOCK_MM, PAD_MM = 0.5, 0.2
INDENTATION_MM = 0.01
BOSS_PAIR = (Surface.DISTAL_ARTICULAR, Surface.PROXIMAL_ARTICULAR)
PAD_PAIRS = [(PAD_BOTTOM, Surface.PROXIMAL_ARTICULAR), (PAD_TOP, SHOULDER)]
# Tight enough that the multipliers' remaining error (penetration_rtol of the load, in
# force) lies far below the pads' share of the force at the smallest modulus tried.
PARAMETERS = ContactParameters(penetration_rtol=1e-7)
# A gap error that small needs displacements solved below it: the shipped Krylov rtol
# (1e-7) leaves the gaps 7e-9 mm apart from the 1e-9 mm asked.
LINEAR = LinearSolverParameters(rtol=1e-11, options_prefix="pads_")


def boss_and_pads(comm: MPI.Comm, sizes_mm: tuple = (0.08, 0.05, 0.1)) -> tuple:
    """2D: the lower block (Body.PROXIMAL) under the upper one (Body.DISTAL, a plate on a
    boss of half-width BOSS_MM that touches the lower block), and the pads (Body.CAPSULE)
    under the plate's shoulders, CLEARANCE_MM beside the boss; sizes_mm = (lower, pads,
    upper). Returns (mesh, cell tags, facet tags)."""
    W, w, t = HALF_WIDTH_MM, BOSS_MM, PAD_MM
    with gmsh_session(comm, "boss-and-pads"):
        sizes = {}
        if comm.rank == 0:
            occ = gmsh.model.occ
            lower = box(2, (-W, -BLOCK_MM), (W, 0.0))
            (upper,), _ = occ.fuse(
                [(2, box(2, (-W, t), (W, t + BLOCK_MM)))], [(2, box(2, (-w, 0.0), (w, t)))]
            )
            inner = w + CLEARANCE_MM
            pads = [box(2, (inner, 0.0), (W, t)), box(2, (-W, 0.0), (-inner, t))]
            occ.synchronize()
            gmsh.model.addPhysicalGroup(2, [lower], int(Body.PROXIMAL))
            ends = (Surface.PROXIMAL_FIXED, Surface.PROXIMAL_ARTICULAR)
            tag_faces(
                2, [lower], lambda axis, y: ends[y >= 0] if axis else Surface.PROXIMAL_LATERAL
            )
            gmsh.model.addPhysicalGroup(2, [upper[1]], int(Body.DISTAL))
            heights = {0.0: Surface.DISTAL_ARTICULAR, t: SHOULDER}
            tag_faces(
                2,
                [upper[1]],
                lambda axis, y: (
                    heights.get(y, Surface.DISTAL_LOADED) if axis else Surface.DISTAL_LATERAL
                ),
            )
            gmsh.model.addPhysicalGroup(2, pads, int(Body.CAPSULE))
            tag_faces(
                2,
                pads,
                lambda axis, x: (
                    (PAD_BOTTOM, PAD_TOP)[x > 0]
                    if axis
                    else (Surface.CAPSULE_OUTER if abs(x) > W - 1e-9 else PAD_INNER)
                ),
            )
            sizes = {lower: sizes_mm[0], pads[0]: sizes_mm[1], pads[1]: sizes_mm[1]}
            sizes[upper[1]] = sizes_mm[2]
        return mesh_bodies(comm, 2, sizes)


def solve(comm: MPI.Comm, pad_young_mpa: float | None) -> dict:
    """The boss pressed INDENTATION_MM into the lower block, with pads of that modulus
    (the capsule's Poisson ratio), or without pads (None: two bodies, the pads idle)."""
    mesh, cells, facets = boss_and_pads(comm)
    materials = {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE}
    pairs, fixed = [BOSS_PAIR], (Surface.PROXIMAL_FIXED,)
    if pad_young_mpa is not None:
        materials[Body.CAPSULE] = Material(pad_young_mpa, CAPSULE_TISSUE.nu)
        pairs, fixed = pairs + PAD_PAIRS, fixed + (Surface.CAPSULE_OUTER,)
    solver = ContactSolver(
        mesh,
        cells,
        facets,
        materials,
        pairs,
        fixed,
        Surface.DISTAL_LOADED,
        parameters=PARAMETERS,
        linear_parameters=LINEAR,
    )
    result = solver.solve(np.array([0.0, -INDENTATION_MM]), label=f"pads {pad_young_mpa}")
    solver.destroy()
    return {
        "pairs": result.pair_forces,
        "reactions": result.reactions,
        "reaction": result.reaction,
        "load": result.load_force,
    }


# Pads at the capsule's modulus and 10 and 100 times softer.
SCALES = (1.0, 0.1, 0.01)


@pytest.fixture(scope="module")
def runs():
    """The two-body contact (key None) and the three-body one at each of SCALES."""
    comm = MPI.COMM_WORLD
    return {None: solve(comm, None)} | {s: solve(comm, s * CAPSULE_TISSUE.E_MPa) for s in SCALES}


def test_soft_pads_tend_to_the_two_body_contact(runs):
    """The boss's contact force, the lower block's clamp and the loading depart from the
    two-body values by a share that falls 10-fold with the pads' modulus (linear
    elasticity, the active sets alike)."""
    two_body = runs[None]
    quantities = {
        "boss contact": lambda r: r["pairs"][0][1],
        "clamp": lambda r: r["reactions"][Surface.PROXIMAL_FIXED][1],
        "loading": lambda r: r["load"][1],
    }
    for name, value in quantities.items():
        departure = [value(runs[s]) / value(two_body) - 1 for s in SCALES]
        ratios = [a / b for a, b in zip(departure, departure[1:])]
        print(
            f"\n{name}: departure from two bodies "
            + ", ".join(f"{d:+.2e}" for d in departure)
            + " at E x "
            + ", ".join(f"{s:g}" for s in SCALES)
            + "; ratios "
            + ", ".join(f"{q:.3f}" for q in ratios)
        )
        assert abs(departure[-1]) < 1e-3
        for q in ratios:
            assert q == pytest.approx(10.0, rel=0.05)


def test_three_bodies_in_equilibrium(runs):
    """Each body's supports, loading and contact forces balance, the pads held at their
    outer sides where they also touch (the contact there goes into the support)."""
    r = runs[SCALES[0]]
    boss, pad_below, pad_above = r["pairs"]  # on the boss, on the pads from below and above
    imbalance = {
        "lower block": r["reactions"][Surface.PROXIMAL_FIXED] - boss - pad_below,
        "pads": pad_below + pad_above + r["reactions"][Surface.CAPSULE_OUTER],
        "upper block": r["load"] + boss - pad_above,
        "all": r["reaction"] + r["load"],
    }
    pads = np.linalg.norm(pad_below)
    worst = {k: float(np.linalg.norm(v)) / pads for k, v in imbalance.items()}
    print("\nimbalance / pad force: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()))
    assert pad_below[1] > 0 > pad_above[1]
    assert max(worst.values()) < 1e-4


def test_a_kept_preconditioner_that_fails_is_set_up_again(comm, monkeypatch):
    """Where the preconditioner kept from the first active-set iteration breaks down on
    a later one (a soft body's rows changed), the solve sets it up on the operator at
    hand and goes on, to the same result as a solve that never broke down."""
    mesh, cells, facets = boss_and_pads(comm)
    materials = {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE, Body.CAPSULE: CAPSULE_TISSUE}
    fixed = (Surface.PROXIMAL_FIXED, Surface.CAPSULE_OUTER)

    def solved(fail_at: int | None):
        solver = ContactSolver(
            mesh,
            cells,
            facets,
            materials,
            [BOSS_PAIR] + PAD_PAIRS,
            fixed,
            Surface.DISTAL_LOADED,
            parameters=PARAMETERS,
            linear_parameters=LINEAR,
        )
        calls, original = [], solver._linear_solve
        prepared, prepare = [], solver._prepare_preconditioner

        def linear_solve(*args):
            calls.append(len(prepared))
            if len(calls) == fail_at:
                raise KrylovError("DIVERGED_INDEFINITE_PC (made to fail)")
            return original(*args)

        def prepare_preconditioner(*args):
            prepared.append(len(calls))
            return prepare(*args)

        monkeypatch.setattr(solver, "_linear_solve", linear_solve)
        monkeypatch.setattr(solver, "_prepare_preconditioner", prepare_preconditioner)
        try:
            result = solver.solve(np.array([0.0, -INDENTATION_MM]), label="pads")
            return result.pair_forces.copy(), prepared
        finally:
            solver.destroy()

    plain, prepared = solved(None)
    retried, prepared_again = solved(2)
    # Set up before the first solve; again after the second failed, before its repeat.
    assert prepared == [0] and prepared_again == [0, 2]
    assert np.allclose(retried, plain, rtol=1e-6, atol=1e-9 * np.abs(plain).max())
    with pytest.raises(KrylovError, match=r"active-set iteration 1: .*made to fail"):
        solved(1)
