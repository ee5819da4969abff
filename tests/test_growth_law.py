"""Growth law: signs of the mechanical rate, the mean over poses, the biological share."""

import dolfinx
import numpy as np
import pytest

from growth.law import GrowthLawParameters, LoadRegime, biological_share, growth_rates
from test_growth_meshes import blocks

CD = 0.01  # a uniform density [1/step]


@pytest.fixture
def fields(comm):
    mesh, tags = blocks(comm, 2, n=4)
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    cd = dolfinx.fem.Function(V)
    cd.x.array[:] = CD

    def uniform(value):
        f = dolfinx.fem.Function(V)
        f.x.array[:] = value
        return f

    return tags, cd, uniform


@pytest.mark.parametrize(
    "phase, grows", [(LoadRegime.STATIC, "less"), (LoadRegime.DYNAMIC, "more")]
)
def test_compression_inhibits_static_and_promotes_dynamic_growth(fields, phase, grows):
    tags, cd, uniform = fields
    sigma = -0.2  # MPa, compressive
    rates = growth_rates(cd, [uniform(sigma)], phase, GrowthLawParameters(weight_per_MPa=0.5))
    sign = 1 if phase == LoadRegime.STATIC else -1
    assert np.allclose(rates.biological.x.array, CD)
    assert np.allclose(rates.mechanical.x.array, sign * 0.5 * CD * sigma, rtol=1e-14)
    growth = rates.strain.x.array
    assert np.all(growth < CD) if grows == "less" else np.all(growth > CD)


def test_mechanical_rate_is_the_mean_over_poses(fields):
    tags, cd, uniform = fields
    poses = [uniform(s) for s in (-0.3, 0.1, -0.1)]
    rates = growth_rates(cd, poses, "dynamic", GrowthLawParameters(), dt_steps=2.0)
    assert np.allclose(rates.mechanical.x.array, -CD * (-0.1), rtol=1e-13)
    assert np.allclose(rates.strain.x.array, 2.0 * (CD + CD * 0.1), rtol=1e-13)


def test_unloaded_step_is_biological_only(fields):
    tags, cd, uniform = fields
    rates = growth_rates(cd, [], LoadRegime.STATIC, GrowthLawParameters())
    assert np.all(rates.mechanical.x.array == 0)
    assert biological_share(rates, tags, 1) == 1.0


@pytest.mark.parametrize("body", [1, 2])
def test_biological_share_per_rudiment(fields, body):
    """Share = |Cd| / (|Cd| + w |Cd sigma|) = 1 / (1 + w |sigma|) for uniform fields,
    on each rudiment with its own stress."""
    tags, cd, uniform = fields
    sigma = uniform(0.0)
    V = sigma.function_space
    on_distal = dolfinx.fem.locate_dofs_topological(V, 2, tags.find(2))
    sigma.x.array[:] = -0.25
    sigma.x.array[on_distal] = 1.0
    rates = growth_rates(cd, [sigma], LoadRegime.STATIC, GrowthLawParameters(weight_per_MPa=1.0))
    expected = {1: 1 / 1.25, 2: 1 / 2.0}[body]
    assert biological_share(rates, tags, body) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "key, value", [("weight_per_MPa", -1.0), ("biological_share", 0.0), ("support_band_mm", -1.0)]
)
def test_bad_parameters_are_named(key, value):
    with pytest.raises(ValueError, match=f"{key} = {value!r}"):
        GrowthLawParameters(**{key: value})


def test_a_growth_time_that_is_not_positive_is_named(fields):
    tags, cd, uniform = fields
    with pytest.raises(ValueError, match="dt_steps = 0.0"):
        growth_rates(cd, [], LoadRegime.STATIC, GrowthLawParameters(), dt_steps=0.0)


def test_unknown_phase_is_refused(fields):
    tags, cd, uniform = fields
    with pytest.raises(ValueError, match="'paused'"):
        growth_rates(cd, [], "paused", GrowthLawParameters())


def test_stresses_may_come_from_another_p1_space(fields):
    """The contact solver builds its own P1 space: nodal values carry over exactly."""
    tags, cd, uniform = fields
    mesh = cd.function_space.mesh
    sigma = dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, ("Lagrange", 1)))
    sigma.interpolate(lambda x: -0.1 * x[0] + 0.05 * x[1])
    rates = growth_rates(cd, [sigma], LoadRegime.STATIC, GrowthLawParameters())
    x = cd.function_space.tabulate_dof_coordinates()
    assert np.allclose(
        rates.mechanical.x.array, CD * (-0.1 * x[:, 0] + 0.05 * x[:, 1]), rtol=1e-12, atol=1e-16
    )


