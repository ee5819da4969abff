"""From a joint's parameters to a distributed dolfinx mesh with its tags."""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx
import gmsh
import numpy as np
from mpi4py import MPI

from models.geometry import build
from models.layout import check_contained
from models.parallel import on_rank, owned_tags
from models.parameters import Joint
from models.refinement import Zone


class MeshError(RuntimeError):
    """Gmsh failed (building, meshing, reading or writing a mesh); raised on every rank."""


@dataclass
class JointMesh:
    """The bodies of one joint in one mesh: `cell_tags` are models.tags.Body,
    `facet_tags` models.tags.Surface."""

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    joint: Joint


def entity_nodes(mesh: dolfinx.mesh.Mesh, dim: int, entities: np.ndarray) -> np.ndarray:
    """Geometry nodes (entities, nodes per entity) of mesh entities of `dim`.

    dolfinx 0.9's entities_to_geometry crashes (integer division by zero) on
    an empty list, which a rank holding none of a surface passes."""
    if len(entities) == 0:
        return np.zeros((0, dim + 1), dtype=np.int32)  # simplices of P1 geometry
    return dolfinx.mesh.entities_to_geometry(mesh, dim, np.asarray(entities, dtype=np.int32), False)


def gather_tagged_nodes(
    mesh: dolfinx.mesh.Mesh, meshtags: dolfinx.mesh.MeshTags, rank: int = 0
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]] | None:
    """The owned tagged entities of every rank, gathered on `rank` as Gmsh wants them.

    Args:
        mesh: the mesh.
        meshtags: cell or facet tags of it.
        rank: where to gather.

    Returns:
        On `rank`: {tag: global node ids (entities, nodes per entity)} (the ids
        are the input_global_indices, the same on every rank), and the
        coordinates (3) of those nodes by id; None elsewhere. Collective.
    """
    dim = meshtags.dim
    entities, values = owned_tags(meshtags, mesh)
    nodes = (
        mesh.geometry.dofmap[entities]
        if dim == mesh.topology.dim
        else entity_nodes(mesh, dim, entities)
    )
    ids = mesh.geometry.input_global_indices[nodes]
    pieces = mesh.comm.gather((values, ids, mesh.geometry.x[nodes.ravel()]), root=rank)
    if mesh.comm.rank != rank:
        return None
    values = np.concatenate([p[0] for p in pieces])
    ids = np.concatenate([p[1] for p in pieces])
    coords = {}
    for _, ids_r, x_r in pieces:
        coords.update(zip(ids_r.ravel().tolist(), x_r))
    return {int(v): ids[values == v] for v in np.unique(values)}, coords


def _gmsh_type(dim: int) -> int:
    return {1: 1, 2: 2, 3: 4}[dim]  # line, triangle, tetrahedron


def add_gathered(
    cells: dict[int, np.ndarray],
    facets: dict[int, np.ndarray],
    ids: np.ndarray,
    x: np.ndarray,
    dim: int,
) -> None:
    """Add a mesh as discrete entities and physical groups to the current Gmsh model.

    Args:
        cells: {cell tag: node ids (cells, dim + 1)}.
        facets: {facet tag: node ids (facets, dim)}.
        ids: the node ids (Gmsh's node tags less one).
        x: their coordinates (len(ids), 3).
        dim: the cells' dimension.
    """
    first = None
    for body, nodes in cells.items():
        e = gmsh.model.addDiscreteEntity(dim)
        if first is None:
            gmsh.model.mesh.addNodes(dim, e, np.asarray(ids) + 1, np.asarray(x).ravel())
            first = e
        gmsh.model.mesh.addElementsByType(e, _gmsh_type(dim), [], (nodes + 1).ravel())
        gmsh.model.addPhysicalGroup(dim, [e], tag=int(body))
    for surface, nodes in facets.items():
        e = gmsh.model.addDiscreteEntity(dim - 1)
        gmsh.model.mesh.addElementsByType(e, _gmsh_type(dim - 1), [], (nodes + 1).ravel())
        gmsh.model.addPhysicalGroup(dim - 1, [e], tag=int(surface))


def segment_loops(segments: np.ndarray) -> list[list[int]]:
    """Chain 2-node segments into closed loops of segment indices, each walked from
    the first node of its first segment."""
    at = {}
    for i, (a, b) in enumerate(segments.tolist()):
        at.setdefault(a, []).append(i)
        at.setdefault(b, []).append(i)
    unused, loops = set(range(len(segments))), []
    while unused:
        first = min(unused)
        loop, node = [first], segments[first][1]
        unused.discard(first)
        while node != segments[first][0]:
            nxt = next(i for i in at[node] if i in unused)
            unused.discard(nxt)
            loop.append(nxt)
            a, b = segments[nxt]
            node = b if a == node else a
        loops.append(loop)
    return loops


