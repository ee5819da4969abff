"""A soft layer pressed between two stiff blocks: three bodies, two contact pairs.

The layer (the capsule's tissue, 3800 times softer than the blocks) lies between
a lower block, clamped at its bottom, and an upper block displaced at its top;
its sides are on rollers (u_n = 0), so it is laterally confined and its state is
uniform: eps_zz = eps, sigma_zz = -M eps with M = E (1 - nu) / ((1 + nu)(1 - 2 nu))
and sigma_h = -(lambda + 2 mu / 3) eps, in 3D and in plane strain alike. Each
body is meshed at its own size, so both interfaces are non-matching. The layer
is the slave of its lower interface and the master of its upper one, so the
penalty is exercised with a soft slave and with a soft master.
"""

import gmsh
import numpy as np
import pytest
from mpi4py import MPI

from models.mesh import from_gmsh, gmsh_session
from models.parameters import CAPSULE_TISSUE, CARTILAGE
from models.tags import Body, Surface
from solvers.contact import ContactSolver
from solvers.linear import LinearSolverParameters

# The layer's surfaces; models.tags has none for a layer, and the solver takes any tag.
LAYER_BOTTOM, LAYER_TOP, LAYER_SIDES_X, LAYER_SIDES_Y = 34, 35, 36, 37
# The layer is the slave of both interfaces: the slave's quadrature points carry the
# pressure onto the master's basis functions as point forces, which ripple a soft master
# (MASTER_ON_TOP) and barely move a stiff one.
PAIRS = [(LAYER_BOTTOM, Surface.PROXIMAL_ARTICULAR), (LAYER_TOP, Surface.DISTAL_ARTICULAR)]
MASTER_ON_TOP = [PAIRS[0], (Surface.DISTAL_ARTICULAR, LAYER_TOP)]
INDENTATION_MM = 0.01
HALF_WIDTH_MM, BLOCK_MM, LAYER_MM = 0.5, 0.5, 0.2
# Element sizes of the lower block, the layer and the upper block: no two alike.
SIZES_MM = {2: (0.1, 0.07, 0.12), 3: (0.25, 0.15, 0.3)}


def tag_faces(dim: int, entities: list, tag_of) -> None:
    """Physical groups of the boundary of axis-aligned bodies: each face gets
    tag_of(axis of its normal, its coordinate along that axis, rounded to 1e-6: OCC pads
    bounding boxes by its tolerance)."""
    groups = {}
    boundary = gmsh.model.getBoundary([(dim, e) for e in entities], oriented=False, combined=False)
    for _, face in boundary:
        lo, hi = np.array(gmsh.model.getBoundingBox(dim - 1, face)).reshape(2, 3)[:, :dim]
        axis = int(np.argmin(hi - lo))
        coordinate = round(float(lo[axis] + hi[axis]) / 2, 6)
        groups.setdefault(int(tag_of(axis, coordinate)), []).append(face)
    for tag, faces in groups.items():
        gmsh.model.addPhysicalGroup(dim - 1, faces, tag)


def box(dim: int, lo: tuple, hi: tuple) -> int:
    """An OCC rectangle (2D) or box (3D) from corner lo to corner hi."""
    occ = gmsh.model.occ
    size = np.subtract(hi, lo)
    if dim == 2:
        return occ.addRectangle(lo[0], lo[1], 0, size[0], size[1])
    return occ.addBox(*lo, *size)


def mesh_bodies(comm: MPI.Comm, dim: int, sizes: dict) -> tuple:
    """Mesh the bodies of the current Gmsh model, {entity: element size} each, on rank 0,
    and distribute them: (mesh, cell tags, facet tags)."""
    if comm.rank == 0:
        for entity, h in sizes.items():
            points = gmsh.model.getBoundary([(dim, entity)], recursive=True)
            gmsh.model.mesh.setSize(points, h)
        gmsh.model.mesh.generate(dim)
    return from_gmsh(comm, 0, dim)


