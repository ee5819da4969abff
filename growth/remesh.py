"""Remesh a grown joint through Gmsh, keeping every body and surface tag.

The boundary mesh of each rudiment is kept node for node (so its volume, its
shape and its tags are exactly those of the grown body) and Gmsh fills the
interior anew; element sizes follow the boundary. The capsule, which never
grows or moves, is rebuilt around the grown rudiments: its outer surface as
it was, its inner surface a copy of the rudiments' boundary (its own nodes,
so the interfaces stay contact interfaces).

3D: each tagged surface becomes a discrete Gmsh surface, closed shells make
surface loops, and a volume is meshed inside. 2D: the boundary segments,
chained into closed loops, become Gmsh lines of one element each, bounding a
plane surface.

Contact zones (models/refinement.py), recomputed on the grown shape by the
caller, refine the new mesh. In 2D a boundary segment longer than the size
its zone asks for is split along its chord: the contact is resolved again,
though the outline between its old nodes stays straight. In 3D the boundary
triangles are kept as they were (their refinement is that of the mesh they
came from) and only the interior follows the zones.
"""

from __future__ import annotations

import gmsh
import numpy as np

from models.mesh import JointMesh, distribute, gather_tagged_nodes, gmsh_session, segment_loops
from models.refinement import Zone, add_size_fields, size_at
from models.tags import RUDIMENTS, SURFACES_OF, Body, Surface


def _node_block(ids: np.ndarray, coords: dict, offset: int) -> tuple[np.ndarray, np.ndarray]:
    unique = np.unique(ids)
    return unique + offset + 1, np.array([coords[i] for i in unique.tolist()]).ravel()


def _build_3d(facets, coords, has_capsule: bool) -> None:
    """Discrete surfaces per tag (and per rudiment copy), volumes inside."""
    model = gmsh.model
    offset = 0
    copy_offset = max(coords) + 1
    shells, copies = {}, {}
    for body in RUDIMENTS:
        surfaces = [s for s in SURFACES_OF[body] if s in facets]
        ids = np.concatenate([facets[s] for s in surfaces])
        entities = []
        for s in surfaces:
            e = model.addDiscreteEntity(2)
            if not entities:
                model.mesh.addNodes(2, e, *_node_block(ids, coords, offset))
            model.mesh.addElementsByType(e, 2, [], (facets[s] + offset + 1).ravel())
            entities.append((s, e))
        shells[body] = entities
        if has_capsule:
            e = model.addDiscreteEntity(2)
            model.mesh.addNodes(2, e, *_node_block(ids, coords, copy_offset))
            model.mesh.addElementsByType(e, 2, [], (ids + copy_offset + 1).ravel())
            copies[body] = e
    groups: dict[int, list[int]] = {}
    for body, entities in shells.items():
        loop = model.geo.addSurfaceLoop([e for _, e in entities])
        groups.setdefault(body, []).append(model.geo.addVolume([loop]))
        for s, e in entities:
            groups.setdefault(("surface", s), []).append(e)
    if has_capsule:
        outer = model.addDiscreteEntity(2)
        ids = facets[Surface.CAPSULE_OUTER]
        model.mesh.addNodes(2, outer, *_node_block(ids, coords, offset))
        model.mesh.addElementsByType(outer, 2, [], (ids + offset + 1).ravel())
        loops = [model.geo.addSurfaceLoop([outer])] + [
            model.geo.addSurfaceLoop([copies[b]]) for b in RUDIMENTS
        ]
        groups[Body.CAPSULE] = [model.geo.addVolume(loops)]
        groups[("surface", Surface.CAPSULE_OUTER)] = [outer]
        groups[("surface", Surface.CAPSULE_INNER)] = [copies[b] for b in RUDIMENTS]
    model.geo.synchronize()
    for key, entities in groups.items():
        if isinstance(key, tuple):
            model.addPhysicalGroup(2, entities, tag=int(key[1]))
        else:
            model.addPhysicalGroup(3, entities, tag=int(key))


