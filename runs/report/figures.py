"""The figures of a run's report (docs/report.md): its fields and shapes as
pyvista pictures, the paper's Figs. 2-6.

A run's files are read back on one rank, without dolfinx: the checkpoints
(Gmsh .msh) with Gmsh, the field files (XDMF, whose HDF5 datasets PETSc's
HDF5 viewer reads). A file that is missing or unreadable does not stop the
report: the figure that needed it is left out and the run's `problems` name
the file.

The figures of a run:
- sigma_h in every pose (and their mean) of the first static and the first
  dynamic step, on the first sub-step's shape (Fig. 2): in 2D on the domain,
  in 3D on the sagittal section and on the surface. The distal rudiment is
  drawn turned into the pose at the rest gap: the 10 um past first touch,
  and the approach to it, are not drawn;
- in 3D, the same seen en face: each articular surface along its own axis
  from the joint (runs/report/en_face.py), on a scale that holds the peak;
- the chondrocyte density Cd (the biological rate), the mechanical rate and
  the total rate at the first step of each kind of phase;
- the sagittal views (3D) and sections at steps 0, 2 and 10 (Figs. 4-6), with
  the outline of a biological-only run at the same step over each rudiment
  that both runs start with alike; in 3D, each of those rudiments' articular
  surface en face, coloured by its height over the biological-only run's;
- the 3D ball and socket's last step in a rotated view (Fig. 5D);
- the growing joint, one frame a step, over its outline at step 0.

All figures of the runs of one kind (joint and dimension) that are rendered
together share their camera and their colour scales (`render_all`).

pyvista is imported where it is used, not when this module is.
"""

from __future__ import annotations

import math
import pathlib
import re
from dataclasses import dataclass, field
from xml.etree import ElementTree

import gmsh
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
from scipy.spatial import cKDTree

import models
from models import Body
from models.layout import pose_motion
from models.mesh import gmsh_session
from models.tags import RUDIMENTS
from models.validation import ParameterError, check, number, whole
from runs.checkpoint import CheckpointError, read_state
from runs.config import RunConfig, load
from runs.report import en_face
from runs.report.pictures import Layer, Panel, Picture, Scale, View, render

# -- A run's files ------------------------------------------------------------------------

STEP_NAME = re.compile(r"step-(\d+)(?:\.(\d+))?")


def progress_key(name: str) -> tuple[int, float]:
    """(step, sub-step) of a run file named step-NNNN[.K]; step-NNNN is the
    end of step N, after all its sub-steps (sub-step inf).

    Raises:
        ValueError: if `name` is not a step name.
    """
    match = STEP_NAME.fullmatch(name)
    if match is None:
        raise ValueError(f"{name!r} is not a step name (step-NNNN or step-NNNN.K)")
    return int(match[1]), int(match[2]) if match[2] else math.inf


