"""Closest-point pairing of one surface's quadrature points with another surface.

The master surface is gathered onto every rank (a joint surface is a few
thousand facets), so a slave point pairs with a master facet wherever that
facet lives. Geometry must be affine (P1 coordinate element): facets are flat,
and reference coordinates follow from one linear solve per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import basix
import dolfinx
import numpy as np
from mpi4py import MPI
from petsc4py import PETSc
from scipy.spatial import cKDTree

from models.parallel import owned
from models.tags import Tags, tagged

_CANDIDATES = 12  # nearest facet centroids tried per point; graded meshes need a few


@dataclass
class Surface:
    """Facets of one tagged surface, each with its cell, as plain arrays."""

    vertices: np.ndarray  # (n, gdim, gdim) facet vertex coordinates
    vertex_ids: np.ndarray  # (n, gdim) global geometry-node ids
    cell_vertices: np.ndarray  # (n, tdim + 1, gdim) in reference order
    cell_dofs: np.ndarray  # (n, cell dofs) global block dof numbers
    local_facet: np.ndarray  # (n,) facet number within its cell
    young: np.ndarray  # (n,) Young's modulus of the cell's body

    def normals(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit outward normals and measures (area in 3D, length in 2D) of the facets."""
        e = self.vertices[:, 1:] - self.vertices[:, :1]
        n = (
            np.cross(e[:, 0], e[:, 1])
            if e.shape[1] == 2
            else np.stack([e[:, 0, 1], -e[:, 0, 0]], axis=1)
        )
        measure = np.linalg.norm(n, axis=1)
        n /= measure[:, None]
        inward = self.cell_vertices.mean(axis=1) - self.vertices.mean(axis=1)
        n *= -np.sign(np.einsum("ij,ij->i", n, inward))[:, None]
        if e.shape[1] == 2:
            measure = measure / 2
        return n, measure

    def vertex_normals(self) -> np.ndarray:
        """Area-weighted mean of the adjacent facet normals at each facet vertex,
        (n, gdim, gdim)."""
        n, measure = self.normals()
        ids, inverse = np.unique(self.vertex_ids, return_inverse=True)
        inverse = inverse.reshape(self.vertex_ids.shape)
        acc = np.zeros((len(ids), n.shape[1]))
        for k in range(inverse.shape[1]):
            np.add.at(acc, inverse[:, k], n * measure[:, None])
        acc /= np.linalg.norm(acc, axis=1)[:, None]
        return acc[inverse]


def surface(
    V: dolfinx.fem.FunctionSpace,
    facet_tags: dolfinx.mesh.MeshTags,
    tag: Tags,
    young: dolfinx.fem.Function,
) -> Surface:
    """The owned facets tagged `tag` (one or several tags) on this rank, with what
    pairing needs of them.

    Args:
        V: the displacement space (its dofs are those of the pairs).
        facet_tags: the surface tags.
        tag: one tag, or several forming one surface.
        young: DG0 Young's modulus of the bodies.
    """
    mesh = V.mesh
    if mesh.geometry.cmap.degree != 1:
        raise NotImplementedError("contact pairing needs an affine (degree 1) geometry")
    tdim = mesh.topology.dim
    fdim = tdim - 1
    mesh.topology.create_connectivity(fdim, tdim)
    mesh.topology.create_connectivity(tdim, fdim)
    facets = owned(tagged(facet_tags, tag), mesh.topology.index_map(fdim))
    f2c = mesh.topology.connectivity(fdim, tdim)
    c2f = mesh.topology.connectivity(tdim, fdim)
    cells = np.array([f2c.links(f)[0] for f in facets], dtype=np.int32)
    local_facet = np.array(
        [np.flatnonzero(c2f.links(c) == f)[0] for c, f in zip(cells, facets)], dtype=np.int32
    )
    gdim = mesh.geometry.dim
    nodes = (
        mesh.geometry.dofmap[cells][:, : tdim + 1]
        if len(cells)
        else np.zeros((0, tdim + 1), np.int32)
    )
    facet_ref = np.array(basix.topology(_basix_cell(mesh))[fdim], dtype=np.int32)
    facet_nodes = (
        np.take_along_axis(nodes, facet_ref[local_facet], axis=1) if len(cells) else nodes[:, :tdim]
    )
    x = mesh.geometry.x[:, :gdim]
    block = (
        V.dofmap.list[cells]
        if len(cells)
        else np.zeros((0, V.dofmap.dof_layout.num_dofs), np.int32)
    )
    global_block = V.dofmap.index_map.local_to_global(block.ravel()).reshape(block.shape)
    return Surface(
        vertices=x[facet_nodes],
        vertex_ids=np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[facet_nodes],
        cell_vertices=x[nodes],
        cell_dofs=global_block,
        local_facet=local_facet,
        young=young.x.array[young.function_space.dofmap.list[cells, 0]]
        if len(cells)
        else np.zeros(0),
    )