def test_varying_fields_and_tension_node_by_node(fields):
    """Cd and sigma_h varying over the rudiments, sigma_h compressive on one and in
    tension on the other: node by node, tension promotes static growth and inhibits
    dynamic growth (the signs of eqs. 3-4), and each share is the ratio of the
    integrals of the nodal rates."""
    tags, cd, uniform = fields
    V = cd.function_space
    y = V.tabulate_dof_coordinates()[:, 1]
    distal = dolfinx.fem.locate_dofs_topological(V, 2, tags.find(2))
    cd.x.array[:] = CD * (1 + 0.5 * y)
    sigma = uniform(0.0)
    sigma.x.array[:] = -0.2 * (1 + y)  # compression on the proximal block ...
    sigma.x.array[distal] = 0.3 * (1 + y[distal])  # ... tension on the distal one
    tension = sigma.x.array > 0
    w, dt = 0.5, 0.5
    # The blocks are unit squares, the fields depend on y alone: the integral of a P1
    # field over a block is the trapezoidal rule over the rows of nodes (n = 4).
    rows = np.linspace(0.0, 1.0, 5)

    def trapezoid(f):
        return float(np.sum((f[1:] + f[:-1]) / 2 * np.diff(rows)))

    for phase, sign in ((LoadRegime.STATIC, 1.0), (LoadRegime.DYNAMIC, -1.0)):
        rates = growth_rates(
            cd, [sigma], phase, GrowthLawParameters(weight_per_MPa=w), dt_steps=dt
        )
        mechanical = sign * w * cd.x.array * sigma.x.array
        np.testing.assert_allclose(rates.mechanical.x.array, mechanical, rtol=1e-14, atol=0)
        np.testing.assert_allclose(
            rates.strain.x.array, dt * (cd.x.array + mechanical), rtol=1e-14, atol=0
        )
        more = rates.strain.x.array > dt * cd.x.array
        # Static: compression inhibits, tension promotes; dynamic: the other way round.
        assert np.array_equal(more, tension if phase == LoadRegime.STATIC else ~tension)
        for body, stress in ((1, -0.2), (2, 0.3)):
            B = trapezoid(CD * (1 + 0.5 * rows))
            M = trapezoid(w * CD * (1 + 0.5 * rows) * abs(stress) * (1 + rows))
            assert biological_share(rates, tags, body) == pytest.approx(B / (B + M), rel=1e-12)


def test_compressive_stimulus_ignores_tension_pose_by_pose(fields):
    """stimulus = "compressive": min(sigma_h, 0) in each pose, then the mean: a pose
    in tension neither promotes nor inhibits, and does not cancel another's compression."""
    tags, cd, uniform = fields
    poses = [uniform(s) for s in (-0.3, 0.6)]
    for stimulus, mean in (("signed", (-0.3 + 0.6) / 2), ("compressive", -0.3 / 2)):
        params = GrowthLawParameters(weight_per_MPa=2.0, stimulus=stimulus)
        rates = growth_rates(cd, poses, LoadRegime.DYNAMIC, params)
        np.testing.assert_allclose(rates.mechanical.x.array, -2.0 * CD * mean, rtol=1e-14)
    only_tension = growth_rates(
        cd, [uniform(0.4)], LoadRegime.STATIC, GrowthLawParameters(stimulus="compressive")
    )
    assert np.all(only_tension.mechanical.x.array == 0)


def test_inhibition_that_stops_floors_the_net_rate_at_zero(fields):
    """inhibition = "stops": where the mechanical rate would undo more than the
    biological one (static compression past 1/w, dynamic tension past 1/w), the net
    rate is zero; where it only slows or promotes growth, the law is unchanged."""
    tags, cd, uniform = fields
    x = cd.function_space.tabulate_dof_coordinates()
    sigma = uniform(0.0)
    sigma.x.array[:] = -2.0 * x[:, 1]  # 0 to -2 MPa: w sigma_h passes -1 at y = 0.5
    w = 1.0
    for phase, inhibited in ((LoadRegime.STATIC, x[:, 1] > 0.5), (LoadRegime.DYNAMIC, None)):
        law = GrowthLawParameters(weight_per_MPa=w, inhibition="resorbs")
        resorbs = growth_rates(cd, [sigma], phase, law)
        stops = growth_rates(cd, [sigma], phase, GrowthLawParameters(w, inhibition="stops"))
        if inhibited is None:  # dynamic compression promotes: nothing to floor
            np.testing.assert_array_equal(stops.strain.x.array, resorbs.strain.x.array)
            continue
        assert np.any(resorbs.strain.x.array[inhibited] < 0)  # the case has resorption
        np.testing.assert_array_equal(stops.strain.x.array[inhibited], 0.0)
        np.testing.assert_array_equal(
            stops.strain.x.array[~inhibited], resorbs.strain.x.array[~inhibited]
        )
        np.testing.assert_allclose(
            stops.mechanical.x.array[inhibited], -stops.biological.x.array[inhibited], rtol=0
        )
    tension = growth_rates(
        cd, [uniform(3.0)], LoadRegime.DYNAMIC, GrowthLawParameters(w, inhibition="stops")
    )
    np.testing.assert_array_equal(tension.strain.x.array, 0.0)


def test_nodes_outside_the_stimulus_grow_biologically(fields):
    """`stimulated` False: eps_m = 0 there, the law unchanged elsewhere."""
    tags, cd, uniform = fields
    x = cd.function_space.tabulate_dof_coordinates()
    stimulated = x[:, 1] > 0.5
    rates = growth_rates(cd, [uniform(-0.2)], LoadRegime.STATIC, GrowthLawParameters(), stimulated)
    np.testing.assert_allclose(rates.mechanical.x.array[stimulated], CD * -0.2, rtol=1e-14)
    assert np.all(rates.mechanical.x.array[~stimulated] == 0)
    np.testing.assert_allclose(rates.strain.x.array[~stimulated], CD, rtol=1e-14)


def test_bad_stimulus_is_named():
    with pytest.raises(ValueError, match="stimulus = 'tensile'.*'signed'"):
        GrowthLawParameters(stimulus="tensile")
    with pytest.raises(ValueError, match="inhibition = 'never'.*'resorbs'"):
        GrowthLawParameters(inhibition="never")
