"""The articular surfaces seen en face (runs/report/en_face.py): on a 3D hinge's
first mesh, the surface cut out of each rudiment is its cap within 60 degrees of
the axis (area pi R^2 = 2 pi R^2 (1 - cos 60), its rim R sin 60 from the axis),
turned tip to the origin and axis onto +z, the same for both rudiments; and it
renders."""

import math
import pathlib

import numpy as np
import pytest

import models
from models import Body
from runs import checkpoint
from runs.report import en_face
from runs.report.figures import node_bodies, read_checkpoint
from runs.report.pictures import Layer, Panel, Scale, View, render


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """A 3D hinge's first mesh as the report reads a run's: saved as a checkpoint and
    read back (rank 0), each point's body and its height as point data."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    joint = models.hinge(dim=3, capsule=None, mesh=models.MeshSize(size_mm=0.05, contact_facets=0))
    path = comm.bcast(
        str(tmp_path_factory.mktemp("en-face") / "step-0000.msh") if comm.rank == 0 else None
    )
    checkpoint.save(models.create_mesh(joint, comm), pathlib.Path(path))
    comm.barrier()
    if comm.rank != 0:
        return joint, None
    g = read_checkpoint(pathlib.Path(path))
    g.point_data["body"] = node_bodies(g)
    g.point_data["height"] = g.points[:, 2]
    return joint, g


@pytest.mark.parametrize("body", [Body.PROXIMAL, Body.DISTAL])
def test_the_articular_face_is_the_cap_within_60_degrees_turned_onto_z(grid, body):
    joint, g = grid
    if g is None:
        return  # gathered on rank 0
    frame = models.layout(joint)[body]
    R = frame.radius_mm
    face = en_face.articular_face(g, body, frame)
    area = float(face.compute_cell_sizes(length=False, volume=False).cell_data["Area"].sum())
    # The cells cut at 60 degrees come whole or not at all (0.3-0.5 % here).
    assert area == pytest.approx(math.pi * R**2, rel=0.03)
    points = np.asarray(face.points)
    rho = np.linalg.norm(points[:, :2], axis=1)
    assert points[:, 2].min() == pytest.approx(0.0, abs=1e-3)  # the tip at the origin
    assert np.all(points[:, 2] <= R * (1 - math.cos(math.pi / 3)) + 0.05)
    assert rho.max() == pytest.approx(R * math.sin(math.pi / 3), abs=0.05)
    # Point data comes along: each point keeps its own height in the start pose.
    assert "height" in face.point_data


def test_a_face_stands_out_by_how_far_the_other_lies_behind_it(grid):
    """The proximal face against itself moved 7 um away from the joint (+z): every
    point stands 7 um out, where the moved face lies under it; against itself, 0."""
    joint, g = grid
    if g is None:
        return
    face = en_face.articular_face(g, Body.PROXIMAL, models.layout(joint)[Body.PROXIMAL])
    behind = face.translate((0.0, 0.0, 0.007), inplace=False)
    height = en_face.height_over(face, behind)
    assert np.mean(np.isfinite(height)) > 0.95  # the rim's points may fall off the edge
    assert np.nanmax(np.abs(height - 0.007)) < 1e-9
    assert np.nanmax(np.abs(en_face.height_over(face, face))) < 1e-9


@pytest.mark.parametrize("body", [Body.PROXIMAL, Body.DISTAL])
def test_a_rudiments_far_end_lies_its_length_from_its_tip(grid, body):
    joint, g = grid
    if g is None:
        return
    frame = models.layout(joint)[body]
    assert en_face.far_end(g, body, frame) == pytest.approx(frame.length_mm, abs=1e-9)


def test_the_rotation_turns_any_axis_onto_z():
    rng = np.random.default_rng(1)
    for a in [*rng.normal(size=(5, 3)), np.array([0, 0, 1.0]), np.array([0, 0, -1.0])]:
        Q = en_face.onto_z(a)
        assert np.allclose(Q @ (a / np.linalg.norm(a)), [0, 0, 1])
        assert np.allclose(Q @ Q.T, np.eye(3)) and np.linalg.det(Q) == pytest.approx(1.0)


def test_both_faces_render_in_one_view(grid):
    joint, g = grid
    if g is None:
        return
    frames = models.layout(joint)
    faces = {b: en_face.articular_face(g, b, frames[b]) for b in (Body.PROXIMAL, Body.DISTAL)}
    panels = [Panel(b.name, [Layer(f, "height", "h")]) for b, f in faces.items()]
    view = View.framing(
        [p for panel in panels for p in panel.bounds()], en_face.DIRECTION, en_face.UP, 1.1
    )
    image = render([panels], view, {"h": Scale("z, mm", "viridis", -2.0, 2.0)}, (200, 200))
    # Most of each panel's disc is drawn: not the white background.
    drawn = np.mean(np.any(image < 240, axis=2))
    assert drawn > 0.15


GEOMETRY_3D = """
[geometry]
kind = "hinge"
dim = 3
mesh = "coarse"
capsule = false
"""
HINGE_3D = (
    'name = "hinge-3d-coarse"'
    + GEOMETRY_3D
    + """[poses]
