"""The growth time stepping (growth/integrator.py) on rate laws with closed-form
solutions, through the same functions that step a joint: the orders of the
fixed sub-steps and of Heun's rule, the error control, a rejected sub-step."""

import numpy as np
import pytest

from growth.integrator import (
    RetryShorter,
    StepControl,
    StepTooShort,
    fixed,
    heun,
    substep,
    within_step,
)

# dx/dt = -k x^2 per node: x(t) = x0 / (1 + k x0 t), a nonlinear law whose rate falls
# as the "shape" grows, as the inhibition does where compression spreads.
K = np.array([0.5, 1.0, 2.0, 4.0])
X0 = np.ones(4)


def exact(t):
    return X0 / (1 + K * X0 * t)


class Shape:
    """A nodal state x with the integrator's operations; counts the evaluations."""

    def __init__(self, fail_first_advances=0, sign=-1.0):
        self.x = X0.copy()
        self.evaluations = 0
        self.fail = fail_first_advances
        self.sign = sign

    def evaluate(self):
        self.evaluations += 1
        return self.sign * K * self.x**2

    def advance(self, increment):
        if self.fail > 0:
            self.fail -= 1
            raise RetryShorter("as if cells turned inside out")
        self.x = self.x + increment

    def keep(self):
        return self.x.copy()

    def restore(self, saved):
        self.x = saved.copy()

    @staticmethod
    def rate(evaluation):
        return evaluation

    @staticmethod
    def largest(values):
        return largest(values)


def largest(a):
    return float(np.abs(a).max())


# A bound that no test's increment reaches: the tests see the method alone.
UNBOUNDED = StepControl(integrator="fixed", tolerance=1.0, max_strain_increment=1.0)


def integrate(method, n, control=UNBOUNDED):
    """x(1) by n equal sub-steps of `method`."""
    shape = Shape()
    for _ in range(n):
        start = shape.evaluate()
        if method == "fixed":
            fixed(shape, start, 1 / n, control)
        else:
            heun(shape, start, 1 / n, control)
    return largest(shape.x - exact(1.0))


@pytest.mark.parametrize("method, order", [("fixed", 1), ("heun", 2)])
def test_order_of_the_stepping_on_a_closed_form_law(method, order):
    errors = [integrate(method, n) for n in (16, 32, 64)]
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert observed == pytest.approx([order, order], abs=0.1)


def adaptive(tolerance, first_dt=0.25):
    """x(1) by Heun's sub-steps chosen by the error control, as a run takes them."""
    control = StepControl(integrator="heun", tolerance=tolerance, max_strain_increment=1.0)
    shape, t, dt, substeps = Shape(), 0.0, first_dt, []
    start = shape.evaluate()
    while t < 1.0:
        dt = within_step(t, dt, 1.0)
        step = heun(shape, start, dt, control)
        t, dt = t + step.dt_steps, step.next_dt_steps
        substeps.append(step)
        start = shape.evaluate()
    return largest(shape.x - exact(1.0)), substeps, t


def test_adaptive_steps_meet_their_tolerance_and_converge_with_it():
    coarse, steps_coarse, t = adaptive(1e-3)
    assert t == pytest.approx(1.0, abs=1e-12)
    assert all(s.error <= 1e-3 for s in steps_coarse)
    fine, steps_fine, _ = adaptive(1e-3 / 4)
    # Local errors ~ dt^2 of the estimate: a quarter of the tolerance halves dt, and
    # the second-order global error falls about fourfold; at least by 2.5 here.
    assert fine < coarse / 2.5
    assert len(steps_coarse) < len(steps_fine) <= 3 * len(steps_coarse)
    # Short where the law is fast (the start), longer as it slows down.
    assert steps_coarse[-2].dt_steps > 2 * steps_coarse[0].dt_steps