def gather(comm: MPI.Comm, s: Surface) -> Surface:
    """The union of every rank's part of a surface, on every rank."""
    parts = comm.allgather(s)
    return Surface(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in s.__dict__})


def _basix_cell(mesh):
    return getattr(basix.CellType, mesh.topology.cell_name())


def _facet_quadrature(mesh, degree):
    facet_cell = basix.CellType.interval if mesh.topology.dim == 2 else basix.CellType.triangle
    return basix.make_quadrature(facet_cell, degree)


def _points_per_facet(mesh, degree):
    return len(_facet_quadrature(mesh, degree)[1])


def quadrature_points(
    mesh: dolfinx.mesh.Mesh, s: Surface, degree: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadrature points and weights on the facets of a (local) surface, with their facet."""
    fdim = mesh.topology.dim - 1
    xi, w = _facet_quadrature(mesh, degree)
    v = s.vertices
    x = v[:, None, 0] + np.einsum("qk,nkd->nqd", xi, v[:, 1:] - v[:, :1])
    _, measure = s.normals()
    ref_measure = 1.0 if fdim == 1 else 0.5
    weights = measure[:, None] * w[None, :] / ref_measure
    facet = np.repeat(np.arange(len(v)), len(w))
    return x.reshape(-1, x.shape[-1]), weights.ravel(), facet


def closest_points(points: np.ndarray, s: Surface) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point, the closest master facet, the barycentric coordinates of the
    closest point on it, and the distance."""
    n_facets = len(s.vertices)
    if n_facets == 0 or len(points) == 0:
        return np.zeros(0, np.int64), np.zeros((0, points.shape[1])), np.zeros(0)
    k = min(_CANDIDATES, n_facets)
    _, candidates = cKDTree(s.vertices.mean(axis=1)).query(points, k=k)
    candidates = candidates.reshape(len(points), k)
    v = s.vertices[candidates]  # (np, k, gdim, gdim)
    bary = _closest_on_simplex(points[:, None, :], v)
    closest = np.einsum("pkv,pkvd->pkd", bary, v)
    dist = np.linalg.norm(closest - points[:, None, :], axis=2)
    best = np.argmin(dist, axis=1)
    rows = np.arange(len(points))
    return candidates[rows, best], bary[rows, best], dist[rows, best]


def _closest_on_simplex(p, v):
    """Barycentric coordinates of the closest point to p on segment or triangle v."""
    if v.shape[-2] == 2:
        return _closest_on_segment(p, v[..., 0, :], v[..., 1, :], np.array([0, 1]), 2)
    a, b, c = v[..., 0, :], v[..., 1, :], v[..., 2, :]
    e1, e2, d = b - a, c - a, p - a
    g11, g12, g22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
    r1, r2 = (d * e1).sum(-1), (d * e2).sum(-1)
    det = g11 * g22 - g12 * g12
    s1, s2 = (g22 * r1 - g12 * r2) / det, (g11 * r2 - g12 * r1) / det
    inside = np.stack([1 - s1 - s2, s1, s2], axis=-1)
    options = [inside] + [
        _closest_on_segment(p, v[..., i, :], v[..., j, :], np.array([i, j]), 3)
        for i, j in ((0, 1), (1, 2), (2, 0))
    ]
    is_inside = (s1 >= 0) & (s2 >= 0) & (s1 + s2 <= 1)
    dist = [np.where(is_inside, 0.0, np.inf)]
    for bary in options[1:]:
        dist.append(np.linalg.norm(np.einsum("...v,...vd->...d", bary, v) - p, axis=-1))
    choice = np.argmin(np.stack(dist, axis=-1), axis=-1)
    return np.take_along_axis(np.stack(options, axis=-2), choice[..., None, None], axis=-2)[
        ..., 0, :
    ]


def _closest_on_segment(p, a, b, which, n_vertices):
    e = b - a
    t = np.clip(((p - a) * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    bary = np.zeros(t.shape + (n_vertices,))
    bary[..., which[0]] = 1 - t
    bary[..., which[1]] = t
    return bary


def reference_coordinates(cell_vertices: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Pull-back of physical points x through the affine map of their cells."""
    x0 = cell_vertices[:, 0]
    J = np.swapaxes(cell_vertices[:, 1:] - x0[:, None], 1, 2)
    return np.linalg.solve(J, (x - x0)[..., None])[..., 0]


@dataclass
class Pairs:
    """Linearised gaps g_fq = gap0[f, q] + coeffs[f, q] . u[dofs[f]] at the quadrature
    points q of each slave facet f, enforced as one constraint per facet.

    One constraint per slave facet (a piecewise constant pressure), not one per
    quadrature point: P2 has about four surface nodes per facet pair in 3D, and
    enforcing g = 0 at every quadrature point would lock the surface into a
    checkerboard of pressures. The constraint is the mean gap over the facet's
    points in contact (`restricted`): all of them (the contact solver's set of
    facets), or those that press (its set of points, which sees a contact zone
    smaller than one facet). Rows are padded with zero coefficients.
    """

    weights: np.ndarray  # (n, q) quadrature weights of the slave facet points, mm^2 (mm in 2D)
    centre: np.ndarray  # (n, gdim) slave facet centroid
    gap0: np.ndarray  # (n, q) initial normal gap, > 0 when apart
    normal: np.ndarray  # (n, q, gdim) master outward unit normal at each point
    penalty: np.ndarray  # (n,) penalty parameter, MPa/mm
    dofs: np.ndarray  # (n, m) global scalar dof numbers
    coeffs: np.ndarray  # (n, q, m) entries of the gap operator per point
    pair: np.ndarray  # (n,) which surface pair the facet belongs to (its place in concatenate)
    # (n, fdim + 1) input ids of the slave facet's vertices, sorted: the facet's name on any
    # number of ranks and in any mesh of the same topology (a warm start's key).
    vertex_ids: np.ndarray

    def gaps(self, u_at_dofs: np.ndarray) -> np.ndarray:
        """Point gaps (n, q) for the displacement values at `dofs` (n, m)."""
        return self.gap0 + np.einsum("fqm,fm->fq", self.coeffs, u_at_dofs)

    def _shares(self, points):
        w = np.where(points, self.weights, 0.0)
        W = w.sum(axis=1)
        return W, w / np.where(W > 0, W, 1.0)[:, None]

    def mean(self, points: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per facet, the measure W of the points selected by the mask `points` (n, q)
        and the mean of `values` (n, q) over them (0 where none is selected)."""
        W, share = self._shares(points)
        return W, np.einsum("fq,fq->f", share, values)

    def normal_over(self, points: np.ndarray) -> np.ndarray:
        """Per facet, the mean normal over the selected points: the direction of the force
        its pressure exerts, the basis functions of a facet summing to one."""
        _, share = self._shares(points)
        return np.einsum("fq,fqd->fd", share, self.normal)

    def restricted(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per facet, the measure W of the selected points and the mean gap operator
        (gap0, coeffs) over them."""
        W, share = self._shares(points)
        return (
            W,
            np.einsum("fq,fq->f", share, self.gap0),
            np.einsum("fq,fqm->fm", share, self.coeffs),
        )


def pair(
    V: dolfinx.fem.FunctionSpace,
    facet_tags: dolfinx.mesh.MeshTags,
    slave_tag: Tags,
    master_tag: Tags,
    young: dolfinx.fem.Function,
    quadrature_degree: int,
    search_radius_mm: float,
    penalty_factor: float,
) -> Pairs:
    """Pairs from the owned slave facets of this rank to the whole master surface.

    A slave facet takes part when all its quadrature points lie within
    search_radius_mm of the master surface.

    Args:
        V: the displacement space.
        facet_tags: the surface tags.
        slave_tag, master_tag: a tag, or several forming one surface, each.
        young: DG0 Young's modulus of the bodies (the penalty scales with it).
        quadrature_degree: of the slave facets' points.
        search_radius_mm: farther slave facets never pair.
        penalty_factor: eps = penalty_factor * E / h, E the harmonic mean of the
            slave's and the master's moduli, h the slave facet's size.
    """
    mesh, comm = V.mesh, V.mesh.comm
    slave = surface(V, facet_tags, slave_tag, young)
    master = gather(comm, surface(V, facet_tags, master_tag, young))
    x, w, sf = quadrature_points(mesh, slave, quadrature_degree)
    n_q = (
        len(w) // len(slave.vertices)
        if len(slave.vertices)
        else _points_per_facet(mesh, quadrature_degree)
    )
    mf, bary, dist = closest_points(x, master)
    keep = (
        np.repeat((dist <= search_radius_mm).reshape(-1, n_q).all(axis=1), n_q)
        if len(x)
        else dist > 0
    )
    x, w, sf, mf, bary = x[keep], w[keep], sf[keep], mf[keep], bary[keep]
    gdim = mesh.geometry.dim
    if len(x) == 0:  # no slave facet of this rank near the master; collectives are behind us
        return Pairs(
            np.zeros((0, n_q)),
            np.zeros((0, gdim)),
            np.zeros((0, n_q)),
            np.zeros((0, n_q, gdim)),
            np.zeros(0),
            np.zeros((0, 0), dtype=PETSc.IntType),
            np.zeros((0, n_q, 0)),
            np.zeros(0, np.int64),
            np.zeros((0, gdim), np.int64),
        )
    xm = np.einsum("pv,pvd->pd", bary, master.vertices[mf])
    normal = np.einsum("pv,pvd->pd", bary, master.vertex_normals()[mf])
    normal /= np.linalg.norm(normal, axis=1)[:, None] if len(normal) else 1.0
    gap0 = np.einsum("pd,pd->p", x - xm, normal)

    element = V.ufl_element().sub_elements[0]
    bs = V.dofmap.index_map_bs
    fdim = mesh.topology.dim - 1
    closure = np.array(element.entity_closure_dofs[fdim], dtype=np.int64)

    def side(s, facet, points, sign):
        X = reference_coordinates(s.cell_vertices[facet], points)
        phi = (
            element.tabulate(0, np.ascontiguousarray(X))[0]
            if len(X)
            else np.zeros((0, element.dim))
        )
        local = closure[s.local_facet[facet]]  # (n, closure dofs)
        phi = np.take_along_axis(phi, local, axis=1)
        block = np.take_along_axis(s.cell_dofs[facet], local, axis=1)
        dofs = (bs * block[:, :, None] + np.arange(bs)).reshape(len(points), -1)
        coeffs = (sign * phi[:, :, None] * normal[:, None, :]).reshape(len(points), -1)
        return dofs, coeffs

    # Each point's basis is tabulated once per side: O(points) work, vectorised.
    ds, cs = side(slave, sf, x, 1.0)
    dm, cm = side(master, mf, xm, -1.0)
    n_f = len(x) // n_q if n_q else 0
    facet = sf[::n_q] if n_q else sf
    # Row f holds its points' columns one after the other; merging them gives the facet's
    # dofs, and each point's coefficients go to the merged columns of its own dofs.
    point_dofs = np.hstack([ds, dm]).reshape(n_f, n_q, -1)
    dofs, column = _merge(point_dofs.reshape(n_f, -1))
    coeffs = np.zeros((n_f, n_q, dofs.shape[1]))
    f, q, _ = np.indices(point_dofs.shape)
    np.add.at(
        coeffs,
        (f, q, column.reshape(point_dofs.shape)),
        np.hstack([cs, cm]).reshape(point_dofs.shape),
    )
    w_facet = w.reshape(n_f, n_q)
    _, measure = slave.normals()
    h = measure[facet] ** (1.0 / fdim)
    ys, ym = slave.young[facet], master.young[mf[::n_q]] if n_q else np.zeros(0)
    # The harmonic mean of the moduli follows the softer body (twice its modulus at a large
    # contrast): the penalty is a spring in series with both bodies, whose stiffness near
    # the interface is about E / h each, so the softer one sets what the penalty must
    # exceed. The stiffer modulus would make the soft body's surface rows the penalty's
    # alone, many times worse conditioned (docs/contact-solver.md, the capsule).
    penalty = penalty_factor * 2 * ys * ym / (ys + ym) / h
    centre = slave.vertices[facet].mean(axis=1)
    return Pairs(
        w_facet,
        centre,
        gap0.reshape(n_f, n_q),
        normal.reshape(n_f, n_q, -1),
        penalty,
        dofs,
        coeffs,
        np.zeros(n_f, np.int64),
        np.sort(slave.vertex_ids[facet], axis=1),
    )


def _merge(dofs):
    """The distinct dofs of each row, padded to equal length, and for each input entry
    the column of its dof among them."""
    n, m = dofs.shape
    if n == 0:
        return dofs.astype(PETSc.IntType), np.zeros((0, m), np.int64)
    key = np.arange(n)[:, None] * (dofs.max() + 1) + dofs
    unique, inverse = np.unique(key, return_inverse=True)
    row, dof = unique // (dofs.max() + 1), unique % (dofs.max() + 1)
    counts = np.bincount(row, minlength=n)
    width = counts.max()
    slot = np.arange(len(unique)) - np.repeat(np.cumsum(counts) - counts, counts)
    # Padding repeats each row's first dof, always with a zero coefficient: harmless
    # under ADD_VALUES.
    out_dofs = np.repeat(dof[np.cumsum(counts) - counts][:, None], width, axis=1)
    out_dofs[row, slot] = dof
    return out_dofs.astype(PETSc.IntType), slot[inverse.reshape(n, m)]


def concatenate(pairs: list[Pairs]) -> Pairs:
    """Pairs of several surface pairs (same quadrature) as one, rows padded to the widest;
    each row keeps its place in `pairs` as `pair`. Every row is a constraint of its own,
    so each surface pair keeps its own active points and multipliers."""
    width = max(p.dofs.shape[1] for p in pairs)

    def pad(index, p, k):
        a = getattr(p, k)
        extra = width - p.dofs.shape[1]
        if k == "pair":
            return np.full(len(a), index, np.int64)
        if k == "dofs":
            return np.hstack(
                [a, np.repeat(a[:, :1], extra, axis=1) if len(a) else np.zeros((0, extra), a.dtype)]
            )
        if k == "coeffs":
            return np.concatenate([a, np.zeros(a.shape[:2] + (extra,))], axis=2)
        return a

    return Pairs(
        **{
            k: np.concatenate([pad(i, p, k) for i, p in enumerate(pairs)])
            for k in Pairs.__dataclass_fields__
        }
    )
