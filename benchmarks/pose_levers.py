"""Which lever would make a 3D contact pose cheaper: the pose solved cold, as a run
solves it, beside the starts and preconditioners a faster solver could give it.

    env/run mpirun -n 2 python3 benchmarks/pose_levers.py [--work DIR] [--cases NAME ...]

A pose's time is its active-set passes and its set-up (solvers/contact.py). Each
variant (VARIANTS) solves the same pose on the same mesh, in one process, and is
reported against the cold solve: its passes, Krylov iterations, time, and how far
its sigma_h lies from the cold one at a node (as a fraction of the peak
compression: where a start or a preconditioner moves the active set's path, the
settled set may differ within active_set_tolerance, and sigma_h at the rim with it).

- `cold`: as a run solves it.
- `settled-set`: started from the cold solve's settled active set (multipliers 0,
  the rigid guess): what any predictor of the set (nested iteration, a coarse
  solve) could give at most.
- `settled-state`: started from the set and the multipliers: a warm start's bound.
- `first-update-loose`: the first augmented-Lagrangian update taken from the loose
  solve that settled the set (`solver.contact.first_update_loose`), one accurate
  solve fewer.
- `accurate-updates`: every augmented-Lagrangian update taken from an accurate
  solve (`solver.contact.loose_multiplier_updates = false`; the default takes them
  from loose solves until the penetration is met, then solves accurately once).
- `whole-coarse-operators`: each set-up forms the Galerkin products of the whole
  operator (`solver.contact.elastic_coarse_operators = false`; the default adds the
  coupling's alone to the elastic operator's, kept from the aggregation).
- `P1-set`: started from the set of the same pose solved first with linear
  elements on the same mesh, the penalty alone (nested iteration; the contact
  rows are the same quadrature points).
- `prolongators-step-before`: GAMG's prolongators of the same pose on the shape
  one growth step earlier, the coarse operators formed anew (reuse across
  sub-steps); `prolongators-other-pose`: those of another pose on this shape
  (reuse across the poses of a sub-step, whose distal rudiment is turned);
  `prolongators-other-pose-turned`: those, their distal rudiment's rows turned into
  this pose (P' = R P, R the pose's rotation on each distal node's block): the
  rudiment's stiffness in its own frame is the same in every pose, so P'^T K P' is
  the other pose's coarse operator exactly, and with them its elastic coarse
  operators (what a run's later poses of a shape solve on). The two unturned
  variants form the Galerkin products of the whole operator.

Cases (CASES) are those of benchmarks/pose_floor.py, whose grown shapes it makes
in `--work` and reuses. Numbers go to benchmarks/results/pose-levers.json and .md.
Run it alone on the machine.
"""

from __future__ import annotations

import dataclasses
import pathlib
import sys
import time

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from benchmarks.pose_floor import CASES as FLOOR_CASES  # noqa: E402
from benchmarks.pose_floor import run_cases, shape  # noqa: E402
from models.layout import pose_motion  # noqa: E402
from solvers import linear  # noqa: E402
from solvers.contact import ContactSolver  # noqa: E402
from solvers.joint_pose import into_pose, pose_solver  # noqa: E402
from solvers.prolongators import Hierarchy  # noqa: E402
from solvers.warm_start import ContactState, gathered  # noqa: E402

# (pose_floor case, the other pose whose prolongators are tried)
CASES = {"hinge-45-step2": "90", "ball_and_socket-neutral-step3": "sagittal_plus40"}
VARIANTS = (
    "cold",
    "settled-set",
    "settled-state",
    "first-update-loose",
    "accurate-updates",
    "whole-coarse-operators",
    "P1-set",
    "prolongators-step-before",
    "prolongators-other-pose",
    "prolongators-other-pose-turned",
)


class Posed:
    """A shape whose distal rudiment is put into a pose, and back, for each solver."""

    def __init__(self, config, jm, x0: np.ndarray | None = None):
        self.config, self.jm = config, jm
        self.x0 = jm.mesh.geometry.x.copy() if x0 is None else x0

    def solver(self, pose: str, **changes) -> tuple[ContactSolver, np.ndarray]:
        """A contact solver of the pose (with `changes` to the run's contact parameters),
        and its load direction."""
        jm, config = self.jm, self.config
        jm.mesh.geometry.x[:] = self.x0
        direction = into_pose(jm, config.joint, config.joint_at(pose), pose)
        parameters = dataclasses.replace(config.solver.contact, **changes)
        return pose_solver(jm, parameters, config.solver.linear), direction

    def press(self, solver, direction, warm=None):
        return solver.solve_past_touch(
            direction, self.config.loading.indentation_mm, pairs=(0,), warm=warm
        )


def geometry_of(jm, other) -> np.ndarray:
    """The node coordinates of mesh `other` (the same nodes, another shape, perhaps
    distributed otherwise) in the order of `jm`'s nodes, by their input ids."""
    comm = jm.mesh.comm
    ids = np.concatenate(comm.allgather(np.asarray(other.mesh.geometry.input_global_indices)))
    x = np.concatenate(comm.allgather(other.mesh.geometry.x))
    order = np.argsort(ids)
    mine = np.asarray(jm.mesh.geometry.input_global_indices)
    return x[order[np.searchsorted(ids[order], mine)]]


