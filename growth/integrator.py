"""Time stepping of growth: how a growth step is cut into sub-steps.

The joint's shape X grows at the rate the growth law gives in that shape,
dX/dt = U(eps_dot(X)): the poses' sigma_h and the density at X give the nodal
growth-strain rate eps_dot [1/step] (growth/law.py), and the eigenstrain
solve turns a strain into the displacement of the free rudiments, linearly
(growth/eigenstrain.py). A sub-step of length dt grows the shape by a strain
increment built from rates, and realigns it (growth/step.py). Two ways:

- "fixed": `substeps` equal sub-steps a step, each growing by dt eps_dot(X)
  at its start (explicit Euler, first order): the paper's own stepping at
  substeps = 1, the project's before adaptive steps. A sub-step whose
  largest increment would exceed max_strain_increment is shortened to meet it
  (`bounded`), from the rates already taken, and one whose growth inverts
  cells is retried at a quarter of its length; the next one tries
  1/substeps again, and the last of a step ends on it (`within_step`). A fast phase (the
  3D static tip) thus takes more sub-steps than a slow one, and no run is
  redone from its start with a larger count.
- "heun": the explicit trapezoidal rule, second order, with an embedded
  first-order error estimate. From X, a predictor grows dt eps_dot(X) to X*
  (as "fixed" would), the rates are taken again at X*, the shape is put back,
  and the sub-step grows by dt (eps_dot(X) + eps_dot(X*)) / 2. The difference
  between the two increments, dt |eps_dot(X*) - eps_dot(X)| / 2 at the worst
  node, estimates the Euler step's local error: above `tolerance` the
  sub-step is retried shorter from the same X (the rates at X are kept), and
  the next sub-step's length follows from it (dt (tolerance / error)^(1/2),
  the estimate's order, within a factor of 1/5 to 2). Increments stay under
  max_strain_increment by the same retry. The last sub-step of a growth step
  ends on the step, since each step has its own phase and poses.

The functions take the shape as any object with the operations of
`GrowingShape`, so that the same code steps the joint (growth/joint.py) and,
in tests, a rate law with a closed-form solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np

from models.validation import choice, number, whole

INTEGRATORS = ("fixed", "heun")

# Sub-step length control of "heun": the usual safety factor, and the bounds on how much
# one sub-step's length may change the next one's.
SAFETY, SHRINK, GROW = 0.9, 0.2, 2.0


class RetryShorter(RuntimeError):
    """Raised by a growth (advance) that a shorter sub-step may avoid, such as cells
    turned inside out: the sub-step is retried at a quarter of its length."""


class StepTooShort(RuntimeError):
    """A sub-step was cut below `min_dt_steps` without meeting its bounds."""


MAX_SUBSTEPS = 64


@dataclass(frozen=True)
class StepControl:
    """How a growth step is cut into sub-steps, read from the keys of [growth] of the
    same names; a phase may set any of them for its own steps ([[phases]].growth).

    integrator: "heun", second-order sub-steps whose length follows an error
        estimate, or "fixed", `substeps` equal explicit sub-steps (1: the paper's
        "the growth was applied ... for each step" as it is; module docstring).
    substeps: "fixed": the sub-steps a step; "heun": the first sub-step is
        1/substeps of a step. In [1, 64].
    tolerance: "heun": the largest local error of a sub-step, in growth strain [-]
        at the worst node, in (0, 1].
    max_strain_increment: the largest nodal growth-strain increment |eps_g| [-] of a
        sub-step, in (0, 1]; one that would exceed it is made shorter, from the same
        shape: the growth is a small-strain eigenstrain, linear in eps_g, with the
        rates frozen over the sub-step, so an increment of order 1 gives a shape
        that depends on how the step was cut.
    min_dt_steps: below this length [steps] a sub-step that has not met its bounds
        stops the run, in (0, 1].
    """

    integrator: str = "heun"
    substeps: int = 4
    tolerance: float = 0.01
    max_strain_increment: float = 0.1
    min_dt_steps: float = 1e-4

    def __post_init__(self):
        choice("integrator", self.integrator, INTEGRATORS)
        whole("substeps", self.substeps, 1, MAX_SUBSTEPS)
        number("tolerance", self.tolerance, 0.0, 1.0, low_open=True)
        number("max_strain_increment", self.max_strain_increment, 0.0, 1.0, low_open=True)
        number("min_dt_steps", self.min_dt_steps, 0.0, 1.0, low_open=True)

    @property
    def first_dt_steps(self) -> float:
        """The first sub-step's length [steps] (of "heun"; "fixed" takes it every time)."""
        return 1.0 / self.substeps


Evaluation = TypeVar("Evaluation")


class GrowingShape(Protocol[Evaluation]):
    """What the integrators need of a growing shape."""

    def evaluate(self) -> Evaluation:
        """The rates at the shape now (for a joint: its poses solved)."""

    def rate(self, evaluation: Evaluation) -> np.ndarray:
        """An evaluation's nodal growth-strain rate [1/step]."""

    def advance(self, increment: np.ndarray) -> None:
        """Grow by a nodal strain increment; may raise RetryShorter."""

    def keep(self) -> object:
        """The shape now, to put back."""

    def restore(self, saved: object) -> None:
        """Put a kept shape back."""

    def largest(self, values: np.ndarray) -> float:
        """The largest absolute value of a nodal array over the grown nodes (collective:
        the same on every rank)."""


@dataclass
class Substep(Generic[Evaluation]):
    """An accepted sub-step: its length [steps], the strain increment it grew by,
    the rates at its start (and at the predictor, "heun"), the error estimate
    (None for "fixed"), the tries rejected before it and the next sub-step's length."""

    dt_steps: float
    increment: np.ndarray
    start: Evaluation
    predicted: Evaluation | None
    error: float | None
    rejected: int
    next_dt_steps: float


