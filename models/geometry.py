"""Gmsh (OpenCASCADE) geometry of a joint, with physical groups and a size field.

`build(joint)` fills the current Gmsh model with the two bodies, each built
by its shape (models/bodies.py), and, when the joint has one, the synovial
capsule: a truncated sphere with the rudiments cut out of it. Bodies share
no surface, so the mesh keeps them apart and every interface between them is
a contact interface, never a bonded one.
"""

from __future__ import annotations

import gmsh
import numpy as np

from models.bodies import Shape
from models.frame import Frame
from models.kinds import KINDS
from models.layout import layout
from models.parameters import Joint
from models.refinement import Zone, add_size_fields
from models.tags import ARTICULAR, FAR_END, LATERAL, Body, Surface


def _capsule(joint: Joint, rudiments: list[int]) -> int:
    occ = gmsh.model.occ
    rc, h, d = joint.capsule.diameter_mm / 2, joint.capsule.truncation_mm, joint.dim
    if d == 3:
        ball, slab = occ.addSphere(0, 0, 0, rc), occ.addBox(-rc, -rc, -h, 2 * rc, 2 * rc, 2 * h)
    else:
        ball, slab = occ.addDisk(0, 0, 0, rc, rc), occ.addRectangle(-rc, -h, 0, 2 * rc, 2 * h)
    (truncated, _) = occ.intersect([(d, ball)], [(d, slab)])
    # Cut copies: cutting the rudiments themselves would make the capsule
    # share their surfaces, and so their mesh nodes (a bonded interface).
    (out, _) = occ.cut(truncated, occ.copy([(d, r) for r in rudiments]))
    return out[0][1]


def _body_surfaces(
    body: Body, tag: int, frame: Frame, shape: Shape, dim: int
) -> dict[Surface, list[int]]:
    """Sort a body's boundary by where its centre of mass falls along the axis:
    the articular surface where its shape says, the end at the length."""
    groups = {ARTICULAR[body]: [], FAR_END[body]: [], LATERAL[body]: []}
    tol = 1e-6 * frame.length_mm
    for _, s in gmsh.model.getBoundary([(dim, tag)], oriented=False):
        com = np.array(gmsh.model.occ.getCenterOfMass(dim - 1, s))[:dim]
        along = float((com - frame.apex) @ frame.axis)
        if shape.articular(frame, along, tol):
            groups[ARTICULAR[body]].append(s)
        elif abs(along - frame.length_mm) < tol:
            groups[FAR_END[body]].append(s)
        else:
            groups[LATERAL[body]].append(s)
    return groups


def _capsule_surfaces(joint: Joint, tag: int) -> dict[Surface, list[int]]:
    """Outer surfaces reach the sphere or a truncation plane; the rudiments,
    contained with clearance, reach neither."""
    rc, h, d = joint.capsule.diameter_mm / 2, joint.capsule.truncation_mm, joint.dim
    margin = 0.5 * joint.mesh.size_mm
    groups = {Surface.CAPSULE_INNER: [], Surface.CAPSULE_OUTER: []}
    for _, s in gmsh.model.getBoundary([(d, tag)], oriented=False):
        box = np.array(gmsh.model.getBoundingBox(d - 1, s)).reshape(2, 3)
        lateral = np.abs(box[:, : d - 1]).max()
        vertical = np.abs(box[:, d - 1]).max()
        outer = lateral > rc - margin or vertical > h - margin
        groups[Surface.CAPSULE_OUTER if outer else Surface.CAPSULE_INNER].append(s)
    return groups


