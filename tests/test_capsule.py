"""The synovial capsule meshed about the rudiments in a pose (models/capsule.py), and
run in the mechanics (solvers/joint_pose.py, runs/simulate.py): its mesh, its contact,
1 against 2 ranks, and a run with it."""

import dataclasses

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI
from scipy.spatial import cKDTree

import models
from models.capsule import capsule_about, rudiment_values
from models.mesh import MeshError
from models.rigid import surface_vertices
from models.tags import RUDIMENTS, SURFACES_OF, Body, Surface
from runs import checkpoint
from runs import config as run_config
from runs.simulate import run
from runs.zones import initial_mesh
from solvers.joint_pose import into_pose, load_pose

POSES = {"45": {"sagittal_deg": 45.0}, "90": {"sagittal_deg": 90.0}}


def configuration(capsule=True, dim=2, steps=(1, 1), **capsule_keys):
    """A coarse hinge: `steps` static steps at 45 degrees, then dynamic ones at 45 and 90."""
    geometry = {"kind": "hinge", "dim": dim, "mesh": "coarse"}
    geometry["capsule"] = capsule_keys or capsule
    return run_config.parse(
        {
            "name": f"capsule-{capsule}",
            "geometry": geometry,
            "poses": POSES,
            "phases": [
                {"kind": "static", "steps": steps[0], "poses": ["45"]},
                {"kind": "dynamic", "steps": steps[1], "poses": ["45", "90"]},
            ],
            "growth": {
                "biological_share": 0.8,
                "integrator": "fixed",
                "substeps": 1,
                "max_strain_increment": 0.25,
            },
        }
    )


def posed(config, comm, pose="90"):
    """The run's first mesh with the distal rudiment in `pose` at first touch, and the
    pose's load direction."""
    jm = initial_mesh(config, comm)
    return jm, into_pose(jm, config.joint, config.joint_at(pose))


@pytest.fixture(scope="module", params=[2, 3], ids=["2d", "3d"])
def pose_mesh(request):
    comm = MPI.COMM_WORLD
    config = configuration(dim=request.param)
    jm, direction = posed(config, comm)
    return config, jm, capsule_about(jm, config.joint_at("90"), direction)


def loaded(jm, config, pose):
    """The pose of the run `config` loaded as the run loads it (runs/simulate.py)."""
    return load_pose(jm, config.joint, config.joint_at(pose), config.loading, config.solver, pose)


def test_the_rudiments_are_kept_node_for_node(pose_mesh):
    """A P1 field of the coordinates goes from the pose's mesh back to the rudiments'
    own mesh exactly: their nodes are the same nodes, where they stand."""
    _, jm, pose = pose_mesh
    gdim = jm.mesh.geometry.dim
    V = dolfinx.fem.functionspace(pose.jm.mesh, ("Lagrange", 1))
    W = dolfinx.fem.functionspace(jm.mesh, ("Lagrange", 1))
    x_at = W.tabulate_dof_coordinates()
    for i in range(gdim):
        f = dolfinx.fem.Function(V)
        f.interpolate(lambda x, i=i: x[i])
        assert np.abs(rudiment_values(pose, f, W) - x_at[:, i]).max() < 1e-12


def test_the_capsule_wraps_the_rudiments_outside_the_cavity(pose_mesh):
    """Its outer surface lies on the truncated sphere; its inner surface, away from the
    cavity, on the rudiments' boundary (its own nodes, at theirs); the cavity is taken
    out about the touch point."""
    config, jm, pose = pose_mesh
    capsule, gdim = config.joint.capsule, jm.mesh.geometry.dim
    rc, h = capsule.diameter_mm / 2, capsule.truncation_mm
    outer = surface_vertices(pose.jm.mesh, pose.jm.facet_tags, Surface.CAPSULE_OUTER)
    outer = outer.reshape(-1, gdim)
    on_sphere = np.abs(np.linalg.norm(outer, axis=1) - rc) < 1e-3 * rc
    on_plane = np.abs(np.abs(outer[:, -1]) - h) < 1e-9
    assert np.all(on_sphere | on_plane)
    inner = surface_vertices(pose.jm.mesh, pose.jm.facet_tags, Surface.CAPSULE_INNER)
    inner = inner.reshape(-1, gdim)
    boundary = surface_vertices(
        jm.mesh, jm.facet_tags, tuple(s for b in RUDIMENTS for s in SURFACES_OF[b])
    ).reshape(-1, gdim)
    distance, _ = cKDTree(boundary).query(inner)
    from_touch = np.linalg.norm(inner - pose.touch_point, axis=1)
    away = from_touch > capsule.cavity_mm + 4 * config.joint.mesh.size_mm
    assert away.sum() > 0.25 * len(inner)
    assert distance[away].max() < 1e-12
    # The cut face of the cavity: no capsule node nearer the touch than the cavity.
    assert from_touch.min() > 0.5 * capsule.cavity_mm
    assert pose.cavity_cells_removed > 0