def substep(
    shape: GrowingShape[Evaluation],
    start: Evaluation,
    t: float,
    step_end: float,
    next_dt: float,
    control: StepControl,
) -> Substep[Evaluation]:
    """One accepted sub-step from growth time `t` of the step that ends at `step_end`
    [steps], by control.integrator: "fixed" tries 1/substeps, "heun" `next_dt` (what
    the last sub-step chose); both keep within the increment bound and end on the step.

    Args:
        shape: the growing shape.
        start: the evaluation of its rates now.
        t: the growth time at the start of the sub-step [steps].
        step_end: the end of its growth step [steps].
        next_dt: "heun": the length to try [steps].
        control: the integrator, its tolerance and its bounds.

    Returns:
        The accepted sub-step; the shape has grown by its increment.

    Raises:
        StepTooShort: if the bounds cannot be met above control.min_dt_steps.
    """
    if control.integrator == "fixed":
        dt = bounded(1.0 / control.substeps, shape.largest(shape.rate(start)), control)
        return fixed(shape, start, within_step(t, dt, step_end), control)
    return heun(shape, start, within_step(t, next_dt, step_end), control)


def fixed(
    shape: GrowingShape[Evaluation], start: Evaluation, dt: float, control: StepControl
) -> Substep[Evaluation]:
    """One explicit Euler sub-step of length `dt`: grow by dt * the rate at the start;
    where the growth asks for a shorter one (RetryShorter), a quarter of it from the
    same shape, with the same rates.

    Args:
        shape: the growing shape.
        start: the evaluation of its rates now.
        dt: the sub-step's length [steps].
        control: min_dt_steps, below which the sub-step stops the run.

    Raises:
        StepTooShort: if the growth still asks for less below control.min_dt_steps.
    """
    r0 = shape.rate(start)
    rejected = 0
    while True:
        saved = shape.keep()
        try:
            increment = r0 * dt
            shape.advance(increment)
        except RetryShorter as error:
            shape.restore(saved)
            rejected, dt = rejected + 1, dt / 4
            if dt < control.min_dt_steps:
                raise StepTooShort(
                    f"the sub-step fell to {dt:.3g} steps, below {control.min_dt_steps}, "
                    f"after {rejected} tries: {error}"
                ) from error
            continue
        return Substep(dt, increment, start, None, None, rejected, dt)


def heun(
    shape: GrowingShape[Evaluation], start: Evaluation, dt: float, control: StepControl
) -> Substep[Evaluation]:
    """One accepted sub-step of the explicit trapezoidal rule (module docstring).

    Args:
        shape: the growing shape.
        start: the evaluation of its rates now (kept through the tries).
        dt: the length to try first [steps], already within the step.
        control: the tolerance and the bounds.

    Returns:
        The accepted sub-step; the shape has grown by its increment.

    Raises:
        StepTooShort: if the bounds cannot be met above control.min_dt_steps.
    """
    r0 = shape.rate(start)
    fastest = shape.largest(r0)
    rejected = 0
    while True:
        dt = bounded(dt, fastest, control)
        if dt < control.min_dt_steps:
            raise StepTooShort(
                f"the sub-step fell to {dt:.3g} steps, below {control.min_dt_steps}, without "
                f"meeting growth.tolerance = {control.tolerance} (after {rejected} tries)"
            )
        saved = shape.keep()
        try:
            shape.advance(r0 * dt)
            predicted = shape.evaluate()
        except RetryShorter:
            shape.restore(saved)
            rejected, dt = rejected + 1, dt / 4
            continue
        shape.restore(saved)
        r1 = shape.rate(predicted)
        error = 0.5 * dt * shape.largest(r1 - r0)
        increment = 0.5 * dt * (r0 + r1)
        if error <= control.tolerance and shape.largest(increment) <= control.max_strain_increment:
            try:
                shape.advance(increment)
            except RetryShorter:
                shape.restore(saved)
                rejected, dt = rejected + 1, dt / 4
                continue
            return Substep(
                dt, increment, start, predicted, error, rejected, dt * _factor(error, control)
            )
        rejected += 1
        # Within the tolerance, the increment may still pass the bound where the rates
        # rise over the sub-step (r1 > r0): shorten by what the bound asks, or the retry
        # would try the same length for ever.
        grown = shape.largest(increment)
        bound = SAFETY * control.max_strain_increment / max(grown, 1e-300)
        dt *= min(_factor(error, control), bound)


def _factor(error: float, control: StepControl) -> float:
    """How much longer the next try or sub-step may be than one of this error: the
    error of an Euler step grows as dt^2, so (tolerance / error)^(1/2), with a margin."""
    if error == 0:
        return GROW
    return min(GROW, max(SHRINK, SAFETY * math.sqrt(control.tolerance / error)))


def bounded(dt: float, fastest: float, control: StepControl) -> float:
    """The longest sub-step up to `dt` [steps] whose largest increment, at the largest
    rate `fastest` [1/step], stays within control.max_strain_increment."""
    if fastest * dt > control.max_strain_increment:
        return control.max_strain_increment / fastest
    return dt


def within_step(t: float, dt: float, step_end: float) -> float:
    """The length of a sub-step from time `t` that tries `dt` and ends on `step_end`
    [steps]: the rest of the step where dt would reach or pass it, half of it where
    dt would leave less than a sub-step's length after it."""
    rest = step_end - t
    if dt >= rest * (1 - 1e-12):
        return rest
    if dt > rest / 2:
        return rest / 2
    return dt
