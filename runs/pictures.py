"""Off-screen pictures of distributed dolfinx meshes with pyvista.

Each rank contributes its owned cells; rank 0 assembles one grid and renders
it, so a picture of a 2-rank run shows the whole mesh, and its partition.
"""

from __future__ import annotations

import pathlib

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
    for column, (field, cmap) in enumerate((("body", "Set2"), ("rank", "coolwarm"))):
        plotter.subplot(0, column)
        body = np.asarray(shown.cell_data["body"])
        rudiments = shown.extract_cells(np.flatnonzero(body != 3))
        plotter.add_mesh(
            rudiments,
            scalars=field,
            cmap=cmap,
            show_edges=True,
            edge_color="dimgray",
            line_width=0.3,
            categories=True,
            show_scalar_bar=True,
            scalar_bar_args={"title": field, "n_labels": 0 if field == "body" else 2},
        )
        # In 3D the capsule would hide the section; it is drawn in 2D only.
        if dim == 2 and np.any(body == 3):
            capsule = shown.extract_cells(np.flatnonzero(body == 3))
            plotter.add_mesh(
                capsule,
                scalars=field,
                cmap=cmap,
                opacity=0.2,
                show_edges=True,
                edge_color="gray",
                line_width=0.2,
                show_scalar_bar=False,
            )
        plotter.add_text(f"{title}: {field}", font_size=11)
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