def _slab_partitioner(dim: int):
    """Split every body into equal slabs along x, one per rank.

    The default graph partitioner keeps each disconnected body whole, so one
    rank would hold both rudiments (and all of the contact work) and the
    other the capsule; it is also not deterministic (PT-Scotch gave other
    partitions of the same mesh from run to run). Slabs across x give each
    rank an equal share of each body and of the contact zone at the joint
    centre, the same every run. Called on the Gmsh rank after meshing; bodies
    share no nodes, so a cell's first node names its body.
    """
    x = dolfinx.io.gmshio.extract_geometry(gmsh.model)
    node_body = np.zeros(len(x), dtype=np.int32)
    for _, tag in gmsh.model.getPhysicalGroups(dim):
        nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)
        node_body[nodes.astype(np.int64) - 1] = tag

    def partition(comm, nparts, cell_types, cells):
        vertices = np.asarray(cells[0]).reshape(-1, dim + 1)
        destination = np.zeros(len(vertices), dtype=np.int32)
        centre_x = x[vertices, 0].mean(axis=1)
        body = node_body[vertices[:, 0]]
        for b in np.unique(body):
            ours = np.flatnonzero(body == b)
            ordered = ours[np.argsort(centre_x[ours], kind="stable")]
            destination[ordered] = (np.arange(len(ordered)) * nparts) // len(ordered)
        return dolfinx.graph.adjacencylist(destination)

    return partition


def _nothing_to_partition(comm, nparts, cell_types, cells):
    return dolfinx.graph.adjacencylist(np.zeros(0, dtype=np.int32))


def from_gmsh(comm: MPI.Comm, rank: int, dim: int):
    """The meshed Gmsh model on `rank` (bodies as physical groups of `dim`) as a
    dolfinx mesh over `comm`, every body split across the ranks: (mesh, cell tags,
    facet tags)."""
    partitioner = _slab_partitioner(dim) if comm.rank == rank else _nothing_to_partition
    return dolfinx.io.gmshio.model_to_mesh(
        gmsh.model, comm, rank, gdim=dim, partitioner=partitioner if comm.size > 1 else None
    )[:3]


def distribute(joint: Joint, comm: MPI.Comm, rank: int = 0) -> JointMesh:
    """The meshed Gmsh model on `rank` (physical groups as in models.tags)
    as a dolfinx mesh over `comm`, every body split across the ranks."""
    mesh, cell_tags, facet_tags = from_gmsh(comm, rank, joint.dim)
    cell_tags.name, facet_tags.name = "bodies", "surfaces"
    return JointMesh(mesh, cell_tags, facet_tags, joint)


class gmsh_session:
    """Gmsh initialised for the block (unless it already was), quiet, with a
    fresh model on `rank`. `on_rank` runs the Gmsh work there, so that a
    failure raises MeshError on every rank instead of leaving the others
    waiting in the distribution of the mesh."""

    def __init__(self, comm: MPI.Comm, name: str, rank: int = 0, verbose: bool = False):
        self.comm, self.name, self.rank, self.verbose = comm, name, rank, verbose

    def __enter__(self):
        self.started = gmsh.isInitialized()
        if not self.started:
            gmsh.initialize(interruptible=False)
        gmsh.option.setNumber("General.Terminal", 1 if self.verbose else 0)
        if self.comm.rank == self.rank:
            gmsh.model.add(self.name)
        return self

    def on_rank(self, work, context: str):
        """Call work() on the Gmsh rank; a failure raises MeshError(context: ...) on every rank.

        Returns:
            What work() returned, on the Gmsh rank; None elsewhere.
        """
        return on_rank(self.comm, self.rank, work, MeshError, context)

    def __exit__(self, *exc):
        if self.comm.rank == self.rank:
            gmsh.model.remove()
        if not self.started:
            gmsh.finalize()
        return False


def create_mesh(
    joint: Joint,
    comm: MPI.Comm = MPI.COMM_WORLD,
    rank: int = 0,
    verbose: bool = False,
    zones: list[Zone] = (),
) -> JointMesh:
    """Mesh `joint` with Gmsh on `rank` and distribute it over `comm`.

    Args:
        joint: what to mesh; a capsule must contain it (ParameterError, before Gmsh).
        comm: the ranks to distribute over.
        rank: where Gmsh runs.
        verbose: Gmsh's terminal output.
        zones: contact zones to refine about (models/refinement.py; none:
            uniform at the joint).

    Returns:
        The distributed mesh and its tags. A Gmsh failure raises MeshError on every rank.
    """
    check_contained(joint)
    name = f"{joint.kind}-{joint.dim}d"

    def mesh_it():
        build(joint, zones)
        gmsh.model.mesh.generate(joint.dim)

    with gmsh_session(comm, name, rank, verbose) as session:
        session.on_rank(mesh_it, f"Gmsh could not mesh {name}")
        return distribute(joint, comm, rank)
