"""The synovial capsule about the rudiments in one pose (docs/model.md section 1).

The paper keeps "the size and shape of the synovial capsule ... the same for
the entire simulation", while the distal rudiment moves from pose to pose and
both rudiments grow. So the capsule is meshed anew about the rudiments in
every pose, and the rudiments' own mesh, on whose nodes the growth law reads
sigma_h, is kept node for node:

1. The rudiments stand in the pose with the distal one backed off from its
   first touch along the load direction by one articular element
   (`mesh.size_mm`, at most the rest gap): far enough for Gmsh to mesh
   between the heads, near enough that following the approach strains the
   capsule little.
   Gmsh fills the truncated sphere about them; the capsule's inner surface is
   a copy of the rudiments' boundary with its own nodes, so each interface is
   a contact interface, not a bond.
2. The distal rudiment goes forward to its first touch and the capsule follows
   it smoothly: each capsule node moves by the rudiment's shift times an
   inverse-distance weight, 1 on the copy of the distal boundary and 0 on the
   copy of the proximal one and on the outer surface. The capsule's reference
   is this configuration, so it starts every pose unstressed, never carrying
   the motion of an earlier pose.
3. The joint cavity: the capsule cells within `capsule.cavity_mm` of the
   rudiments' touch point are taken out. The paper leaves the interzone
   unstated; without a cavity the capsule between the heads would be a sliver
   of zero thickness at the touch, crushed by the approach, and the rudiments
   could not touch each other directly, as the paper's contact stresses say
   they do (docs/model.md section 2).

A cavity too small for the approach inverts capsule cells: that stops the pose
with an error naming `capsule.cavity_mm`.
"""

from __future__ import annotations

from dataclasses import dataclass

import gmsh
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from models.mesh import (
    JointMesh,
    add_gathered,
    from_gmsh,
    gather_tagged_nodes,
    gmsh_session,
    segment_loops,
)
from models.parameters import Joint
from models.tags import ARTICULAR, PROXIMAL_CONTACT, RUDIMENTS, SURFACES_OF, Body, Surface

POSE_MODEL = "capsule-pose"  # the Gmsh model the pose's mesh is built in


@dataclass
class CapsulePose:
    """The rudiments of one pose with their capsule, in one mesh.

    `rudiment_ids` maps the mesh's input indices below its length to the
    input indices of the rudiments' own mesh (the run's), so that values on
    the rudiments can go back to it (`rudiment_values`).
    """

    jm: JointMesh
    rudiment_ids: np.ndarray
    touch_point: np.ndarray  # where the cavity is centred, gdim
    cavity_cells_removed: int


def _outer_boundary(joint: Joint) -> tuple[np.ndarray, np.ndarray]:
    """The truncated sphere's (2D: disc's) boundary mesh at the capsule's size:
    (coordinates (n, 3), facets (m, dim) of 0-based node indices). In a model of its own."""
    gmsh.model.add("capsule-outer")
    occ, d = gmsh.model.occ, joint.dim
    rc, h = joint.capsule.diameter_mm / 2, joint.capsule.truncation_mm
    if d == 3:
        ball, slab = occ.addSphere(0, 0, 0, rc), occ.addBox(-rc, -rc, -h, 2 * rc, 2 * rc, 2 * h)
    else:
        ball, slab = occ.addDisk(0, 0, 0, rc, rc), occ.addRectangle(-rc, -h, 0, 2 * rc, 2 * h)
    occ.intersect([(d, ball)], [(d, slab)])
    occ.synchronize()
    size = joint.mesh.size_mm * joint.mesh.capsule_ratio
    gmsh.option.setNumber("Mesh.MeshSizeMin", size)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.model.mesh.generate(d - 1)
    tags, x, _ = gmsh.model.mesh.getNodes()
    _, facets = gmsh.model.mesh.getElementsByType(1 if d == 2 else 2)
    index = np.full(int(tags.max()) + 1, -1)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    gmsh.model.remove()
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 1e22)
    return x.reshape(-1, 3), index[facets.astype(np.int64)].reshape(-1, d)