def _size_field(
    joint: Joint,
    frames: dict[Body, Frame],
    volumes: dict[Body, int],
    surfaces: dict[Surface, list[int]],
    zones: list[Zone],
) -> None:
    """Fine at the articular surfaces, finer still in the contact zones,
    `far_ratio` coarser in the rest of each rudiment, grading to
    `capsule_ratio` coarser in the capsule."""
    f = gmsh.model.mesh.field
    d = joint.dim
    h = joint.mesh.size_mm
    h_far, h_capsule = h * joint.mesh.far_ratio, h * joint.mesh.capsule_ratio
    R = min(fr.radius_mm for fr in frames.values())
    entities = "SurfacesList" if d == 3 else "CurvesList"

    def threshold(surface_tags, size_min, size_max, dist_max, stop=False):
        dist = f.add("Distance")
        f.setNumbers(dist, entities, surface_tags)
        f.setNumber(dist, "Sampling", 100)
        thr = f.add("Threshold")
        f.setNumber(thr, "InField", dist)
        for key, value in (
            ("SizeMin", size_min),
            ("SizeMax", size_max),
            ("DistMin", 0.0),
            ("DistMax", dist_max),
            ("StopAtDistMax", int(stop)),
        ):
            f.setNumber(thr, key, value)
        return thr

    articular = surfaces[Surface.PROXIMAL_ARTICULAR] + surfaces[Surface.DISTAL_ARTICULAR]
    # Grades to h_far over one radius, and imposes nothing beyond it.
    fields = [threshold(articular, h, h_far, R, stop=True)]
    # Inside the rudiments the size never exceeds h_far.
    const = f.add("MathEval")
    f.setString(const, "F", repr(h_far))
    inside = f.add("Restrict")
    f.setNumber(inside, "InField", const)
    f.setNumbers(
        inside,
        "VolumesList" if d == 3 else "SurfacesList",
        [volumes[Body.PROXIMAL], volumes[Body.DISTAL]],
    )
    fields.append(inside)
    if joint.capsule is not None:
        rudiment_boundary = [
            s for key, tags in surfaces.items() if key < Surface.CAPSULE_INNER for s in tags
        ]
        fields.append(threshold(rudiment_boundary, h_far, h_capsule, 2 * R))
    fields += add_size_fields(zones, joint.mesh, joint.rudiment.radius_mm)
    smallest = f.add("Min")
    f.setNumbers(smallest, "FieldsList", fields)
    f.setAsBackgroundMesh(smallest)
    for option in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
        gmsh.option.setNumber(f"Mesh.{option}", 0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", h_capsule)


def build(joint: Joint, zones: list[Zone] = ()) -> None:
    """Create the geometry, physical groups and size field of `joint` in the
    current Gmsh model (call on one rank only), refined about `zones`."""
    d = joint.dim
    frames = layout(joint)
    shapes = KINDS[joint.kind].shapes
    occ = gmsh.model.occ
    volumes = {body: shapes[body].geometry(frame, d) for body, frame in frames.items()}
    if joint.capsule is not None:
        volumes[Body.CAPSULE] = _capsule(joint, [volumes[Body.PROXIMAL], volumes[Body.DISTAL]])
    occ.synchronize()

    surfaces: dict[Surface, list[int]] = {}
    for body, frame in frames.items():
        surfaces.update(_body_surfaces(body, volumes[body], frame, shapes[body], d))
    if joint.capsule is not None:
        surfaces.update(_capsule_surfaces(joint, volumes[Body.CAPSULE]))

    for body, tag in volumes.items():
        gmsh.model.addPhysicalGroup(d, [tag], tag=int(body), name=body.name.lower())
    for surface, tags in surfaces.items():
        if not tags:
            raise RuntimeError(
                f"geometry of {joint.kind}: no boundary classified as {surface.name}"
            )
        gmsh.model.addPhysicalGroup(d - 1, tags, tag=int(surface), name=surface.name.lower())

    _size_field(joint, frames, volumes, surfaces, list(zones))
    gmsh.option.setNumber("Mesh.Algorithm", 6)  # Frontal-Delaunay
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)  # Delaunay, deterministic
    gmsh.option.setNumber("Mesh.Optimize", 1)
