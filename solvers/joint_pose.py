"""One load pose of a growing joint (docs/model.md section 2): what a growth step
takes of the mechanics.

The joint's mesh is in the start pose. The distal rudiment is turned into the
pose and brought along the pose's load direction to first touch
(solvers/loading.py), its loaded end pressed `indentation_mm` further, and the
frictionless contact problem solved (solvers/contact.py); with a capsule, the
capsule is meshed about the rudiments in the pose (models/capsule.py) and
takes part. Back come sigma_h at the rudiments' nodes, the contact force, the
peak compressions and the contact area (`Pose`), and the mesh is put back as
it was, so that every pose of a step starts from the same shape.

The joint, the loading and the solvers' numbers come as arguments: any
objects with the fields of `Loading` and `PoseSolvers` (growth/joint.py
passes those of a run's configuration, which nothing here imports).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import dolfinx
import numpy as np
from mpi4py import MPI
from scipy.spatial import cKDTree

import models
from models import Body, Surface
from models.capsule import capsule_about, rudiment_values
from models.layout import load_direction, pose_motion
from models.rigid import body_nodes, move, surface_vertices
from models.tags import FAR_END, PROXIMAL_CONTACT, RUDIMENTS, SURFACES_OF
from solvers.contact import ContactParameters, ContactSolver
from solvers.linear import LinearSolverParameters
from solvers.loading import bring_into_contact
from solvers.prolongators import SharedHierarchy
from solvers.warm_start import ContactState, gathered


class Loading(Protocol):
    """How a pose is pressed (a run's RunConfig.loading)."""

    indentation_mm: float  # past the rudiments' first touch


class PoseSolvers(Protocol):
    """The numbers of the solvers of a pose (a run's RunConfig.solver)."""

    contact: ContactParameters
    linear: LinearSolverParameters  # the contact solver's linear solver


class PoseError(RuntimeError):
    """A pose that cannot be loaded; the message names it. Raised on every rank alike."""


@dataclass
class Pose:
    """What one load pose of one step gave. Peaks are the largest compression
    -sigma_h (MPa) at the nodes: anywhere, within `near_mm` of the pressed
    contact facets, and within `near_mm` of the clamped and loaded ends (where
    the fixed boundary condition concentrates stress, the paper's Fig. 2)."""

    sigma_h: np.ndarray  # P1 nodal values, MPa
    force_mN: float
    peak_compression_MPa: float
    peak_contact_MPa: float
    peak_support_MPa: float
    contact_area_mm2: float
    active_set_iterations: int
    krylov_iterations: int
    capsule_force_mN: float = 0.0  # on the capsule from both rudiments
    # Seconds: into_pose_s (turn and bring to touch), capsule_s (its mesh), then the
    # contact solver's (ContactResult.timings: pairing, assembly, per active-set pass),
    # and solve_s, the whole of load_pose; with `floor`, floor_s and
    # floor_krylov_iterations: one cold elastic solve of the final operator.
    timings: dict = field(default_factory=dict)
    # The whole state the solve ended in (solvers/warm_start.py), for the pose's next solve;
    # None without solver.contact.warm_start. `warm`: whether this solve started from one.
    contact_state: ContactState | None = None
    warm: bool = False


# The pairs of a pose: the rudiments' own first (its touch sets the indentation), then
# the capsule's inner surface on each rudiment; the held surfaces, the capsule's last.
CONTACT_PAIRS = [
    (Surface.DISTAL_ARTICULAR, PROXIMAL_CONTACT),
    (Surface.CAPSULE_INNER, SURFACES_OF[Body.PROXIMAL]),
    (Surface.CAPSULE_INNER, SURFACES_OF[Body.DISTAL]),
]
FIXED = (FAR_END[Body.PROXIMAL], Surface.CAPSULE_OUTER)
BODIES = (*RUDIMENTS, Body.CAPSULE)

PEAK_BAND_OF_RADIUS = 0.25  # near_mm of Pose, in rudiment radii


def _peak_near(sigma_h: dolfinx.fem.Function, points: np.ndarray, near_mm: float) -> float:
    """Largest compression at the owned nodes within near_mm of any of `points`
    (the same on every rank), on every rank; 0 where none is near."""
    comm = sigma_h.function_space.mesh.comm
    n_owned = sigma_h.function_space.dofmap.index_map.size_local
    if len(points) == 0:
        return 0.0
    x = sigma_h.function_space.tabulate_dof_coordinates()[:n_owned, : points.shape[1]]
    distance, _ = cKDTree(points).query(x, distance_upper_bound=near_mm)
    near = sigma_h.x.array[:n_owned][np.isfinite(distance)]
    return -comm.allreduce(float(near.min(initial=0.0)), op=MPI.MIN)


def support_points(jm: models.JointMesh) -> np.ndarray:
    """The vertices of the clamped and loaded ends, the same on every rank."""
    ends = surface_vertices(jm.mesh, jm.facet_tags, tuple(FAR_END.values()))
    return ends.reshape(-1, jm.mesh.geometry.dim)


def into_pose(
    jm: models.JointMesh, joint: models.Joint, posed: models.Joint, label: str = ""
) -> np.ndarray:
    """Turn the distal rudiment of `jm` (in the start pose) into the pose and bring it
    along the pose's load direction to first touch; that direction.

    Args:
        jm: the joint's mesh, in the start pose; its distal rudiment is moved.
        joint: the joint in the start pose.
        posed: the joint in the pose (a run's RunConfig.joint_at(pose)).
        label: names the pose in errors.

    Returns:
        The load direction of the pose (gdim).

    Raises:
        PoseError: on every rank, naming `label`, if the grown rudiments no longer meet
            along the direction (a pose that could be pressed at the start, say, whose
            contact the growth has turned away).
    """
    mesh = jm.mesh
    Q, t = pose_motion(joint, posed)
    move(mesh, body_nodes(mesh, jm.cell_tags, Body.DISTAL), Q, t)
    direction = load_direction(posed)
    try:
        bring_into_contact(
            mesh,
            jm.cell_tags,
            jm.facet_tags,
            Body.DISTAL,
            Surface.DISTAL_ARTICULAR,
            PROXIMAL_CONTACT,
            direction,
        )
    except ValueError as error:  # the same on every rank: the surfaces are gathered
        k = joint.kinematics
        raise PoseError(
            f"{label}: pressed along {np.round(direction, 4).tolist()} (loading.direction = "
            f"{k.direction!r}, loading.pivot = {k.pivot!r}), the distal rudiment no longer "
            f"meets the proximal one in its grown shape: the pose cannot be loaded ({error})"
        ) from error
    return direction


def pose_solver(
    jm: models.JointMesh,
    contact: ContactParameters,
    linear: LinearSolverParameters,
    capsule: bool = False,
) -> ContactSolver:
    """The contact solver of a joint's mesh as it stands (in its pose): the rudiments'
    pair, and with `capsule` the capsule's (jm then being the capsule's mesh about them).

    Args:
        jm: the mesh, in the pose.
        contact: the contact solver's parameters.
        linear: its linear solver's.
        capsule: whether the capsule takes part.

    Returns:
        The solver; call destroy() when done.
    """
    bodies = slice(None) if capsule else slice(1)
    return ContactSolver(
        jm.mesh,
        jm.cell_tags,
        jm.facet_tags,
        {b: models.CAPSULE_TISSUE if b == Body.CAPSULE else models.CARTILAGE for b in BODIES},
        CONTACT_PAIRS[bodies],
        FIXED[bodies],
        FAR_END[Body.DISTAL],
        parameters=contact,
        linear_parameters=linear,
    )


def load_pose(
    jm: models.JointMesh,
    joint: models.Joint,
    posed: models.Joint,
    loading: Loading,
    solver_parameters: PoseSolvers,
    label: str,
    warm: ContactState | None = None,
    floor: bool = False,
    shared: SharedHierarchy | None = None,
) -> Pose:
    """Solve the contact problem of one pose; the mesh is left as it was.

    Args:
        jm: the joint's mesh, in the start pose.
        joint: the joint in the start pose (its capsule, if any, is meshed in the pose).
        posed: the joint in the pose (a run's RunConfig.joint_at(pose)).
        loading: how far the loaded end is pressed.
        solver_parameters: the contact solver's parameters and its linear solver's.
        label: names the pose in errors.
        warm: the state the pose's last solve ended in (Pose.contact_state), on a mesh
            of this topology; None starts from the rigid guess, as does a joint with a
            capsule.
        floor: also time the pose's floor, once solved: one elastic solve of its final
            operator (settled set and multipliers) from u = 0 with its preconditioner
            set up afresh, what any pose costs at least (benchmarks/pose_floor.py).
        shared: the multigrid hierarchy of the poses of this shape: the first pose
            that forms one keeps it there, the others solve on it turned into
            their pose (solvers/prolongators.py); not with a capsule, which is meshed
            anew in every pose. None: every pose forms its own.

    Returns:
        What the pose gave.

    Raises:
        PoseError: on every rank, if the pose cannot be pressed (`into_pose`) or the
            contact falls between the contact points.
        solvers.contact.ActiveSetError, solvers.linear.KrylovError: on every rank
            alike, from a failed solve.
    """
    mesh = jm.mesh
    x0 = mesh.geometry.x.copy()
    started = time.perf_counter()
    try:
        direction = into_pose(jm, joint, posed, label)
        posed_at = time.perf_counter()
        capsule = None
        if joint.capsule is not None:
            capsule = capsule_about(jm, posed, direction)
        meshed_at = time.perf_counter()
        solved = capsule.jm if capsule is not None else jm
        solver = pose_solver(
            solved, solver_parameters.contact, solver_parameters.linear, capsule is not None
        )
        shares = shared is not None and capsule is None
        rotation = pose_motion(joint, posed)[0]
        try:
            if shares and not shared.empty:
                bs = solver.V.dofmap.index_map_bs
                hierarchy = shared.for_pose(rotation, solver.loaded_body_blocks, bs)
                solver.use_hierarchy(hierarchy)
            # The capsule touches the rudiments from the start: the indentation is
            # measured from the rudiments' own touch, pair 0.
            result = solver.solve_past_touch(
                direction,
                loading.indentation_mm,
                label=label,
                pairs=(0,),
                warm=warm if capsule is None else None,
            )
            if shares and shared.empty:
                shared.keep(solver.hierarchy(), rotation)
            rudiment_pair = solver.pairs.pair == 0
            floor_timings = {}
            if floor:
                floor_started = time.perf_counter()
                its, _, _ = solver.solve_fixed_set(
                    result.load_displacement_mm, result.active, result.multiplier
                )
                floor_timings = {
                    "floor_s": time.perf_counter() - floor_started,
                    "floor_krylov_iterations": its,
                }
        finally:
            solver.destroy()
        if not result.pair_areas_mm2[0] > 0:
            # The indentation is imposed: no contact means the bodies passed through each
            # other unseen (a contact zone narrower than the spacing of the quadrature points).
            raise PoseError(
                f"{label}: no contact found after pressing {loading.indentation_mm} mm past "
                "first touch; the contact zone falls between the contact points: refine the mesh "
                f"(geometry.mesh, now {joint.mesh.size_mm} mm)"
            )
        # A capsule is meshed anew in every pose: its nodes' ids name other nodes each time.
        keeps_state = solver_parameters.contact.warm_start and capsule is None
        sigma_h = result.sigma_h
        if capsule is not None:
            sigma_h = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("Lagrange", 1)))
            sigma_h.x.array[:] = rudiment_values(capsule, result.sigma_h, sigma_h.function_space)
        sigma = sigma_h.x.array.copy()
        n_owned = sigma_h.function_space.dofmap.index_map.size_local
        peak = -mesh.comm.allreduce(float(sigma[:n_owned].min(initial=0.0)), op=MPI.MIN)
        near_mm = PEAK_BAND_OF_RADIUS * joint.rudiment.radius_mm
        pressed = result.pressure_mpa > 0
        pressed = np.concatenate(mesh.comm.allgather(solver.pairs.centre[pressed & rudiment_pair]))
        ends = support_points(jm)
        return Pose(
            sigma,
            1e3 * float(np.linalg.norm(result.pair_forces[0])),
            peak,
            _peak_near(sigma_h, pressed, near_mm),
            _peak_near(sigma_h, ends, near_mm),
            float(result.pair_areas_mm2[0]),
            result.active_set_iterations,
            int(sum(result.krylov_iterations)),
            1e3 * float(np.linalg.norm(result.pair_forces[1:].sum(axis=0))),
            {
                "into_pose_s": posed_at - started,
                "capsule_s": meshed_at - posed_at,
                **result.timings,
                "solve_s": time.perf_counter() - started - floor_timings.get("floor_s", 0.0),
                **floor_timings,
            },
            gathered(result.state, mesh.comm) if keeps_state else None,
            result.warm,
        )
    finally:
        mesh.geometry.x[:] = x0