def _build_2d(facets, coords, has_capsule: bool, wanted_size) -> None:
    """Lines along the chained boundary, plane surfaces. A line stays one element
    unless `wanted_size` (mm, at its midpoint) is shorter than it."""
    geo = gmsh.model.geo
    groups: dict[int, list[int]] = {}

    def outline(segments, tags):
        """Geo points, lines and curve loops of a set of closed boundaries."""
        lengths = {}
        for a, b in segments.tolist():
            h = float(np.linalg.norm(coords[a] - coords[b]))
            for n in (a, b):
                lengths[n] = min(lengths.get(n, h), h)
        points = {n: geo.addPoint(*coords[n][:2], 0.0, lengths[n]) for n in lengths}
        curve_loops = []
        for loop in segment_loops(segments):
            lines = []
            node = segments[loop[0]][0]  # segment_loops walks from here
            for i in loop:
                a, b = segments[i]
                start, end = (a, b) if a == node else (b, a)
                line = geo.addLine(points[start], points[end])
                middle = np.pad(0.5 * (coords[start][:2] + coords[end][:2]), (0, 1))[None, :]
                if wanted_size(middle)[0] >= np.linalg.norm(coords[start] - coords[end]):
                    geo.mesh.setTransfiniteCurve(line, 2)
                groups.setdefault(("surface", tags[i]), []).append(line)
                lines.append(line)
                node = end
            curve_loops.append(geo.addCurveLoop(lines))
        return curve_loops

    for body in RUDIMENTS:
        surfaces = [s for s in SURFACES_OF[body] if s in facets]
        segments = np.concatenate([facets[s] for s in surfaces])
        tags = np.concatenate([[int(s)] * len(facets[s]) for s in surfaces])
        groups[body] = [geo.addPlaneSurface(outline(segments, tags))]
    if has_capsule:
        outer = outline(
            facets[Surface.CAPSULE_OUTER],
            [int(Surface.CAPSULE_OUTER)] * len(facets[Surface.CAPSULE_OUTER]),
        )
        inner_segments = np.concatenate(
            [facets[s] for b in RUDIMENTS for s in SURFACES_OF[b] if s in facets]
        )
        # The capsule's own copy of the rudiment outlines: fresh points.
        holes = outline(inner_segments, [int(Surface.CAPSULE_INNER)] * len(inner_segments))
        groups[Body.CAPSULE] = [geo.addPlaneSurface(outer + holes)]
    geo.synchronize()
    for key, entities in groups.items():
        if isinstance(key, tuple):
            gmsh.model.addPhysicalGroup(1, entities, tag=int(key[1]))
        else:
            gmsh.model.addPhysicalGroup(2, entities, tag=int(key))


def remesh(jm: JointMesh, zones: list[Zone] = (), rank: int = 0) -> JointMesh:
    """A new mesh of the joint in its current shape, on the same ranks (see the module docstring).

    Args:
        jm: the grown joint's mesh.
        zones: the contact zones of its shape, to refine about.
        rank: where Gmsh runs.

    Returns:
        The new mesh and its tags. A Gmsh failure raises models.MeshError on every rank.
    """
    comm = jm.mesh.comm
    gathered = gather_tagged_nodes(jm.mesh, jm.facet_tags, rank)
    joint = jm.joint
    zones = list(zones)

    def wanted_size(points):
        return size_at(points, zones, joint.mesh, joint.rudiment.radius_mm)

    def mesh_it():
        by_tag, coords = gathered
        facets = {Surface(s): ids for s, ids in by_tag.items()}
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.Algorithm3D", 1)
        gmsh.option.setNumber("Mesh.Optimize", 1)
        if joint.dim == 3:
            _build_3d(facets, coords, joint.capsule is not None)
        else:
            _build_2d(facets, coords, joint.capsule is not None, wanted_size)
        fields = add_size_fields(zones, joint.mesh, joint.rudiment.radius_mm)
        if fields:
            smallest = gmsh.model.mesh.field.add("Min")
            gmsh.model.mesh.field.setNumbers(smallest, "FieldsList", fields)
            gmsh.model.mesh.field.setAsBackgroundMesh(smallest)
        gmsh.model.mesh.generate(joint.dim)

    with gmsh_session(comm, "remesh", rank) as session:
        session.on_rank(mesh_it, f"Gmsh could not remesh the grown {joint.kind}-{joint.dim}d")
        return distribute(joint, comm, rank)
