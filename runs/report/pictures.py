"""Off-screen pictures with pyvista: distributed dolfinx meshes, and panels of
meshes framed alike, with a scale bar, encoded as PNG or GIF in memory.

Each rank contributes its owned cells to gather_grid; rank 0 assembles one
grid and renders it, so a picture of a 2-rank run shows the whole mesh, and
its partition. The panels of `render` are drawn with a parallel projection
and a camera fixed by a View, so that one View gives every picture of a kind
of joint the same framing and the same scale in mm.
"""

from __future__ import annotations

import io
import math
import pathlib
from dataclasses import dataclass, field

import dolfinx
import dolfinx.plot
import numpy as np


def gather_grid(mesh: dolfinx.mesh.Mesh, cell_values: dict[str, np.ndarray]):
    """A pyvista grid of the whole mesh on rank 0 (None elsewhere).

    `cell_values` maps a name to one value per local cell (owned first); the
    grid also carries the owning rank of every cell as "rank"."""
    import pyvista

    comm, tdim = mesh.comm, mesh.topology.dim
    owned = mesh.topology.index_map(tdim).size_local
    topology, cell_types, x = dolfinx.plot.vtk_mesh(mesh, tdim, np.arange(owned, dtype=np.int32))
    values = {k: np.asarray(v[:owned]) for k, v in cell_values.items()}
    pieces = comm.gather((topology, cell_types, x, values), root=0)
    if comm.rank != 0:
        return None
    cells, types, points, data = [], [], [], {k: [] for k in cell_values} | {"rank": []}
    offset = 0
    for rank, (top, ctype, xr, vals) in enumerate(pieces):
        if len(ctype):
            per_cell = top.reshape(len(ctype), -1).copy()
            per_cell[:, 1:] += offset
            cells.append(per_cell.ravel())
        types.append(ctype)
        points.append(xr)
        offset += len(xr)
        for k, v in vals.items():
            data[k].append(v)
        data["rank"].append(np.full(len(ctype), rank, dtype=np.int32))
    grid = pyvista.UnstructuredGrid(np.concatenate(cells), np.concatenate(types), np.vstack(points))
    for k, v in data.items():
        grid.cell_data[k] = np.concatenate(v)
    return grid


def render_bodies(grid, path: pathlib.Path, title: str, dim: int) -> None:
    """Two panels: the bodies (3D: the rudiments cut along the sagittal
    plane; 2D: with the capsule translucent) and the MPI partition."""
    import pyvista

    shown = (
        grid if dim == 2 else grid.clip(normal="y", origin=(0, 0, 0), invert=False, crinkle=True)
    )
    plotter = pyvista.Plotter(off_screen=True, shape=(1, 2), window_size=(1600, 800))
    for column, (field_name, cmap) in enumerate((("body", "Set2"), ("rank", "coolwarm"))):
        plotter.subplot(0, column)
        body = np.asarray(shown.cell_data["body"])
        rudiments = shown.extract_cells(np.flatnonzero(body != 3))
        plotter.add_mesh(
            rudiments,
            scalars=field_name,
            cmap=cmap,
            show_edges=True,
            edge_color="dimgray",
            line_width=0.3,
            categories=True,
            show_scalar_bar=True,
            scalar_bar_args={"title": field_name, "n_labels": 0 if field_name == "body" else 2},
        )
        # In 3D the capsule would hide the section; it is drawn in 2D only.
        if dim == 2 and np.any(body == 3):
            capsule = shown.extract_cells(np.flatnonzero(body == 3))
            plotter.add_mesh(
                capsule,
                scalars=field_name,
                cmap=cmap,
                opacity=0.2,
                show_edges=True,
                edge_color="gray",
                line_width=0.2,
                show_scalar_bar=False,
            )
        plotter.add_text(f"{title}: {field_name}", font_size=11)
        if dim == 2:
            plotter.view_xy()
        else:
            plotter.view_xz(negative=False)
            plotter.camera.elevation = 20
            plotter.camera.azimuth = 30
        # Frame the joint, not the much larger capsule.
        plotter.reset_camera(bounds=rudiments.bounds)
        plotter.camera.zoom(0.9 if dim == 3 else 1.1)
    plotter.screenshot(str(path))
    plotter.close()