45 = { sagittal_deg = 45.0 }
90 = { sagittal_deg = 90.0 }
[[phases]]
kind = "static"
steps = 1
poses = ["45"]
[[phases]]
kind = "dynamic"
steps = 1
poses = ["45", "90"]
[growth]
biological_share = 0.8
integrator = "fixed"
substeps = 1
max_strain_increment = 0.25
"""
)
BIOLOGICAL_3D = (
    'name = "biological-3d"'
    + GEOMETRY_3D
    + """[poses]
45 = { sagittal_deg = 45.0 }
[[phases]]
kind = "biological"
steps = 2
[growth]
integrator = "fixed"
substeps = 1
"""
)


@pytest.fixture(scope="module")
def runs3d(tmp_path_factory):
    """A coarse 3D hinge (a static step at 45 deg, a dynamic one at 45 and 90) and
    biological-only growth of the same geometry, two steps each, run from their files
    as a user runs them, for the report to read."""
    from mpi4py import MPI

    from runs import config as run_config
    from runs.simulate import run

    comm = MPI.COMM_WORLD
    top = pathlib.Path(
        comm.bcast(str(tmp_path_factory.mktemp("runs3d")) if comm.rank == 0 else None)
    )
    names = []
    for text in (HINGE_3D, BIOLOGICAL_3D):
        path = top / f"{len(names)}.toml"
        if comm.rank == 0:
            path.write_text(text)
        comm.barrier()
        config = run_config.load(path)
        run(config, top / config.name, comm=comm)
        names.append(config.name)
    return top, *names


def test_a_3d_run_shows_its_surfaces_en_face_and_their_height_over_biological_growth(runs3d):
    from mpi4py import MPI

    from runs.report.figures import Figure, FigureOptions, RunFolder, figures, render_all

    if MPI.COMM_WORLD.rank != 0:
        return  # the report reads and renders on rank 0
    top, hinge, bio = runs3d
    run, reference = RunFolder.open(top / hinge), RunFolder.open(top / bio)
    options = FigureOptions(shape_steps=(0, 1, 2))
    made = {f.key: f for f in figures(run, reference, options) if isinstance(f, Figure)}
    assert {"en-face-static", "en-face-dynamic", "height"} <= set(made)
    # The dynamic step: a row per rudiment, a column per pose (45, 90) and their mean.
    assert [len(row) for row in made["en-face-dynamic"].frames[0]] == [3, 3]
    heights = [
        np.asarray(p.layers[0].mesh["height_um"]) for row in made["height"].frames[0] for p in row
    ]
    # Loaded growth differs from biological-only growth where the rudiments press.
    assert max(np.nanmax(np.abs(h)) for h in heights) > 0.1
    rendered = render_all({run.name: list(made.values())}, {run.name: 3}, options)[run.name]
    assert {r.key for r in rendered} == set(made)