class RunFileError(RuntimeError):
    """A file of a run that is missing or cannot be read."""

    def __init__(self, path: pathlib.Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = pathlib.Path(path), reason


@dataclass
class RunFolder:
    """A run's output folder as the report reads it: its configuration, how far
    it went (state.json), and the files it is missing, one sentence each."""

    folder: pathlib.Path
    config: RunConfig
    state: dict
    problems: list[str] = field(default_factory=list)
    _grids: dict = field(default_factory=dict, repr=False)

    @classmethod
    def open(cls, folder: pathlib.Path) -> RunFolder:
        """Raises:
        RunFileError: naming config.toml or state.json when either is missing or unreadable.
        """
        folder = pathlib.Path(folder)
        try:
            state = read_state(folder / "state.json")
        except CheckpointError as error:
            raise RunFileError(folder / "state.json", str(error)) from error
        if state is None:
            raise RunFileError(folder / "state.json", "missing: the folder holds no run")
        path = folder / "config.toml"
        if not path.is_file():
            raise RunFileError(path, "missing")
        try:
            config = load(path)
        except ParameterError as error:  # the configuration's, or one of its values
            raise RunFileError(path, str(error).removeprefix(f"{path}: ")) from error
        return cls(folder, config, state)

    @property
    def name(self) -> str:
        # The folder's: a run given another mesh level is named after it, not its file.
        return self.folder.name

    @property
    def dim(self) -> int:
        return self.config.joint.dim

    @property
    def kind(self) -> tuple[str, int]:
        """What runs that share a camera and colour scales have in common."""
        return self.config.joint.kind, self.dim

    @property
    def done(self) -> tuple[int, float]:
        """The progress key of the last completed (sub-)step."""
        return progress_key(pathlib.PurePath(self.state["mesh"]).stem)

    @property
    def completed_steps(self) -> int:
        return self.state["completed_steps"]

    def note(self, error: RunFileError) -> None:
        """Record a missing or unreadable file, named from the run's folder."""
        try:
            where = error.path.relative_to(self.folder)
        except ValueError:
            where = error.path
        message = f"{where}: {error.reason}"
        if message not in self.problems:
            self.problems.append(message)

    def listed(self, subfolder: str) -> dict[tuple[int, float], pathlib.Path]:
        """The step files (or folders) of `subfolder`, by progress key, up to
        the last completed one: what a stopped run left past its state is not its own."""
        found = {}
        for path in sorted((self.folder / subfolder).glob("step-*")):
            name = path.name.removesuffix(".msh").removesuffix(".csv")
            if STEP_NAME.fullmatch(name) and progress_key(name) <= self.done:
                found[progress_key(name)] = path
        return found

    def checkpoint(self, step: int):
        """The grid of the checkpoint at the end of `step`, or None (noted) if unreadable."""
        return self._read(self.folder / "checkpoint" / f"step-{step:04d}.msh", read_checkpoint)

    def fields(self, step: int):
        """The field grid of the first sub-step of `step` (None, noted, if its
        files are missing), with the bodies of the checkpoint it grew from as
        point data "body"."""
        folders = {k: p for k, p in self.listed("fields").items() if k[0] == step}
        checkpoints = self.listed("checkpoint")
        if folders:
            key = min(folders)
            path = folders[key]
        else:
            # Named as the run names it: sub-step 1 when the run's steps are cut.
            cut = any(k[1] != math.inf for k in checkpoints)
            key = (step, 1 if cut else math.inf)
            path = self.folder / "fields" / (f"step-{step:04d}" + (".1" if cut else ""))
        grid = self._read(path, read_fields)
        before = [k for k in checkpoints if k < key]
        shape = self._read(checkpoints[max(before)], read_checkpoint) if before else None
        if grid is None or shape is None:
            return None
        if "body" not in grid.point_data:
            grid.point_data["body"] = node_bodies(shape)[_nearest(shape.points, grid.points)]
        return grid

    def _read(self, path: pathlib.Path, reader):
        if path not in self._grids:
            try:
                self._grids[path] = reader(path)
            except RunFileError as error:
                self.note(error)
                self._grids[path] = None
        return self._grids[path]


def _nearest(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    return cKDTree(points).query(queries)[1]


def read_checkpoint(path: pathlib.Path):
    """A checkpoint's mesh as a pyvista grid, its bodies as cell data "body" (this rank alone).

    Raises:
        RunFileError: if the file is missing or holds no tagged mesh.
    """
    import pyvista

    path = pathlib.Path(path)
    if not path.is_file():
        raise RunFileError(path, "missing")
    with gmsh_session(MPI.COMM_SELF, "report"):
        try:
            gmsh.merge(str(path))
        except Exception as error:  # Gmsh raises a bare Exception with its log
            raise RunFileError(path, f"Gmsh cannot read it: {error}") from error
        dim = gmsh.model.getDimension()
        tags, x, _ = gmsh.model.mesh.getNodes()
        index = np.zeros(int(tags.max(initial=0)) + 1, dtype=np.int64)
        index[tags.astype(np.int64)] = np.arange(len(tags))
        cells, bodies = [], []
        for _, body in gmsh.model.getPhysicalGroups(dim):
            for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, body):
                for nodes in gmsh.model.mesh.getElements(dim, entity)[2]:
                    cells.append(index[nodes.astype(np.int64)].reshape(-1, dim + 1))
                    bodies.append(np.full(len(cells[-1]), body, dtype=np.int32))
    if not cells:
        raise RunFileError(path, f"no {dim}D cells with body tags")
    cell_type = pyvista.CellType.TRIANGLE if dim == 2 else pyvista.CellType.TETRA
    grid = pyvista.UnstructuredGrid({cell_type: np.vstack(cells)}, np.asarray(x).reshape(-1, 3))
    grid.cell_data["body"] = np.concatenate(bodies)
    return grid


def node_bodies(grid) -> np.ndarray:
    """The body of each point of a grid with cell data "body" (the bodies share no node)."""
    (connectivity,) = grid.cells_dict.values()  # one cell type: the run's triangles or tetrahedra
    body = np.zeros(grid.n_points, dtype=np.int32)
    body[connectivity.ravel()] = np.repeat(grid.cell_data["body"], connectivity.shape[1])
    return body


def read_fields(folder: pathlib.Path):
    """The nodal fields of one (sub-)step folder (fields.xdmf and its HDF5
    file) as a pyvista grid, each field as point data (this rank alone).

    Raises:
        RunFileError: naming the file that is missing or unreadable.
    """
    import pyvista

    xdmf = pathlib.Path(folder) / "fields.xdmf"
    if not xdmf.is_file():
        raise RunFileError(xdmf, "missing")
    try:
        domain = ElementTree.parse(xdmf).getroot().find("Domain")
        mesh = domain.find("Grid[@Name='mesh']")
        topology, geometry = mesh.find("Topology"), mesh.find("Geometry")
        references = {
            "topology": topology.find("DataItem").text,
            "geometry": geometry.find("DataItem").text,
        }
        for attribute in domain.iter("Attribute"):
            references[attribute.get("Name")] = attribute.find("DataItem").text
        cell_type = {"Triangle": pyvista.CellType.TRIANGLE, "Tetrahedron": pyvista.CellType.TETRA}[
            topology.get("TopologyType")
        ]
    except (ElementTree.ParseError, AttributeError, KeyError) as error:
        raise RunFileError(xdmf, f"not a field file of a run ({error!r})") from error
    data = _datasets(xdmf.parent, references)
    points = data.pop("geometry")
    points = np.hstack([points, np.zeros((len(points), 3 - points.shape[1]))])
    grid = pyvista.UnstructuredGrid({cell_type: data.pop("topology").astype(np.int64)}, points)
    for name, values in data.items():
        grid.point_data[name] = values.ravel()
    return grid


def _datasets(folder: pathlib.Path, references: dict[str, str]) -> dict[str, np.ndarray]:
    """The HDF5 datasets named "file.h5:/path" in `references`, as (n, block) arrays."""
    out, viewers = {}, {}
    try:
        for name, reference in references.items():
            file, _, dataset = reference.strip().partition(":")
            h5 = folder / file
            if h5 not in viewers:
                if not h5.is_file():
                    raise RunFileError(h5, "missing")
                viewers[h5] = PETSc.Viewer().createHDF5(str(h5), "r", comm=PETSc.COMM_SELF)
            vector = PETSc.Vec().create(comm=PETSc.COMM_SELF)
            vector.setName(dataset)
            try:
                vector.load(viewers[h5])
                out[name] = vector.getArray().copy().reshape(-1, vector.getBlockSize())
            except PETSc.Error as error:
                raise RunFileError(h5, f"cannot read the dataset {dataset} of {name}") from error
            finally:
                vector.destroy()
    finally:
        for viewer in viewers.values():
            viewer.destroy()
    return out


# -- Sections, outlines, poses ------------------------------------------------------------


def section(grid, dim: int):
    """The sagittal section (y = 0) of a 3D grid; a 2D grid is its own."""
    return grid if dim == 2 else grid.slice(normal="y", origin=(0.0, 0.0, 0.0))


def outline(grid, dim: int):
    """The boundary of the sagittal section of a grid, as lines."""
    return (
        section(grid, dim)
        .extract_surface()
        .extract_feature_edges(
            boundary_edges=True, feature_edges=False, manifold_edges=False, non_manifold_edges=False
        )
    )


def outline_segments(grid, dim: int) -> np.ndarray:
    """The outline of the sagittal section as segments (n, 2, 2) of (x, z) (2D: (x, y))."""
    lines = outline(grid, dim)
    ends = lines.lines.reshape(-1, 3)[:, 1:]
    return lines.points[ends][:, :, [0, 1 if dim == 2 else 2]]


def bodies_of(grid, bodies) -> object:
    """The cells of `grid` in any of `bodies` (cell data "body")."""
    keep = np.isin(np.asarray(grid.cell_data["body"]), [int(b) for b in bodies])
    return grid.extract_cells(np.flatnonzero(keep))


def posed(grid, config: RunConfig, pose: str):
    """A copy of a field grid with the distal rudiment (point data "body")
    turned into `pose` as the run turns it, at the rest gap."""
    rotation, shift = pose_motion(config.joint, config.joint_at(pose))
    out = grid.copy()
    dim = config.joint.dim
    distal = np.asarray(out.point_data["body"]) == int(Body.DISTAL)
    points = np.array(out.points)
    points[distal, :dim] = points[distal, :dim] @ rotation.T + shift
    out.points = points
    return out


def shared_bodies(joint: models.Joint, other: models.Joint) -> tuple[Body, ...]:
    """The rudiments that two joints build alike, where one's outline means
    something over the other's."""
    mine, theirs = models.layout(joint), models.layout(other)
    return tuple(
        b
        for b in RUDIMENTS
        if len(mine[b].apex) == len(theirs[b].apex)
        and np.allclose(mine[b].apex, theirs[b].apex)
        and np.allclose(mine[b].axis, theirs[b].axis)
        and (mine[b].length_mm, mine[b].radius_mm, mine[b].shape)
        == (theirs[b].length_mm, theirs[b].radius_mm, theirs[b].shape)
    )


# -- The figures of a run -----------------------------------------------------------------


@dataclass(frozen=True)
class FigureOptions:
    """What the paper leaves to the picture.

    shape_steps: the steps whose shapes are drawn (the paper's 0, 2, 10; the
        last completed step is added when a stopped run has not reached them);
    clip_percentile: each colour scale ends at this percentile of the values
        it shows over the runs of a kind (symmetric about 0 for sigma_h and the
        mechanical rate), so that the contact peak does not wash out the rest;
        beyond it the colours saturate;
    panel_px: (width, height) of one panel, pixels;
    margin: the framing's margin around the joint, a factor;
    rotated_deg: (azimuth about z from the sagittal view, elevation) of the
        3D ball and socket's rotated view (below: it shows the plate's face);
    frame_ms: the time each step of the animation stays, ms.
    """

    shape_steps: tuple[int, ...] = (0, 2, 10)
    clip_percentile: float = 99.0
    panel_px: tuple[int, int] = (460, 400)
    margin: float = 1.1
    rotated_deg: tuple[float, float] = (35.0, -30.0)
    frame_ms: int = 600

    def __post_init__(self):
        check(
            "shape_steps",
            self.shape_steps,
            isinstance(self.shape_steps, tuple) and len(self.shape_steps) > 0,
            "a non-empty tuple of steps",
        )
        for step in self.shape_steps:
            whole("shape_steps", step, 0)
        number("clip_percentile", self.clip_percentile, 50.0, 100.0)
        for px in self.panel_px:
            whole("panel_px", px, 64, 4000)
        number("margin", self.margin, 1.0, 3.0)
        number("rotated_deg", self.rotated_deg[0], -360.0, 360.0)
        number("rotated_deg", self.rotated_deg[1], -89.0, 89.0)
        whole("frame_ms", self.frame_ms, 20, 10000)


@dataclass
class Figure:
    """One picture (one frame) or an animation (several) of panel rows, seen
    through the kind's `view` ("sagittal", "rotated" or "en_face")."""

    key: str  # names it in the page: one word
    title: str
    caption: str
    frames: list[list[list[Panel]]]
    view: str = "sagittal"


@dataclass(frozen=True)
class Absent:
    """A figure the page cannot show, and why."""

    title: str
    reason: str


@dataclass(frozen=True)
class Quantity:
    name: str  # a panel's title
    bar: str  # the colour bar's title, one per quantity
    cmap: str
    symmetric: bool  # a diverging scale about 0
    clipped: bool = True  # its scale ends at FigureOptions.clip_percentile, else at the peak


QUANTITIES = {
    "sigma_h": Quantity("sigma_h", "sigma_h, kPa", "coolwarm", True),
    # The contact's peak is what an en-face view is for: not clipped.
    "sigma_h_peak": Quantity("sigma_h", "sigma_h, kPa", "coolwarm", True, clipped=False),
    "height": Quantity("height over biological-only", "height, um", "PuOr_r", True, clipped=False),
    "Cd": Quantity("Cd, the biological rate", "Cd, 1/step", "viridis", False),
    "rate_mechanical": Quantity("mechanical rate", "mech., 1/step", "PuOr", True),
    "rate_total": Quantity("total rate", "total, 1/step", "viridis", False),
}
BODY_COLOURS = {Body.PROXIMAL: "#8da0cb", Body.DISTAL: "#fc8d62"}
REFERENCE_COLOUR, INITIAL_COLOUR = "black", "#777777"


def _field_rows(grids: list[tuple[str, object]], scalars: str, scale: str, dim: int) -> list:
    """A row of field panels (2D), or rows of sections and surfaces (3D)."""
    if dim == 2:
        return [[Panel(title, [Layer(g, scalars, scale)]) for title, g in grids]]
    return [
        [Panel(f"{title}: section", [Layer(section(g, 3), scalars, scale)]) for title, g in grids],
        [
            Panel(f"{title}: surface", [Layer(g.extract_surface(), scalars, scale)])
            for title, g in grids
        ],
    ]


def _body_layers(grid, lit: bool = False) -> list[Layer]:
    return [Layer(bodies_of(grid, [b]), colour=BODY_COLOURS[b], lit=lit) for b in RUDIMENTS]


def first_step(config: RunConfig, kind: str) -> int | None:
    """The first step of a phase of `kind`, or None."""
    step = 1
    for phase in config.phases:
        if phase.kind == kind:
            return step
        step += phase.steps
    return None


def _reached(run: RunFolder, step: int) -> bool:
    return (step, 1) <= run.done


def _step_fields(run: RunFolder, kind: str, title: str):
    """The step, title and field grid of the first step of a phase of `kind`;
    an Absent when it is not there, None when the run has no such phase."""
    step = first_step(run.config, kind)
    if step is None:
        return None
    title = f"{title}, first {kind} step (step {step})"
    if not _reached(run, step):
        return Absent(title, f"the run stopped before step {step}")
    grid = run.fields(step)
    if grid is None:
        return Absent(title, f"the files of step {step} are missing (see above)")
    return step, title, grid


def sigma_figure(run: RunFolder, kind: str) -> Figure | Absent | None:
    """sigma_h in every pose, and their mean, of the first step of a static or dynamic phase."""
    found = _step_fields(run, kind, "sigma_h")
    if not isinstance(found, tuple):
        return found
    step, title, grid = found
    poses = list(run.config.phase_of_step(step).poses)
    grids = []
    for pose in poses + (["mean"] if len(poses) > 1 else []):
        name = f"sigma_h_{pose}_MPa"
        if name not in grid.point_data:
            run.note(RunFileError(run.folder / "fields", f"step {step} has no field {name}"))
            continue
        shown = (grid if pose == "mean" else posed(grid, run.config, pose)).copy()
        shown.point_data["sigma_h_kPa"] = 1e3 * np.asarray(grid.point_data[name])
        grids.append((f"pose {pose}" if pose != "mean" else "mean over the poses", shown))
    if not grids:
        return Absent(title, f"the fields of step {step} hold no sigma_h")
    where = "on the domain" if run.dim == 2 else "on the sagittal section and the surface"
    return Figure(
        f"sigma-{kind}",
        title,
        f"Hydrostatic stress sigma_h (kPa, tension positive) {where}, in each pose of step "
        f"{step} on the shape it started from; the distal rudiment is drawn turned into the "
        "pose at the rest gap (the approach and the 10 um past first touch are not drawn).",
        [_field_rows(grids, "sigma_h_kPa", "sigma_h", run.dim)],
    )


def en_face_figure(run: RunFolder, kind: str) -> Figure | Absent | None:
    """3D: sigma_h in every pose (and their mean) of the first step of a static or
    dynamic phase on each articular surface, seen en face from the joint."""
    if run.dim != 3:
        return None
    found = _step_fields(run, kind, "sigma_h en face")
    if not isinstance(found, tuple):
        return found
    step, title, grid = found
    poses = list(run.config.phase_of_step(step).poses)
    frames = models.layout(run.config.joint)
    # A plate's face is cut to where a head of the rudiment's radius can press it.
    reach = en_face.REACH_RADII * run.config.joint.rudiment.radius_mm
    # One face per rudiment, cut once: it carries every pose's field as point data.
    faces = {body: en_face.articular_face(grid, body, frames[body], reach) for body in RUDIMENTS}
    rows = {body: [] for body in RUDIMENTS}
    for pose in poses + (["mean"] if len(poses) > 1 else []):
        name = f"sigma_h_{pose}_MPa"
        if name not in grid.point_data:
            continue  # sigma_figure names it
        label = f"pose {pose}" if pose != "mean" else "mean over the poses"
        for body, row in rows.items():
            shown = faces[body].copy()
            shown.point_data["sigma_h_kPa"] = 1e3 * np.asarray(faces[body].point_data[name])
            row.append(
                Panel(
                    f"{body.name.lower()}, {label}", [Layer(shown, "sigma_h_kPa", "sigma_h_peak")]
                )
            )
    if not any(rows.values()):
        return Absent(title, f"the fields of step {step} hold no sigma_h")
    return Figure(
        f"en-face-{kind}",
        title,
        f"Hydrostatic stress sigma_h (kPa, tension positive) on each articular surface in "
        f"each pose of step {step}, seen from the joint along the rudiment's own axis "
        f"(the proximal with anterior up; the cells within {en_face.FACING_DEG:g} deg of "
        "facing the joint), on a scale that holds the peak.",
        [list(rows.values())],
        view="en_face",
    )


def growth_figure(run: RunFolder, kind: str) -> Figure | Absent | None:
    """Cd, the mechanical and the total growth rate at the first step of a phase of `kind`."""
    found = _step_fields(run, kind, "growth rates")
    if not isinstance(found, tuple):
        return found
    step, title, grid = found
    names = ("Cd_per_step", "growth_rate_biological", "growth_rate_mechanical")
    missing = [n for n in names if n not in grid.point_data]
    for name in missing:
        run.note(RunFileError(run.folder / "fields", f"step {step} has no field {name}"))
    if missing:
        return Absent(title, f"the fields of step {step} are incomplete")
    cd, biological, mechanical = (np.asarray(grid.point_data[n]) for n in names)
    shown = grid.copy()
    shown.point_data.update(
        {"Cd": cd, "rate_mechanical": mechanical, "rate_total": biological + mechanical}
    )
    quantities = (
        ["Cd", "rate_total"] if kind == "biological" else ["Cd", "rate_mechanical", "rate_total"]
    )
    rows = [[] for _ in range(run.dim - 1)]
    for quantity in quantities:
        panels = _field_rows([(QUANTITIES[quantity].name, shown)], quantity, quantity, run.dim)
        for row, more in zip(rows, panels):
            row += more
    return Figure(
        f"growth-{kind}",
        title,
        "The chondrocyte density Cd, which is the biological rate, and the rates per step "
        f"at the start of step {step}"
        + (" on the sagittal section and the surface" if run.dim == 3 else "")
        + ", in the start pose.",
        [rows],
    )


def shape_steps(run: RunFolder, options: FigureOptions) -> list[int]:
    """The shape steps the run reached, and its last completed step."""
    steps = [s for s in options.shape_steps if s <= run.completed_steps]
    return steps if run.completed_steps in steps else steps + [run.completed_steps]


def _reference(bio: RunFolder | None, run: RunFolder) -> tuple[Body, ...]:
    """The rudiments over which the biological-only run's outline is drawn."""
    return () if bio is None else shared_bodies(run.config.joint, bio.config.joint)


def _reference_lines(bio: RunFolder | None, run: RunFolder, step: int) -> list[Layer]:
    """The biological-only outline at `step` over the rudiments both runs build alike."""
    bodies = _reference(bio, run)
    grid = bio.checkpoint(step) if bodies and bio.completed_steps >= step else None
    if grid is None:
        return []
    return [Layer(outline(bodies_of(grid, bodies), bio.dim), colour=REFERENCE_COLOUR, lines=2.0)]


def _reference_caption(bio: RunFolder | None, run: RunFolder) -> str:
    bodies = _reference(bio, run)
    if not bodies:
        return ""
    which = " and ".join(b.name.lower() for b in bodies)
    return f" Black: the outline of the biological-only run {bio.name} ({which}) at the same step."


def shapes_figure(run: RunFolder, bio: RunFolder | None, options: FigureOptions):
    """The sagittal views (3D) and sections at the shape steps."""
    steps = shape_steps(run, options)
    title = "shapes at steps " + ", ".join(map(str, steps))
    views, sections = [], []
    for step in steps:
        grid = run.checkpoint(step)
        if grid is None:
            continue
        name = f"step {step}"
        sections.append(
            Panel(
                name if run.dim == 2 else f"{name}: section",
                _body_layers(section(grid, run.dim)) + _reference_lines(bio, run, step),
            )
        )
        views.append(Panel(f"{name}: sagittal view", _body_layers(grid.extract_surface(), True)))
    if not sections:
        return Absent(title, "their checkpoints are missing (see above)")
    return Figure(
        "shapes",
        title,
        ("The joint seen from the side and cut" if run.dim == 3 else "The joint")
        + " in its sagittal plane; proximal rudiment blue, distal orange."
        + _reference_caption(bio, run),
        [[views, sections] if run.dim == 3 else [sections]],
    )


def height_figure(run: RunFolder, bio: RunFolder | None, options: FigureOptions):
    """3D: each articular surface's height over the biological-only run's at the
    shape steps after the start, seen en face, on the rudiments both runs build alike."""
    bodies = _reference(bio, run)
    if run.dim != 3 or not bodies:
        return None
    steps = [s for s in shape_steps(run, options) if s > 0 and s <= bio.completed_steps]
    title = "height over biological-only growth, en face, at steps " + ", ".join(map(str, steps))
    if not steps:
        return Absent(title, f"{bio.name} has not reached a shape step after the start")
    frames = models.layout(run.config.joint)
    reach = en_face.REACH_RADII * run.config.joint.rudiment.radius_mm
    rows = {body: [] for body in bodies}
    for step in steps:
        grown, reference = run.checkpoint(step), bio.checkpoint(step)
        if grown is None or reference is None:
            continue
        for grid in (grown, reference):
            grid.point_data["body"] = node_bodies(grid)
        for body, row in rows.items():
            face = en_face.articular_face(grown, body, frames[body], reach)
            under = en_face.articular_face(reference, body, frames[body], reach)
            # Each from its own far end: a distal rudiment sits where its run's
            # realignment put it.
            lengthened = en_face.far_end(grown, body, frames[body]) - en_face.far_end(
                reference, body, frames[body]
            )
            face.point_data["height_um"] = 1e3 * (en_face.height_over(face, under) + lengthened)
            row.append(
                Panel(f"{body.name.lower()}, step {step}", [Layer(face, "height_um", "height")])
            )
    if not any(rows.values()):
        return Absent(title, "the checkpoints are missing (see above)")
    return Figure(
        "height",
        title,
        f"How far each articular surface stands out towards the joint beyond the surface of "
        f"the biological-only run {bio.name} at the same step, each measured from its own "
        "rudiment's far end (um, along the rudiment's axis; grey where that surface is not "
        "under it), seen en face as the sigma_h figures.",
        [list(rows.values())],
        view="en_face",
    )


def rotated_figure(run: RunFolder) -> Figure | Absent | None:
    """The 3D ball and socket's last step seen from below the plate (Fig. 5D)."""
    if run.config.joint.kind != "ball_and_socket" or run.dim != 3:
        return None
    title = f"rotated view, step {run.completed_steps}"
    grid = run.checkpoint(run.completed_steps)
    if grid is None:
        return Absent(title, "its checkpoint is missing (see above)")
    surface = grid.extract_surface()
    panels = [
        Panel("both rudiments", _body_layers(surface, lit=True)),
        Panel("the proximal plate", _body_layers(bodies_of(surface, [Body.PROXIMAL]), lit=True)),
    ]
    return Figure(
        "rotated",
        title,
        "The ball and socket in 3D, seen from below: both rudiments, and the proximal plate "
        "alone, whose joint face is the socket.",
        [[panels]],
        view="rotated",
    )


def animation(run: RunFolder, bio: RunFolder | None) -> Figure | Absent:
    """The sagittal section step by step, over the outline at step 0."""
    title = "the growing joint"
    start = run.checkpoint(0)
    if start is None:
        return Absent(title, "the first checkpoint is missing (see above)")
    initial = Layer(outline(start, run.dim), colour=INITIAL_COLOUR, lines=1.0)
    frames = []
    for step in range(run.completed_steps + 1):
        grid = run.checkpoint(step)
        if grid is None:
            continue
        phase = "start" if step == 0 else run.config.phase_of_step(step).kind
        layers = _body_layers(section(grid, run.dim)) + [initial]
        frames.append(
            [[Panel(f"step {step} ({phase})", layers + _reference_lines(bio, run, step))]]
        )
    return Figure(
        "animation",
        title,
        f"The sagittal section at steps 0 to {run.completed_steps}, one a frame, over its "
        "outline at step 0 (grey)." + _reference_caption(bio, run),
        frames,
    )


def figures(run: RunFolder, bio: RunFolder | None, options: FigureOptions) -> list[Figure | Absent]:
    """Every figure of a run, in the page's order, or why it is absent.

    Args:
        run: the run.
        bio: a biological-only run to outline, or None.
        options: the drawing's choices.

    Returns:
        The figures; the files they found missing are in run.problems.
    """
    made = [sigma_figure(run, kind) for kind in ("static", "dynamic")]
    made += [en_face_figure(run, kind) for kind in ("static", "dynamic")]
    made += [growth_figure(run, kind) for kind in ("static", "dynamic", "biological")]
    made += [shapes_figure(run, bio, options), height_figure(run, bio, options)]
    made += [rotated_figure(run), animation(run, bio)]
    return [f for f in made if f is not None]


# -- Rendering, with one camera and one set of scales for the runs of a kind ---------------


@dataclass(frozen=True)
class Rendered:
    key: str
    title: str
    caption: str
    picture: Picture


def _layers(figure: Figure):
    for frame in figure.frames:
        for row in frame:
            for panel in row:
                yield from panel.layers


def views(figures: list[Figure], dim: int, options: FigureOptions) -> dict[str, View]:
    """The views that frame every panel of `figures`."""
    bounds = {}
    for figure in figures:
        for frame in figure.frames:
            for row in frame:
                for panel in row:
                    bounds.setdefault(figure.view, []).extend(panel.bounds())
    directions = {"sagittal": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0))}
    if dim == 3:
        azimuth, elevation = np.radians(options.rotated_deg)
        eye = np.array(
            [
                np.cos(elevation) * np.sin(azimuth),
                -np.cos(elevation) * np.cos(azimuth),
                np.sin(elevation),
            ]
        )
        directions = {
            "sagittal": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            "rotated": (-eye, (0, 0, 1)),
            "en_face": (en_face.DIRECTION, en_face.UP),
        }
    return {
        name: View.framing(b, *directions[name], margin=options.margin)
        for name, b in bounds.items()
    }