def test_a_sub_step_above_its_tolerance_is_retried_shorter_from_the_same_shape():
    control = StepControl(integrator="heun", tolerance=1e-4, max_strain_increment=1.0)
    shape = Shape()
    start = shape.evaluate()
    step = heun(shape, start, 0.5, control)
    assert step.rejected >= 1 and step.dt_steps < 0.5 and step.error <= 1e-4
    # One evaluation at the start, one predictor per try: the start's rates are kept.
    assert shape.evaluations == 1 + step.rejected + 1
    # The accepted sub-step grew from the start shape, not from a rejected predictor.
    assert shape.x == pytest.approx(X0 + step.increment, abs=0)


@pytest.mark.parametrize("method", ["fixed", "heun"])
def test_a_growth_that_asks_for_a_shorter_step_gets_a_quarter_of_it(method):
    """Cells turned inside out, say: the sub-step is retried from the same shape."""
    control = StepControl(integrator=method, tolerance=1.0, max_strain_increment=1.0)
    shape = Shape(fail_first_advances=1)
    start = shape.evaluate()
    if method == "fixed":
        step = fixed(shape, start, 0.2, control)
    else:
        step = heun(shape, start, 0.2, control)
    assert step.rejected == 1 and step.dt_steps == pytest.approx(0.05)
    assert shape.x == pytest.approx(X0 + step.increment, abs=0)


def test_a_growth_that_always_asks_for_less_stops_naming_why():
    control = StepControl(integrator="fixed", min_dt_steps=1e-3)
    shape = Shape(fail_first_advances=100)
    with pytest.raises(StepTooShort, match="below 0.001, after 4 tries: as if cells"):
        fixed(shape, shape.evaluate(), 0.25, control)


def test_fixed_sub_steps_take_their_count_within_the_bound():
    """substep(): "fixed" tries 1/substeps and shortens a sub-step to the increment
    bound, from the rates taken; the fastest rate of the law at the start is -4."""
    shape = Shape()
    loose = StepControl(integrator="fixed", substeps=4, max_strain_increment=1.0)
    assert substep(shape, shape.evaluate(), 0.0, 1.0, 0.5, loose).dt_steps == 0.25
    shape = Shape()
    tight = StepControl(integrator="fixed", substeps=4, max_strain_increment=0.1)
    step = substep(shape, shape.evaluate(), 0.0, 1.0, 0.5, tight)
    assert step.dt_steps == pytest.approx(0.1 / 4) and largest(step.increment) == pytest.approx(0.1)


def test_the_increment_bound_shortens_the_sub_step():
    control = StepControl(integrator="heun", tolerance=1.0, max_strain_increment=0.01)
    shape = Shape()
    start = shape.evaluate()
    step = heun(shape, start, 0.5, control)
    assert largest(step.increment) <= 0.01
    assert step.dt_steps == pytest.approx(0.01 / 4.0, rel=0.2)  # the fastest rate is -4


def test_an_increment_past_the_bound_at_the_predictor_shortens_the_try():
    """A law whose rate rises over the sub-step (dx/dt = +k x^2): within the tolerance,
    the trapezoidal increment passes the bound that the start's rates kept; the try is
    shortened by what the bound asks (it once retried the same length for ever)."""
    control = StepControl(integrator="heun", tolerance=1.0, max_strain_increment=0.05)
    shape = Shape(sign=+1.0)
    step = heun(shape, shape.evaluate(), 0.5, control)
    assert step.rejected >= 1 and largest(step.increment) <= 0.05


def test_a_tolerance_below_reach_stops_naming_it():
    control = StepControl(integrator="heun", tolerance=1e-14, min_dt_steps=1e-3)
    shape = Shape()
    with pytest.raises(StepTooShort, match="below 0.001"):
        heun(shape, shape.evaluate(), 0.5, control)


def test_sub_steps_end_on_the_step():
    assert within_step(0.0, 0.25, 1.0) == 0.25
    assert within_step(0.7, 0.25, 1.0) == pytest.approx(0.15)  # not 0.25 and then 0.05
    assert within_step(0.8, 0.25, 1.0) == pytest.approx(0.2)
    assert within_step(2.9, 0.5, 3.0) == pytest.approx(0.1)