def stacked_layer(
    comm: MPI.Comm,
    dim: int,
    sizes_mm: tuple | None = None,
    half_width_mm: float = HALF_WIDTH_MM,
    block_mm: float = BLOCK_MM,
    layer_mm: float = LAYER_MM,
) -> tuple:
    """Lower block (Body.PROXIMAL, below z = 0), layer (Body.CAPSULE, 0 < z < layer_mm)
    and upper block (Body.DISTAL), touching, each `2 half_width_mm` wide, meshed at
    sizes_mm = (lower, layer, upper). Returns (mesh, cell tags, facet tags)."""
    sizes_mm = sizes_mm or SIZES_MM[dim]
    w, t = half_width_mm, layer_mm
    with gmsh_session(comm, "stacked-layer"):
        entities = {}
        if comm.rank == 0:
            lo, hi = [-w] * (dim - 1), [w] * (dim - 1)
            lower = box(dim, (*lo, -block_mm), (*hi, 0.0))
            layer = box(dim, (*lo, 0.0), (*hi, t))
            upper = box(dim, (*lo, t), (*hi, t + block_mm))
            gmsh.model.occ.synchronize()
            axial = dim - 1

            def faces(low, high, split, sides):
                """Axial faces below `split` get `low`, above it `high`; the others `sides`."""
                return lambda axis, x: (
                    (low if x < split else high) if axis == axial else sides[axis]
                )

            lateral_layer = (LAYER_SIDES_X, LAYER_SIDES_Y)
            for entity, body, tag_of in (
                (
                    lower,
                    Body.PROXIMAL,
                    faces(
                        Surface.PROXIMAL_FIXED,
                        Surface.PROXIMAL_ARTICULAR,
                        -0.5 * block_mm,
                        (Surface.PROXIMAL_LATERAL,) * 2,
                    ),
                ),
                (layer, Body.CAPSULE, faces(LAYER_BOTTOM, LAYER_TOP, 0.5 * t, lateral_layer)),
                (
                    upper,
                    Body.DISTAL,
                    faces(
                        Surface.DISTAL_ARTICULAR,
                        Surface.DISTAL_LOADED,
                        t + 0.5 * block_mm,
                        (Surface.DISTAL_LATERAL,) * 2,
                    ),
                ),
            ):
                gmsh.model.addPhysicalGroup(dim, [entity], int(body))
                tag_faces(dim, [entity], tag_of)
            entities = dict(zip((lower, layer, upper), sizes_mm))
        return mesh_bodies(comm, dim, entities)


def layer_solver(
    mesh, cells, facets, layer_material=CAPSULE_TISSUE, rollers=None, pairs=PAIRS, **kwargs
) -> ContactSolver:
    """The three bodies in contact across both interfaces, the layer's sides on rollers."""
    dim = mesh.geometry.dim
    if rollers is None:
        rollers = {LAYER_SIDES_X: 0} | ({LAYER_SIDES_Y: 1} if dim == 3 else {})
    return ContactSolver(
        mesh,
        cells,
        facets,
        {Body.PROXIMAL: CARTILAGE, Body.CAPSULE: layer_material, Body.DISTAL: CARTILAGE},
        pairs,
        Surface.PROXIMAL_FIXED,
        Surface.DISTAL_LOADED,
        rollers=rollers,
        **kwargs,
    )


def down(dim: int) -> np.ndarray:
    return -np.eye(dim)[dim - 1]


def _layer_values(function, cells):
    """The owned values of `function` at the dofs of the layer's cells, (dofs, block size)."""
    V = function.function_space
    blocks = np.unique(V.dofmap.list[cells.find(int(Body.CAPSULE))])
    blocks = blocks[blocks < V.dofmap.index_map.size_local]
    bs = V.dofmap.index_map_bs
    x = V.tabulate_dof_coordinates()[blocks]
    return x, function.x.array.reshape(-1, bs)[blocks]


def _layer_strain(result, cells, dim):
    """The layer's strain eps_zz and the largest departure of its displacement from the
    uniform state (u_z linear in z, the other components zero), over its thickness's
    worth of compression."""
    x, u = _layer_values(result.u, cells)
    comm = result.u.function_space.mesh.comm
    z, uz = np.concatenate(comm.allgather(x[:, dim - 1])), np.concatenate(comm.allgather(u[:, -1]))
    slope, intercept = np.polyfit(z, uz, 1)
    lateral = comm.allreduce(float(np.abs(u[:, :-1]).max(initial=0.0)), op=MPI.MAX)
    departure = max(np.abs(uz - (slope * z + intercept)).max(), lateral)
    return slope, departure / abs(slope * LAYER_MM)


def solve_layer(comm, dim, pairs=PAIRS, **kwargs):
    mesh, cells, facets = stacked_layer(comm, dim)
    solver = layer_solver(mesh, cells, facets, pairs=pairs, **kwargs)
    result = solver.solve(INDENTATION_MM * down(dim), label=f"layer {dim}D")
    return mesh, cells, solver, result