def _fill(boundaries: list[np.ndarray], x: np.ndarray, dim: int) -> tuple:
    """Mesh the region inside the first closed boundary and outside the others, in a
    model of its own.

    Args:
        boundaries: the facets (m, dim) of each boundary, indices into x.
        x: node coordinates (n, 3).
        dim: 2 or 3.

    Returns:
        (coordinates (N, 3) of all nodes, the first n being x; cells (c, dim + 1)).
    """
    model, geo = gmsh.model, gmsh.model.geo
    gmsh.model.add("capsule-fill")
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.option.setNumber("Mesh.Algorithm3D", 1)
    gmsh.option.setNumber("Mesh.Optimize", 1)
    if dim == 3:
        loops = []
        for i, facets in enumerate(boundaries):
            e = model.addDiscreteEntity(2)
            if i == 0:
                model.mesh.addNodes(2, e, np.arange(1, len(x) + 1), x.ravel())
            model.mesh.addElementsByType(e, 2, [], (facets + 1).ravel())
            loops.append(geo.addSurfaceLoop([e]))
        geo.addVolume(loops)
    else:
        # 2D: points and lines of one element each along the given segments, sized by them.
        length = np.full(len(x), np.inf)
        for facets in boundaries:
            h = np.linalg.norm(x[facets[:, 0]] - x[facets[:, 1]], axis=1)
            np.minimum.at(length, facets[:, 0], h)
            np.minimum.at(length, facets[:, 1], h)
        used = np.flatnonzero(np.isfinite(length))
        point = {int(n): geo.addPoint(*x[n], length[n], tag=int(n) + 1) for n in used}
        curve_loops = []
        for facets in boundaries:
            for loop in _chain(facets):
                lines = [geo.addLine(point[a], point[b]) for a, b in loop]
                for line in lines:
                    geo.mesh.setTransfiniteCurve(line, 2)
                curve_loops.append(geo.addCurveLoop(lines))
        geo.addPlaneSurface(curve_loops)
    geo.synchronize()
    model.mesh.generate(dim)
    tags, coords, _ = model.mesh.getNodes()
    _, cells = model.mesh.getElementsByType(4 if dim == 3 else 2)
    model.remove()
    coords = coords.reshape(-1, 3)
    index = np.full(int(tags.max()) + 1, -1)
    index[tags.astype(np.int64)] = np.arange(len(tags))
    cells = index[cells.astype(np.int64)].reshape(-1, dim + 1)
    # The given nodes first, in their order: Gmsh numbers a 2D boundary as it likes.
    distance, given = cKDTree(coords).query(x)
    if distance.max() > 1e-9 * np.abs(x).max() or len(np.unique(given)) != len(x):
        raise RuntimeError("Gmsh did not keep the nodes of the capsule's boundary")
    order = np.concatenate([given, np.setdiff1d(np.arange(len(coords)), given)])
    position = np.empty(len(coords), dtype=np.int64)
    position[order] = np.arange(len(coords))
    return coords[order], position[cells]


def _chain(segments: np.ndarray) -> list[list[tuple[int, int]]]:
    """Closed loops of directed (a, b) node pairs from undirected segments."""
    loops = []
    for loop in segment_loops(segments):
        node, pairs = int(segments[loop[0]][0]), []
        for i in loop:
            a, b = (int(v) for v in segments[i])
            pairs.append((node, b if a == node else a))
            node = pairs[-1][1]
        loops.append(pairs)
    return loops