# -- Pictures in memory -------------------------------------------------------------------


@dataclass(frozen=True)
class Picture:
    """An encoded image: its bytes, MIME type and size in pixels."""

    data: bytes
    mime: str
    width: int
    height: int

    @classmethod
    def png(cls, image: np.ndarray) -> Picture:
        """A PNG of an RGB(A) array (rows, columns, channels)."""
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buffer, format="PNG")
        return cls(buffer.getvalue(), "image/png", image.shape[1], image.shape[0])

    @classmethod
    def gif(cls, frames: list[np.ndarray], frame_ms: int) -> Picture:
        """A looping GIF of RGB arrays of one size, `frame_ms` each."""
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, dtype=np.uint8)).convert("RGB") for f in frames]
        buffer = io.BytesIO()
        images[0].save(
            buffer, format="GIF", save_all=True, append_images=images[1:], duration=frame_ms, loop=0
        )
        return cls(buffer.getvalue(), "image/gif", frames[0].shape[1], frames[0].shape[0])

    @classmethod
    def figure(cls, fig, dpi: int) -> Picture:
        """A PNG of a matplotlib figure; its size is read back from the file."""
        from PIL import Image

        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi)
        width, height = Image.open(io.BytesIO(buffer.getvalue())).size
        return cls(buffer.getvalue(), "image/png", width, height)


# -- Panels framed alike ------------------------------------------------------------------


@dataclass(frozen=True)
class View:
    """A parallel-projection camera: it looks along `direction` with `up` up,
    at `centre`, and shows at least `half_width` x `half_height` mm about it."""

    direction: np.ndarray
    up: np.ndarray
    centre: np.ndarray
    half_width: float
    half_height: float

    @classmethod
    def framing(cls, bounds: list, direction, up, margin: float) -> View:
        """The view along `direction` that holds every box of `bounds`
        (pyvista bounds: xmin, xmax, ymin, ymax, zmin, zmax), `margin` times
        wider than they are.

        Raises:
            ValueError: if there is nothing to frame, or `up` lies along `direction`.
        """
        if not bounds:
            raise ValueError("nothing to frame: no bounds given")
        d = np.asarray(direction, dtype=float)
        d /= np.linalg.norm(d)
        u = np.asarray(up, dtype=float) - (np.asarray(up, dtype=float) @ d) * d
        if np.linalg.norm(u) < 1e-9:
            raise ValueError(f"up = {up} lies along the view direction {direction}")
        u /= np.linalg.norm(u)
        right = np.cross(d, u)
        b = np.asarray(bounds, dtype=float)
        low, high = b[:, 0::2].min(axis=0), b[:, 1::2].max(axis=0)
        corners = np.array(
            [
                [x, y, z]
                for x in (low[0], high[0])
                for y in (low[1], high[1])
                for z in (low[2], high[2])
            ]
        )
        extent = (
            [(corners @ e).min() for e in (right, u, d)],
            [(corners @ e).max() for e in (right, u, d)],
        )
        mid = [(a + c) / 2 for a, c in zip(*extent)]
        centre = mid[0] * right + mid[1] * u + mid[2] * d
        half = [(c - a) / 2 * margin for a, c in zip(*extent)]
        return cls(d, u, centre, max(half[0], 1e-6), max(half[1], 1e-6))

    @property
    def right(self) -> np.ndarray:
        return np.cross(self.direction, self.up)


@dataclass(frozen=True)
class Scale:
    """A colour scale shared by every panel that colours by one quantity."""

    title: str
    cmap: str
    low: float
    high: float


@dataclass
class Layer:
    """One mesh of a panel: coloured by the point data `scalars` on the Scale
    named `scale`, or plain `colour`; `lines` draws it as lines of that width.
    Only a `lit` layer is shaded: a section's colours are those of its scale."""

    mesh: object  # a pyvista data set
    scalars: str | None = None
    scale: str | None = None
    colour: str = "lightgray"
    opacity: float = 1.0
    lines: float | None = None
    lit: bool = False


@dataclass
class Panel:
    title: str
    layers: list[Layer] = field(default_factory=list)

    def bounds(self) -> list:
        return [layer.mesh.bounds for layer in self.layers if layer.mesh.n_points]


