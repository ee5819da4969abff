"""XDMF output that ParaView opens: mesh, tags, displacement and sigma_h on P1 nodes."""

from __future__ import annotations

import pathlib

import dolfinx
from dolfinx import fem, io


def write_xdmf(
    path: str | pathlib.Path,
    u: fem.Function,
    sigma_h: fem.Function,
    cell_tags: dolfinx.mesh.MeshTags | None = None,
    facet_tags: dolfinx.mesh.MeshTags | None = None,
    time: float = 0.0,
) -> None:
    """Write the fields at the mesh nodes; P2 displacement is interpolated to P1 for XDMF."""
    mesh = u.function_space.mesh
    V1 = fem.functionspace(mesh, ("Lagrange", 1, (mesh.geometry.dim,)))
    u1 = fem.Function(V1, name="displacement_mm")
    u1.interpolate(u)
    sigma_h.name = "sigma_h_mpa"
    with io.XDMFFile(mesh.comm, str(path), "w") as xdmf:
        xdmf.write_mesh(mesh)
        mesh.topology.create_connectivity(mesh.topology.dim - 1, mesh.topology.dim)
        for tags in (cell_tags, facet_tags):
            if tags is not None:
                xdmf.write_meshtags(tags, mesh.geometry)
        xdmf.write_function(u1, time)
        xdmf.write_function(sigma_h, time)