def _signed_measure(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed area (2D) or volume (3D) of simplices, up to a positive factor."""
    dim = cells.shape[1] - 1
    edges = np.stack([x[cells[:, i + 1], :dim] - x[cells[:, 0], :dim] for i in range(dim)], axis=1)
    return np.linalg.det(edges)


def _faces(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces of each cell, sorted node tuples (c * (dim + 1), dim), and their cell."""
    k = cells.shape[1]
    faces = np.concatenate([np.delete(cells, i, axis=1) for i in range(k)])
    return np.sort(faces, axis=1), np.tile(np.arange(len(cells)), k)


def _held_part(cells: np.ndarray, outer_node: np.ndarray) -> np.ndarray:
    """Which cells belong to a face-connected piece that reaches the outer surface
    (a piece cut off by the cavity would float, held by nothing)."""
    faces, owner = _faces(cells)
    _, face_id = np.unique(faces, axis=0, return_inverse=True)
    face_id = face_id.ravel()
    # Cells sharing a face: join each cell to the face's first cell.
    order = np.argsort(face_id, kind="stable")
    fid, cell = face_id[order], owner[order]
    same = fid[1:] == fid[:-1]
    graph = coo_matrix(
        (np.ones(int(same.sum())), (cell[1:][same], cell[:-1][same])),
        shape=(len(cells), len(cells)),
    )
    _, label = connected_components(graph, directed=False)
    held_labels = np.unique(label[outer_node[cells].any(axis=1)])
    return np.isin(label, held_labels)


def _exterior_faces(cells: np.ndarray) -> np.ndarray:
    """The faces that belong to one cell only."""
    faces, _ = _faces(cells)
    unique, count = np.unique(faces, axis=0, return_counts=True)
    return unique[count == 1]


def _follow(x: np.ndarray, kind: np.ndarray, shift: np.ndarray, dim: int) -> np.ndarray:
    """The capsule's nodes once the distal rudiment has moved by `shift`: its copy by
    the whole shift, the outer surface and the proximal copy not at all, the nodes
    between by an inverse-square-distance weight of the three.

    Args:
        x: the capsule's nodes (n, 3).
        kind: per node 0 outer surface, 1 proximal copy, 2 distal copy, -1 inside.
        shift: the distal rudiment's motion (3).
        dim: the mesh's dimension.
    """
    trees = [cKDTree(x[kind == k, :dim]) for k in (0, 1, 2)]
    with np.errstate(divide="ignore"):
        w = np.stack([1.0 / t.query(x[:, :dim])[0] ** 2 for t in trees], axis=1)
    phi = np.where(kind == 2, 1.0, 0.0)
    inside = kind < 0
    phi[inside] = w[inside, 2] / w[inside].sum(axis=1)
    return x + phi[:, None] * shift


def _touch_point(x: np.ndarray, distal: np.ndarray, proximal: np.ndarray, dim: int) -> np.ndarray:
    """The midpoint of the nearest pair of nodes of two surfaces (node indices into x)."""
    a, b = x[np.unique(distal), :dim], x[np.unique(proximal), :dim]
    gap, nearest = cKDTree(b).query(a)
    k = int(np.argmin(gap))
    return 0.5 * (a[k] + b[nearest[k]])


def capsule_about(jm: JointMesh, joint: Joint, direction: np.ndarray, rank: int = 0) -> CapsulePose:
    """The rudiments of `jm`, the distal one at its first touch in a pose, with the
    capsule of `joint` meshed about them (see the module docstring). Collective.

    Args:
        jm: the rudiments' mesh (no capsule), the distal one at first touch.
        joint: the joint, with its capsule (its size, its cavity, the rest gap).
        direction: the load direction of the pose (the distal rudiment's approach).
        rank: where Gmsh runs.

    Returns:
        The mesh of the three bodies. A Gmsh failure, or capsule cells that the
        approach inverts, raise models.MeshError on every rank.
    """
    comm, dim = jm.mesh.comm, jm.mesh.geometry.dim
    cells = gather_tagged_nodes(jm.mesh, jm.cell_tags, rank)
    facets = gather_tagged_nodes(jm.mesh, jm.facet_tags, rank)
    d3 = np.zeros(3)
    d3[:dim] = np.asarray(direction, dtype=float)[:dim] / np.linalg.norm(direction)
    back = min(joint.gap_mm, joint.mesh.size_mm) * d3

    def build():
        (by_body, coords), (by_surface, _) = cells, facets
        ids = np.unique(np.concatenate([v.ravel() for v in by_body.values()]))
        local = {int(i): k for k, i in enumerate(ids.tolist())}
        x_rud = np.array([coords[i] for i in ids.tolist()])
        relabel = np.vectorize(local.__getitem__, otypes=[np.int64])

        # The capsule, the distal rudiment backed off: outer boundary, a copy of each rudiment's.
        x_out, f_out = _outer_boundary(joint)
        gmsh.model.setCurrent(POSE_MODEL)
        x_nodes, boundaries, kind = [x_out], [f_out], [np.zeros(len(x_out), dtype=int)]
        for label, body in enumerate(RUDIMENTS, start=1):
            faces = relabel(np.concatenate([by_surface[int(s)] for s in SURFACES_OF[body]]))
            nodes = np.unique(faces)
            renumber = np.full(len(ids), -1)
            renumber[nodes] = sum(map(len, x_nodes)) + np.arange(len(nodes))
            x_nodes.append(x_rud[nodes] - (back if body == Body.DISTAL else 0.0))
            boundaries.append(renumber[faces])
            kind.append(np.full(len(nodes), label))
        x_caps, c_caps = _fill(boundaries, np.concatenate(x_nodes), dim)
        gmsh.model.setCurrent(POSE_MODEL)
        kind = np.concatenate(kind)
        kind = np.concatenate([kind, np.full(len(x_caps) - len(kind), -1)])

        # The distal rudiment goes forward to its first touch; the capsule follows.
        x_final = _follow(x_caps, kind, back, dim)

        # The joint cavity about the touch point of the rudiments' surfaces.
        touch = _touch_point(
            x_rud,
            relabel(by_surface[int(ARTICULAR[Body.DISTAL])]),
            relabel(np.concatenate([by_surface[int(s)] for s in PROXIMAL_CONTACT])),
            dim,
        )
        centroid = x_final[c_caps, :dim].mean(axis=1)
        kept = c_caps[np.linalg.norm(centroid - touch, axis=1) > joint.capsule.cavity_mm]
        kept = kept[_held_part(kept, kind == 0)]
        before, after = _signed_measure(x_caps, kept), _signed_measure(x_final, kept)
        inverted = int(np.count_nonzero(np.sign(before) != np.sign(after)))
        if inverted:
            raise ValueError(
                f"capsule.cavity_mm = {joint.capsule.cavity_mm} is out of range for this pose: "
                f"the approach to first touch inverts {inverted} capsule cells between the "
                "rudiments; allowed: a larger cavity"
            )

        # One model: the rudiments as they are, the capsule's kept cells and their surfaces.
        used = np.unique(kept)
        capsule_index = np.full(len(x_caps), -1)
        capsule_index[used] = len(ids) + np.arange(len(used))
        exterior = _exterior_faces(kept)
        on_outer = (kind == 0)[exterior].all(axis=1)
        all_x = np.concatenate([x_rud, x_final[used]])
        add_gathered(
            {
                **{b: relabel(v) for b, v in by_body.items()},
                int(Body.CAPSULE): capsule_index[kept],
            },
            {
                **{s: relabel(v) for s, v in by_surface.items()},
                int(Surface.CAPSULE_OUTER): capsule_index[exterior[on_outer]],
                int(Surface.CAPSULE_INNER): capsule_index[exterior[~on_outer]],
            },
            np.arange(len(all_x)),
            all_x,
            dim,
        )
        return ids, touch, int(len(c_caps) - len(kept))

    with gmsh_session(comm, POSE_MODEL, rank) as session:
        built = session.on_rank(build, f"the capsule of the {joint.kind} in this pose")
        mesh, cell_tags, facet_tags = from_gmsh(comm, rank, dim)
    ids, touch, removed = comm.bcast(built, root=rank)
    cell_tags.name, facet_tags.name = "bodies", "surfaces"
    return CapsulePose(JointMesh(mesh, cell_tags, facet_tags, joint), ids, touch, removed)


def rudiment_values(pose: CapsulePose, values, space) -> np.ndarray:
    """Nodal values of a P1 function on the pose's mesh, on the rudiments' own P1
    `space` (ghosts included). Collective.

    Args:
        pose: the pose's mesh.
        values: a P1 dolfinx Function on it.
        space: the P1 function space of the rudiments' own mesh.

    Returns:
        The values at the dofs of `space`.
    """
    mesh = pose.jm.mesh
    V = values.function_space
    node = np.empty(len(values.x.array), dtype=np.int64)
    node[V.dofmap.list.ravel()] = mesh.geometry.dofmap.ravel()
    n_owned = V.dofmap.index_map.size_local
    index = mesh.geometry.input_global_indices[node[:n_owned]]
    rudiment = index < len(pose.rudiment_ids)
    pieces = mesh.comm.allgather(
        (pose.rudiment_ids[index[rudiment]], values.x.array[:n_owned][rudiment])
    )
    by_id = np.full(int(pose.rudiment_ids.max()) + 1, np.nan)
    for ids, v in pieces:
        by_id[ids] = v
    target = space.mesh
    index_map = space.dofmap.index_map
    target_node = np.empty(index_map.size_local + index_map.num_ghosts, dtype=np.int64)
    target_node[space.dofmap.list.ravel()] = target.geometry.dofmap.ravel()
    out = by_id[target.geometry.input_global_indices[target_node]]
    if np.isnan(out).any():
        raise RuntimeError("a rudiment node of the run's mesh is missing from the pose's mesh")
    return out