# The strip at the right of each panel that holds the colour bar and the
# scale bar, as a fraction of the panel's width.
STRIP = 0.2
TITLE_PX = 28  # the band at the top of each panel that holds its title


def round_length(span: float) -> float:
    """The round length (1, 2 or 5 times a power of ten) nearest below `span` (> 0)."""
    power = 10.0 ** math.floor(math.log10(span))
    return max(m * power for m in (1, 2, 5) if m * power <= span)


def render(
    rows: list[list[Panel]],
    view: View,
    scales: dict[str, Scale],
    panel_px: tuple[int, int],
) -> np.ndarray:
    """Render panels in rows, each through `view`, with a scale bar in mm.

    Args:
        rows: the panels, row by row (rows may be shorter than the longest).
        view: the camera of every panel.
        scales: the colour scales that the layers name.
        panel_px: (width, height) of one panel in pixels.

    Returns:
        The RGB image, (rows * height, columns * width, 3) uint8.
    """
    import pyvista

    columns = max(len(r) for r in rows)
    width, height = panel_px
    plotter = pyvista.Plotter(
        off_screen=True,
        shape=(len(rows), columns),
        window_size=(columns * width, len(rows) * height),
        border=False,
        lighting="three lights",  # the default lights from above: a face seen from below is black
    )
    plotter.set_background("white")
    # The scene fills the panel left of the strip and below the title; `scale` and
    # `visible` are half the panel's height and width in mm.
    top = TITLE_PX / height
    scale = max(view.half_height / (1 - top), view.half_width / ((1 - STRIP) * width / height))
    visible = scale * width / height
    focal = view.centre + view.right * visible * STRIP + view.up * scale * top
    strip = 2 * visible * STRIP
    bar = round_length(0.8 * strip)
    start = (
        focal
        + view.right * (visible - strip + 0.1 * strip)
        - view.up * 0.9 * scale
        - view.direction * scale
    )
    for i, row in enumerate(rows):
        for j, panel in enumerate(row):
            plotter.subplot(i, j)
            _draw(plotter, panel, scales, view)
            plotter.add_mesh(
                pyvista.Line(start, start + bar * view.right), color="black", line_width=4
            )
            plotter.add_point_labels(
                [start + bar / 2 * view.right + view.up * 0.08 * scale],
                [f"{bar:g} mm"],
                show_points=False,
                shape=None,
                font_size=12,
                text_color="black",
                always_visible=True,
            )
            plotter.add_text(
                panel.title, position=(8, height - TITLE_PX + 4), font_size=11, color="black"
            )
            plotter.camera_position = [focal - 10 * scale * view.direction, focal, view.up]
            plotter.camera.parallel_projection = True
            plotter.camera.parallel_scale = scale
            plotter.renderer.reset_camera_clipping_range()
    image = plotter.screenshot(return_img=True)
    plotter.close()
    return np.asarray(image, dtype=np.uint8)[..., :3]


def _draw(plotter, panel: Panel, scales: dict[str, Scale], view: View) -> None:
    for layer in panel.layers:
        if not layer.mesh.n_points:
            continue
        if layer.lines is not None:
            # Lifted towards the camera, so that an outline in the plane of a section shows.
            lifted = layer.mesh.translate(-view.direction * 1e-3 * view.half_height, inplace=False)
            plotter.add_mesh(lifted, color=layer.colour, line_width=layer.lines, lighting=False)
        elif layer.scale is not None:
            s = scales[layer.scale]
            plotter.add_mesh(
                layer.mesh,
                scalars=layer.scalars,
                cmap=s.cmap,
                clim=(s.low, s.high),
                opacity=layer.opacity,
                lighting=layer.lit,
                show_scalar_bar=True,
                scalar_bar_args={
                    "title": s.title,
                    "vertical": True,
                    "position_x": 1 - STRIP * 0.7,
                    "position_y": 0.25,
                    "width": STRIP * 0.3,
                    "height": 0.55,
                    "fmt": "%.3g",
                    "n_labels": 5,
                    "color": "black",
                    "title_font_size": 12,
                    "label_font_size": 11,
                },
            )
        else:
            plotter.add_mesh(
                layer.mesh, color=layer.colour, opacity=layer.opacity, lighting=layer.lit
            )
