"""growth/smoothing.py: the stimulus averaged over a length, against the Helmholtz
filter's closed form on a Neumann eigenfunction, and its conserved integral."""

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from growth.law import GrowthLawParameters, LoadRegime, growth_rates
from growth.smoothing import smoothed

N = 64  # cells a side: P1's error in the damping factor is O((pi / N)^2), about 2e-3


@pytest.fixture(scope="module")
def space():
    mesh = dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, N, N)
    return dolfinx.fem.functionspace(mesh, ("Lagrange", 1))


def integral(f):
    form = dolfinx.fem.form(f * ufl.dx)
    return MPI.COMM_WORLD.allreduce(dolfinx.fem.assemble_scalar(form), op=MPI.SUM)


@pytest.mark.parametrize("length_mm", [0.05, 0.2])
def test_a_mode_is_damped_by_one_over_one_plus_l2_k2(space, length_mm):
    """cos(pi x) on the unit square satisfies grad f . n = 0 on its boundary and
    -lap f = pi^2 f: the filter returns f / (1 + l^2 pi^2)."""
    f = dolfinx.fem.Function(space)
    f.interpolate(lambda x: np.cos(np.pi * x[0]))
    damping = 1.0 / (1.0 + (length_mm * np.pi) ** 2)
    assert damping < 0.98  # a damping the test can tell from none
    g = smoothed(f, length_mm)
    np.testing.assert_allclose(g.x.array, damping * f.x.array, atol=5e-3 * damping)


def test_the_integral_is_kept_and_a_spot_spreads(space):
    """A stimulus on one node's patch: its integral is kept (the test function 1), its
    peak falls and its support widens."""
    f = dolfinx.fem.Function(space)
    f.interpolate(lambda x: -np.exp(-(((x[0] - 0.5) ** 2 + (x[1] - 0.5) ** 2) / 0.02**2)))
    g = smoothed(f, 0.1)
    assert integral(g) == pytest.approx(integral(f), rel=1e-8)
    comm = MPI.COMM_WORLD
    peak = comm.allreduce(f.x.array.min(), op=MPI.MIN)
    assert comm.allreduce(g.x.array.min(), op=MPI.MIN) > 0.2 * peak  # compression: negative

    def nodes_below(h, level):  # owned nodes only: a ghost is another rank's node
        values = h.x.array[: space.dofmap.index_map.size_local]
        return comm.allreduce(int(np.count_nonzero(values < level)), op=MPI.SUM)

    assert nodes_below(g, 0.01 * peak) > 4 * nodes_below(f, 0.01 * peak)


def test_the_law_drives_growth_with_the_averaged_stimulus(space):
    """stimulus_length_mm > 0: eps_m is -w Cd s~ in the dynamic phase, s~ the filtered
    mean of the poses; 0 leaves the nodal stimulus."""
    cd = dolfinx.fem.Function(space)
    cd.x.array[:] = 0.01
    poses = []
    for amplitude in (-0.2, -0.4):
        s = dolfinx.fem.Function(space)
        s.interpolate(lambda x, a=amplitude: a * np.cos(np.pi * x[0]))
        poses.append(s)
    mean = dolfinx.fem.Function(space)
    mean.x.array[:] = (poses[0].x.array + poses[1].x.array) / 2
    law = GrowthLawParameters(weight_per_MPa=2.0, stimulus_length_mm=0.1)
    rates = growth_rates(cd, poses, LoadRegime.DYNAMIC, law)
    expected = -2.0 * 0.01 * smoothed(mean, 0.1).x.array
    np.testing.assert_allclose(rates.mechanical.x.array, expected, rtol=1e-12, atol=1e-15)
    nodal = growth_rates(cd, poses, LoadRegime.DYNAMIC, GrowthLawParameters(weight_per_MPa=2.0))
    np.testing.assert_allclose(nodal.mechanical.x.array, -2.0 * 0.01 * mean.x.array, rtol=1e-14)


def test_a_bad_length_is_named():
    with pytest.raises(ValueError, match=r"stimulus_length_mm = 2.*\[0"):
        GrowthLawParameters(stimulus_length_mm=2.0)