@pytest.mark.parametrize(
    "dim,pairs,tolerance",
    [(2, PAIRS, 3e-3), (3, PAIRS, 3e-3), (2, MASTER_ON_TOP, 6e-2)],
    ids=["2D", "3D", "2D-soft-master"],
)
def test_confined_layer_against_the_closed_form(comm, dim, pairs, tolerance):
    """Every pressed facet of both interfaces carries M eps and the layer's sigma_h is
    -(lambda + 2 mu / 3) eps, eps from the layer's own displacement; the blocks'
    compression is in series with it (uniaxial stress, plane strain in 2D, against
    which the clamped ends stiffen the blocks slightly), so the force follows from the
    applied displacement too."""
    mesh, cells, solver, result = solve_layer(comm, dim, pairs)
    m = CAPSULE_TISSUE
    M = m.lmbda_MPa + 2 * m.mu_MPa
    eps, departure = _layer_strain(result, cells, dim)
    P = solver.pairs
    pressed = result.pressure_mpa > 0
    pressures = np.concatenate(comm.allgather(result.pressure_mpa[pressed]))
    counts = np.bincount(np.concatenate(comm.allgather(P.pair[pressed])), minlength=2)
    pressure_error = np.abs(pressures / (-M * eps) - 1).max()
    _, sigma_h = _layer_values(result.sigma_h, cells)
    sigma_h = np.concatenate(comm.allgather(sigma_h.ravel()))
    K = m.lmbda_MPa + 2 * m.mu_MPa / 3
    sigma_h_error = np.abs(sigma_h / (K * eps) - 1).max()
    E_block = CARTILAGE.E_MPa / (1 - CARTILAGE.nu**2 if dim == 2 else 1)
    area = (2 * HALF_WIDTH_MM) ** (dim - 1)
    series = INDENTATION_MM / (LAYER_MM / M + 2 * BLOCK_MM / E_block) * area
    force_error = -result.load_force[-1] / series - 1
    solver.destroy()
    print(
        f"\nlayer {dim}D: {counts} facets pressed; pressure {pressure_error:.1e}, "
        f"sigma_h {sigma_h_error:.1e} from M eps and K eps; displacement off uniform "
        f"{departure:.1e}; force {force_error:+.1e} from the series closed form"
    )
    assert np.all(counts > 0)
    # Both interfaces press over the whole layer.
    assert result.pair_areas_mm2 == pytest.approx([area, area], rel=1e-12)
    assert departure < tolerance
    assert pressure_error < tolerance
    assert sigma_h_error < tolerance
    assert abs(force_error) < tolerance


@pytest.mark.parametrize("dim", [2, 3])
def test_three_bodies_in_equilibrium(comm, dim):
    """Each body's supports, loading and contact forces balance: the lower block's clamp
    against the layer's push (pair 0), the layer between both blocks (pairs 0 and 1) and
    its rollers, the upper block's loading against the layer's push on it (pair 1); and
    the supports' total against the loading. The balance holds to the Krylov residual:
    at the shipped rtol (1e-7) it was 5e-6 of the load, at the 1e-10 asked here 7e-9."""
    mesh, cells, solver, result = solve_layer(
        comm, dim, linear_parameters=LinearSolverParameters(rtol=1e-10, options_prefix="balance_")
    )
    solver.destroy()
    lower, upper = result.pair_forces  # on the layer, from the lower and the upper block
    rollers = sum(
        result.reactions[t] for t in (LAYER_SIDES_X, LAYER_SIDES_Y) if t in result.reactions
    )
    scale = np.linalg.norm(result.load_force)
    imbalance = {
        "lower block": result.reactions[Surface.PROXIMAL_FIXED] - lower,
        "layer": lower + upper + rollers,
        "upper block": result.load_force - upper,
        "all": result.reaction + result.load_force,
    }
    worst = {k: float(np.linalg.norm(v) / scale) for k, v in imbalance.items()}
    print(
        f"\nlayer {dim}D imbalance / load: " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
    )
    assert result.load_force[-1] < 0 < lower[-1]
    assert max(worst.values()) < 1e-6


def test_one_and_two_ranks_agree(comm):
    """A COMM_WORLD solve of the 2D layer on 2 ranks against a COMM_SELF solve on rank 0."""
    if comm.size == 1:
        pytest.skip("needs mpirun -n 2")

    def force(c):
        mesh, cells, facets = stacked_layer(c, 2)
        solver = layer_solver(mesh, cells, facets)
        f = solver.solve(INDENTATION_MM * down(2)).pair_forces
        solver.destroy()
        return f

    parallel = force(comm)
    serial = comm.bcast(force(MPI.COMM_SELF) if comm.rank == 0 else None, root=0)
    difference = np.abs(parallel - serial).max() / np.abs(serial).max()
    print(f"\n1 vs 2 ranks: pair forces {difference:.1e} apart")
    assert difference < 1e-6


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"rollers": {LAYER_SIDES_X: 2}}, r"rollers\[36\] = 2 is out of range: allowed a whole"),
        ({"rollers": {99: 0}}, r"rollers = 99 is out of range: allowed a tag of some facet"),
        (
            {"rollers": {Surface.PROXIMAL_FIXED: 0}},
            r"rollers\[11\] = 0 is out of range: allowed a tag not in fixed_tag",
        ),
    ],
)
def test_bad_supports_are_refused(comm, kwargs, message):
    mesh, cells, facets = stacked_layer(comm, 2, sizes_mm=(0.25, 0.1, 0.25))
    with pytest.raises(ValueError, match=message):
        layer_solver(mesh, cells, facets, **kwargs)


def test_a_fixed_tag_that_marks_nothing_is_refused(comm):
    mesh, cells, facets = stacked_layer(comm, 2, sizes_mm=(0.25, 0.1, 0.25))
    with pytest.raises(ValueError, match=r"fixed_tag = 99 is out of range"):
        ContactSolver(
            mesh,
            cells,
            facets,
            {Body.PROXIMAL: CARTILAGE, Body.DISTAL: CARTILAGE},
            PAIRS[1:],
            (Surface.PROXIMAL_FIXED, 99),
            Surface.DISTAL_LOADED,
        )
