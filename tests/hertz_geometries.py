"""Two-body test geometries for the contact solver, tagged like models/.

Each builder returns (mesh, cell_tags, facet_tags). The proximal body lies
below z = 0 (y = 0 in 2D) and is fixed at its bottom; the distal body lies
above, a `gap_mm` away, and is loaded on its top. Meshes are graded towards
the initial contact point (the origin) so that the Hertz zone is resolved
without paying for it everywhere.
"""

import gmsh
import numpy as np
from mpi4py import MPI

from models.mesh import from_gmsh
from models.tags import Body, Surface


def _mesh(dim, h_contact, h_far, zone_mm):
    """Grade from h_contact within zone_mm of the origin to h_far at 6 zone_mm."""
    gmsh.model.occ.synchronize()
    field = gmsh.model.mesh.field
    point = gmsh.model.occ.addPoint(0, 0, 0)
    gmsh.model.occ.synchronize()
    distance = field.add("Distance")
    field.setNumbers(distance, "PointsList", [point])
    threshold = field.add("Threshold")
    field.setNumber(threshold, "InField", distance)
    field.setNumber(threshold, "SizeMin", h_contact)
    field.setNumber(threshold, "SizeMax", h_far)
    field.setNumber(threshold, "DistMin", zone_mm)
    field.setNumber(threshold, "DistMax", 6 * zone_mm)
    field.setAsBackgroundMesh(threshold)
    for option in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        gmsh.option.setNumber(f"Mesh.{option}", 0)
    gmsh.model.mesh.generate(dim)


class _Builder:
    """One Gmsh session that adds two bodies and hands a dolfinx mesh back."""

    def __init__(self, comm, dim):
        self.comm, self.dim = comm, dim
        self.bodies = []

    def __enter__(self):
        if self.comm.rank == 0:
            gmsh.initialize()
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add("contact-test")
        return self

    def __exit__(self, *exc):
        if self.comm.rank == 0:
            gmsh.finalize()

    def finish(self, h_contact, h_far, zone_mm):
        if self.comm.rank == 0:
            _mesh(self.dim, h_contact, h_far, zone_mm)
        return from_gmsh(self.comm, 0, self.dim)


def _tag(dim, entity, body, far_coordinate, near_coordinate, curved):
    """Physical groups of one body whose far end is the plane axial = far_coordinate.

    `curved` is True when the articular surface is the dome, the part of the
    boundary that reaches axial = near_coordinate (the pole) without being flat
    (a shaft behind the dome is lateral); otherwise the articular surface is the
    flat face at axial = near_coordinate.
    """
    proximal = body == Body.PROXIMAL
    end = Surface.PROXIMAL_FIXED if proximal else Surface.DISTAL_LOADED
    articular = Surface.PROXIMAL_ARTICULAR if proximal else Surface.DISTAL_ARTICULAR
    lateral = Surface.PROXIMAL_LATERAL if proximal else Surface.DISTAL_LATERAL
    gmsh.model.addPhysicalGroup(dim, [entity], int(body))
    groups = {end: [], articular: [], lateral: []}
    for _, b in gmsh.model.getBoundary([(dim, entity)], oriented=False):
        lo = np.array(gmsh.model.getBoundingBox(dim - 1, b)).reshape(2, 3)[:, dim - 1]
        flat = np.allclose(lo, lo[0], atol=1e-6)
        reaches_pole = np.isclose(lo, near_coordinate, atol=1e-4).any()
        if flat and np.isclose(lo[0], far_coordinate, atol=1e-6):
            groups[end].append(b)
        elif reaches_pole and flat != curved:
            groups[articular].append(b)
        else:
            groups[lateral].append(b)
    for tag, entities in groups.items():
        gmsh.model.addPhysicalGroup(dim - 1, entities, int(tag))