def scales(figures: list[Figure], percentile: float) -> dict[str, Scale]:
    """The colour scales of the quantities that `figures` show, over all their values."""
    values = {}
    for figure in figures:
        for layer in _layers(figure):
            if layer.scale is not None and layer.mesh.n_points:
                values.setdefault(layer.scale, []).append(np.asarray(layer.mesh[layer.scalars]))
    out = {}
    for name, v in values.items():
        v, quantity = np.concatenate(v), QUANTITIES[name]
        kept = percentile if quantity.clipped else 100.0
        # NaN marks where a quantity has no value (a height without a surface under it).
        if quantity.symmetric:
            high = float(np.nanpercentile(np.abs(v), kept))
            low = -high
        else:
            low, high = (float(x) for x in np.nanpercentile(v, [100 - kept, kept]))
        if not high > low:  # a field that is one value everywhere
            low, high = low - 1e-12 - abs(low) * 1e-6, high + 1e-12 + abs(high) * 1e-6
        out[name] = Scale(quantity.bar, quantity.cmap, low, high)
    return out


def render_all(
    made: dict[str, list[Figure]], dims: dict[str, int], options: FigureOptions
) -> dict[str, list[Rendered]]:
    """Render the figures of runs of one kind with one camera per view and one
    scale per quantity.

    Args:
        made: the figures, by run name.
        dims: the dimension of the runs, by name (one kind: all alike).
        options: the drawing's choices.

    Returns:
        The pictures, by run name, in the figures' order.
    """
    everything = [f for figs in made.values() for f in figs]
    if not everything:
        return {name: [] for name in made}
    dim = next(iter(dims.values()))
    camera, colours = views(everything, dim, options), scales(everything, options.clip_percentile)
    out = {}
    for name, figs in made.items():
        out[name] = []
        for figure in figs:
            images = [
                render(frame, camera[figure.view], colours, options.panel_px)
                for frame in figure.frames
            ]
            picture = (
                Picture.gif(images, options.frame_ms) if len(images) > 1 else Picture.png(images[0])
            )
            out[name].append(Rendered(figure.key, figure.title, figure.caption, picture))
    return out