@pytest.fixture(scope="module")
def forces():
    """The 2D hinge's pose at 90 degrees with and without the capsule, on COMM_WORLD,
    and with the capsule on rank 0 alone."""
    comm = MPI.COMM_WORLD
    out = {}
    for capsule in (True, False):
        config = configuration(capsule=capsule)
        out[capsule] = loaded(initial_mesh(config, comm), config, "90")
    serial = None
    if comm.rank == 0:
        config = configuration()
        serial = loaded(initial_mesh(config, MPI.COMM_SELF), config, "90")
    out["serial"] = comm.bcast(
        None if serial is None else (serial.force_mN, serial.capsule_force_mN), root=0
    )
    return out


def test_the_capsule_takes_little_of_the_load(forces):
    """3800 times softer than cartilage, the capsule carries a small but real share:
    the rudiments' contact force and peak compression move by less than 1 %."""
    with_capsule, without = forces[True], forces[False]
    share = with_capsule.capsule_force_mN / with_capsule.force_mN
    change = with_capsule.force_mN / without.force_mN - 1
    peak = with_capsule.peak_contact_MPa / without.peak_contact_MPa - 1
    print(f"\ncapsule force share {share:.2e}, force change {change:+.2e}, peak {peak:+.2e}")
    assert 1e-5 < share < 1e-2
    assert abs(change) < 1e-2 and abs(peak) < 1e-2
    assert without.capsule_force_mN == 0.0


def test_one_and_two_ranks_agree(forces):
    force, capsule_force = forces["serial"]
    print(
        f"\n1 vs {MPI.COMM_WORLD.size} ranks: force {forces[True].force_mN / force - 1:.1e}, "
        f"capsule force {forces[True].capsule_force_mN / capsule_force - 1:.1e}"
    )
    assert forces[True].force_mN == pytest.approx(force, rel=1e-6)
    assert forces[True].capsule_force_mN == pytest.approx(capsule_force, rel=1e-4)


def test_a_cavity_too_small_for_the_approach_is_named(comm):
    """With the cavity shrunk to nothing, the capsule between the heads is crushed."""
    config = configuration(cavity_mm=0.01)
    jm, direction = posed(config, comm, pose="45")
    with pytest.raises(MeshError, match=r"capsule\.cavity_mm = 0\.01 is out of range"):
        capsule_about(jm, config.joint_at("45"), direction)


def test_a_run_with_the_capsule(comm, shared_tmp_path):
    """A static and a dynamic step with the capsule: the capsule's force on every pose
    is recorded, and the run's own mesh holds the rudiments alone."""
    config = configuration()
    rows = run(config, shared_tmp_path / "capsule", comm=comm)
    assert [int(r["step"]) for r in rows] == [0, 1, 2]
    for row, poses in ((rows[1], ["45"]), (rows[2], ["45", "90"])):
        for name in poses:
            capsule, rudiments = (
                float(row[f"pose_{name}_{k}_mN"]) for k in ("capsule_force", "force")
            )
            assert 0 < capsule < 0.01 * rudiments
    last = shared_tmp_path / "capsule" / "checkpoint" / "step-0002.msh"
    jm = checkpoint.load(config.joint, last, comm)
    assert comm.allreduce(len(jm.cell_tags.find(int(Body.CAPSULE))), op=MPI.SUM) == 0


def test_the_cavity_is_a_checked_option():
    with pytest.raises(run_config.ConfigError, match=r"capsule\.cavity_mm = -1 .* allowed"):
        configuration(cavity_mm=-1)
    assert dataclasses.asdict(models.Capsule())["cavity_mm"] == 0.5