def _half_ball(dim, radius, centre_axial, upper, shaft=0.0):
    """Half disc (2D) or hemisphere (3D), flat face on axial = centre_axial, and behind
    that face a shaft of the same radius and length `shaft` (a capsule end)."""
    occ = gmsh.model.occ
    c = [0.0, 0.0, 0.0]
    c[dim - 1] = centre_axial
    ball = occ.addDisk(*c, radius, radius) if dim == 2 else occ.addSphere(*c, radius)
    box_lo = [-radius, -radius, -radius]
    box_lo[dim - 1] = centre_axial if upper else centre_axial - radius
    size = [2 * radius, 2 * radius, 2 * radius]
    size[dim - 1] = radius
    if dim == 2:
        cut = occ.addRectangle(box_lo[0], box_lo[1], 0, size[0], size[1])
    else:
        cut = occ.addBox(*box_lo, *size)
    (piece,), _ = occ.intersect([(dim, ball)], [(dim, cut)])
    if shaft <= 0:
        return piece[1]
    start = centre_axial - shaft if upper else centre_axial
    if dim == 2:
        tube = occ.addRectangle(-radius, start, 0, 2 * radius, shaft)
    else:
        tube = occ.addCylinder(0, 0, start, 0, 0, shaft, radius)
    (whole,), _ = occ.fuse([piece], [(dim, tube)])
    return whole[1]


def _block(dim, half_width, bottom, height):
    occ = gmsh.model.occ
    if dim == 2:
        return occ.addRectangle(-half_width, bottom, 0, 2 * half_width, height)
    return occ.addBox(-half_width, -half_width, bottom, 2 * half_width, 2 * half_width, height)


def sphere_on_sphere(
    comm=MPI.COMM_WORLD,
    dim=3,
    radius_mm=1.0,
    gap_mm=0.05,
    shaft_mm=0.0,
    h_contact_mm=0.02,
    h_far_mm=0.25,
    zone_mm=0.15,
):
    """Two equal hemispheres, domes facing, on shafts of length shaft_mm whose ends
    are fixed and loaded."""
    with _Builder(comm, dim) as b:
        if comm.rank == 0:
            lower = _half_ball(dim, radius_mm, -radius_mm, upper=True, shaft=shaft_mm)
            upper = _half_ball(dim, radius_mm, radius_mm + gap_mm, upper=False, shaft=shaft_mm)
            gmsh.model.occ.synchronize()
            _tag(dim, lower, Body.PROXIMAL, -radius_mm - shaft_mm, 0.0, curved=True)
            _tag(dim, upper, Body.DISTAL, radius_mm + gap_mm + shaft_mm, gap_mm, curved=True)
        return b.finish(h_contact_mm, h_far_mm, zone_mm)


def sphere_on_plane(
    comm=MPI.COMM_WORLD,
    dim=3,
    radius_mm=1.0,
    gap_mm=0.05,
    shaft_mm=0.0,
    half_width_mm=1.0,
    depth_mm=1.0,
    h_contact_mm=0.02,
    h_far_mm=0.25,
    zone_mm=0.15,
):
    """A hemisphere on a shaft of length shaft_mm (distal, loaded on its end) above a
    flat block (fixed below)."""
    with _Builder(comm, dim) as b:
        if comm.rank == 0:
            lower = _block(dim, half_width_mm, -depth_mm, depth_mm)
            upper = _half_ball(dim, radius_mm, radius_mm + gap_mm, upper=False, shaft=shaft_mm)
            gmsh.model.occ.synchronize()
            _tag(dim, lower, Body.PROXIMAL, -depth_mm, 0.0, curved=False)
            _tag(dim, upper, Body.DISTAL, radius_mm + gap_mm + shaft_mm, gap_mm, curved=True)
        return b.finish(h_contact_mm, h_far_mm, zone_mm)


def flat_on_flat(
    comm=MPI.COMM_WORLD,
    dim=3,
    half_width_mm=0.5,
    height_mm=2.0,
    gap_mm=0.05,
    h_proximal_mm=0.2,
    h_distal_mm=0.14,
):
    """Two equal slender blocks, end to end, meshed with different sizes (non-matching)."""
    with _Builder(comm, dim):
        if comm.rank == 0:
            lower = _block(dim, half_width_mm, -height_mm, height_mm)
            upper = _block(dim, half_width_mm, gap_mm, height_mm)
            gmsh.model.occ.synchronize()
            _tag(dim, lower, Body.PROXIMAL, -height_mm, 0.0, curved=False)
            _tag(dim, upper, Body.DISTAL, gap_mm + height_mm, gap_mm, curved=False)
            for body, h in ((lower, h_proximal_mm), (upper, h_distal_mm)):
                points = gmsh.model.getBoundary([(dim, body)], recursive=True)
                gmsh.model.mesh.setSize(points, h)
            gmsh.model.mesh.generate(dim)
        return from_gmsh(comm, 0, dim)