def hierarchy_of(posed: Posed, pose: str) -> Hierarchy:
    """The multigrid hierarchy of `pose` on `posed`'s shape, as a pose forms it (the
    operator without contact, Dirichlet rows clamped): its prolongators and coarse
    operators; the caller destroys it."""
    solver, direction = posed.solver(pose)
    load = posed.config.loading.indentation_mm * direction
    open_set = np.zeros(solver.pairs.gap0.shape, dtype=bool)
    solver.solve_fixed_set(load, open_set, np.zeros(len(open_set)))
    kept = Hierarchy(linear.hierarchy(solver.ksp), linear.coarse_operators(solver.ksp))
    solver.destroy()
    return kept


def _start(state: ContactState, multipliers: bool) -> ContactState:
    """A warm start of the set (and the multipliers) alone: the displacement is the
    rigid guess's."""
    multiplier = state.multiplier if multipliers else np.zeros_like(state.multiplier)
    return ContactState(None, None, state.row_keys, state.active, multiplier)


def measure(name: str, work: pathlib.Path, comm: MPI.Comm) -> dict:
    """Every variant of the case `name`, against its cold solve."""
    case = next(c for c in FLOOR_CASES if c.name == name)
    config, jm = shape(case, work, comm)
    posed = Posed(config, jm)
    results, reference = [], None
    # A first cold solve compiles the forms and warms the caches; it is not timed.
    warm_up, direction = posed.solver(case.pose)
    posed.press(warm_up, direction)
    warm_up.destroy()
    for variant in VARIANTS:
        warm, changes, nested_s = None, {}, 0.0
        if variant.startswith("settled-"):
            warm, changes = (
                _start(reference["state"], variant == "settled-state"),
                {"warm_start": True},
            )
        elif variant == "first-update-loose":
            changes = {"first_update_loose": True}
        elif variant == "accurate-updates":
            changes = {"loose_multiplier_updates": False}
        elif variant == "whole-coarse-operators":
            changes = {"elastic_coarse_operators": False}
        elif variant == "P1-set":
            nested = time.perf_counter()
            linear_solver, direction = posed.solver(
                case.pose, displacement_degree=1, augmented_lagrangian=False, warm_start=True
            )
            state = gathered(posed.press(linear_solver, direction).state, comm)
            linear_solver.destroy()
            warm, changes = _start(state, False), {"warm_start": True}
            nested_s = time.perf_counter() - nested
        hierarchy = None
        if variant == "prolongators-step-before":
            # The shape one step earlier on this mesh's nodes: a run keeps one mesh,
            # and with it one distribution of the dofs, from sub-step to sub-step.
            before = dataclasses.replace(case, after_step=case.after_step - 1)
            earlier = Posed(config, jm, geometry_of(jm, shape(before, work, comm)[1]))
            hierarchy = hierarchy_of(earlier, case.pose)
        elif variant.startswith("prolongators-other-pose"):
            hierarchy = hierarchy_of(posed, CASES[name])
        if variant in ("prolongators-step-before", "prolongators-other-pose"):
            # Another operator's elastic coarse operators would not be this one's.
            for E in hierarchy.elastic or []:
                E.destroy()
            hierarchy.elastic = None
        started = time.perf_counter()
        solver, direction = posed.solver(case.pose, **changes)
        if variant == "prolongators-other-pose-turned":
            other = config.joint_at(CASES[name])
            R = pose_motion(other, config.joint_at(case.pose))[0]
            bs = solver.V.dofmap.index_map_bs
            turned = hierarchy.turned(solver.loaded_body_blocks, bs, R)
            hierarchy.destroy()
            hierarchy = turned
        if hierarchy is not None:
            solver.use_hierarchy(hierarchy)
        result = posed.press(solver, direction, warm)
        solved = time.perf_counter()
        n_owned = result.sigma_h.function_space.dofmap.index_map.size_local
        sigma = result.sigma_h.x.array[:n_owned].copy()
        entry = {
            "variant": variant,
            # the solver built and the pose solved, with the linear pose before it
            "pose_s": solved - started + nested_s,
            "active_set_iterations": result.active_set_iterations,
            "krylov_iterations": int(sum(result.krylov_iterations)),
            "krylov_per_pass": [int(k) for k in result.krylov_iterations],
            "force_mN": 1e3 * float(np.linalg.norm(result.pair_forces[0])),
            "contact_area_mm2": result.contact_area_mm2,
        }
        if variant == "cold":
            peak = -comm.allreduce(float(sigma.min(initial=0.0)), op=MPI.MIN)
            reference = {"sigma": sigma, "peak": peak, "state": gathered(result.state, comm)}
        apart = comm.allreduce(float(np.max(np.abs(sigma - reference["sigma"]))), op=MPI.MAX)
        entry["sigma_h_apart_of_peak"] = apart / reference["peak"]
        solver.destroy()
        results.append(entry)
    cold = results[0]
    for entry in results:
        entry["time_of_cold"] = entry["pose_s"] / cold["pose_s"]
    return {"case": name, "pose": case.pose, "after_step": case.after_step, "variants": results}


def markdown(result: dict) -> str:
    lines = [
        f"A 3D pose solved cold and from the starts and preconditioners a faster solver "
        f"could give it (benchmarks/pose_levers.py, code {result['code']}, "
        f"{result['ranks']} ranks).",
        "",
        "| case | variant | passes | Krylov it. | s | of cold | sigma_h apart (of peak) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in result["cases"]:
        for v in c["variants"]:
            lines.append(
                f"| {c['case']} | {v['variant']} | {v['active_set_iterations']} | "
                f"{v['krylov_iterations']} | {v['pose_s']:.1f} | {v['time_of_cold']:.2f} | "
                f"{100 * v['sigma_h_apart_of_peak']:.2f} % |"
            )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    run_cases(list(CASES), measure, markdown, "pose-levers", __doc__)
