"""Growth rate per node (Giorgi et al. 2014, eqs. 1-4).

    eps_b = Cd                                   biological
    eps_m = +w Cd mean_i sigma_h,i   static      compression inhibits growth
    eps_m = -w Cd mean_i sigma_h,i   dynamic     compression promotes growth
    eps_g = (eps_b + eps_m) dt

sigma_h = tr(sigma)/3 in MPa with tension positive, one P1 function per load
pose of the step; the mean runs over the poses. The paper's "sh is the
compressive hydrostatic stress" is read by `stimulus`: the signed sigma_h, or
only its compressive part min(sigma_h, 0) in each pose. Whether inhibition
may shrink the cartilage is read by `inhibition`: "resorbs" lets the net rate
eps_b + eps_m fall below zero, "stops" floors it at zero (eps_m >= -eps_b).
Nodes outside the stimulus (near the supports, growth.support_band_mm) keep
eps_m = 0. All fields are P1 functions on the same space, so the law is a
per-node operation on their arrays (ghosts included, hence consistent without
communication); only the averaging of the stimulus over a length
(`stimulus_length_mm`, growth/smoothing.py) solves.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from growth.smoothing import smoothed
from models.validation import check, choice, number, positive


class LoadRegime(str, Enum):
    """The sign of the law: which way compression acts in a loaded step."""

    STATIC = "static"  # pre-cavitation: one pose held; compression inhibits
    DYNAMIC = "dynamic"  # post-cavitation: the poses of a movement; compression promotes


SIGN = {LoadRegime.STATIC: 1.0, LoadRegime.DYNAMIC: -1.0}
STIMULI = ("signed", "compressive")
INHIBITIONS = ("resorbs", "stops")
MAX_STIMULUS_LENGTH_MM = 1.0  # about a rudiment's radius: longer averages the joint away
MAX_SUPPORT_BAND_MM = 10.0


@dataclass(frozen=True)
class GrowthLawParameters:
    """The mechanobiological part of the law, read from the keys of [growth] of the
    same names (docs/model.md section 3).

    weight_per_MPa: the mechanobiological weight w [1/MPa], >= 0; 0 = biological only.
    biological_share: instead of w, the biological share of growth the run should
        have, in (0, 1] (the paper keeps it at 0.75-0.85): w is then set once, on
        the first loaded step, so that both rudiments together have this share
        (growth/joint.py); None: w = weight_per_MPa.
    stimulus: which sigma_h drives eps_m, the paper's "sh is the compressive
        hydrostatic stress": "signed" (tension inverts the effect) or
        "compressive" (min(sigma_h, 0): tension neither promotes nor inhibits).
    inhibition: whether the paper's "inhibits" may shrink the cartilage:
        "resorbs" (the net rate eps_b + eps_m may fall below zero, as the law is
        written) or "stops" (the net rate floored at zero). w is calibrated on
        the law without the floor, so that the two readings of one run differ in
        the floor alone.
    stimulus_length_mm: not the paper's: the stimulus averaged over this length
        [mm] before it drives growth (growth/smoothing.py, a Helmholtz filter that
        keeps its integral), so that what a pressed spot grows has a size of the
        model's and not of the mesh's; 0: sigma_h at the nodes, as the paper.
    support_band_mm: nodes within this distance [mm] of the clamped and loaded
        ends take no stimulus and do not count in the calibration of w: the
        paper's Fig. 2 shows compression "due to the fixed boundary condition"
        there (0: every node counts).
    """

    weight_per_MPa: float = 1.0
    biological_share: float | None = None
    stimulus: str = "signed"
    inhibition: str = "resorbs"
    stimulus_length_mm: float = 0.0
    support_band_mm: float = 0.0

    def __post_init__(self):
        number("weight_per_MPa", self.weight_per_MPa, 0.0)
        if self.biological_share is not None:
            number("biological_share", self.biological_share, 0.0, 1.0, low_open=True)
        choice("stimulus", self.stimulus, STIMULI)
        choice("inhibition", self.inhibition, INHIBITIONS)
        number("stimulus_length_mm", self.stimulus_length_mm, 0.0, MAX_STIMULUS_LENGTH_MM)
        number("support_band_mm", self.support_band_mm, 0.0, MAX_SUPPORT_BAND_MM)


@dataclass(frozen=True)
class GrowthRates:
    """P1 fields of one step: rates [1/step] and the growth strain [-]."""

    biological: dolfinx.fem.Function
    mechanical: dolfinx.fem.Function
    strain: dolfinx.fem.Function


def growth_rates(
    cd: dolfinx.fem.Function,
    sigma_h,
    regime: LoadRegime,
    params: GrowthLawParameters,
    stimulated: np.ndarray | None = None,
    dt_steps: float = 1.0,
) -> GrowthRates:
    """The rates and growth strain at every node.

    Args:
        cd: the chondrocyte density, P1.
        sigma_h: the hydrostatic stresses of the step's poses (an empty list:
            an unloaded step, eps_m = 0), interpolated into the space of cd,
            which is exact when they are P1 on the same mesh.
        regime: static or dynamic.
        params: the weight and the readings of the stimulus and of inhibition,
            and the stimulus's length (its share and band are the caller's:
            they need the joint).
        stimulated: per node of cd's space (ghosts included), whether it takes
            the stimulus; None: every node.
        dt_steps: the growth time the strain is grown over [steps], > 0.

    Returns:
        The biological and mechanical rates and the growth strain.
    """
    regime = LoadRegime(regime)
    positive("dt_steps", dt_steps)
    V = cd.function_space
    mean_sigma = dolfinx.fem.Function(V)
    for s in sigma_h:
        pose = dolfinx.fem.Function(V)
        pose.interpolate(s)
        stimulus = (
            np.minimum(pose.x.array, 0.0) if params.stimulus == "compressive" else pose.x.array
        )
        mean_sigma.x.array[:] += stimulus / len(sigma_h)
    if sigma_h and params.stimulus_length_mm > 0:
        mean_sigma = smoothed(mean_sigma, params.stimulus_length_mm)
    if stimulated is not None:
        mean_sigma.x.array[~stimulated] = 0.0

    eps_b, eps_m, eps_g = (
        dolfinx.fem.Function(V, name=n)
        for n in ("biological_rate", "mechanical_rate", "growth_strain")
    )
    eps_b.x.array[:] = cd.x.array
    eps_m.x.array[:] = SIGN[regime] * params.weight_per_MPa * cd.x.array * mean_sigma.x.array
    if params.inhibition == "stops":
        eps_m.x.array[:] = np.maximum(eps_m.x.array, -eps_b.x.array)
    eps_g.x.array[:] = (eps_b.x.array + eps_m.x.array) * dt_steps
    return GrowthRates(eps_b, eps_m, eps_g)


def biological_share(rates: GrowthRates, cell_tags, body: int) -> float:
    """Biological share of the growth of one rudiment:

        int_body |eps_b| dx / int_body (|eps_b| + |eps_m|) dx,

    in [0, 1]; absolute values so that an inhibiting (negative) mechanical
    rate counts as mechanical influence instead of cancelling biological
    growth. The paper keeps this at 0.75-0.85 (Germiller and Goldstein 1997).
    """
    mesh = rates.biological.function_space.mesh
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=cell_tags)
    b, m = (abs(f) * dx(int(body)) for f in (rates.biological, rates.mechanical))
    comm = mesh.comm
    bio, mech = (
        comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(f)), op=MPI.SUM) for f in (b, m)
    )
    check("biological + mechanical growth of body", bio + mech, bio + mech > 0, "> 0")
    return bio / (bio + mech)
