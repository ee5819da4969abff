"""The [growth] table of a run: one flat TOML table, read into the growth model's
own dataclasses, each key into the one whose field bears its name.

    [growth]                     dataclass               module
    density, xi_one_at,          DensityParameters       growth/density.py
      k_per_step
    weight_per_MPa,              GrowthLawParameters     growth/law.py
      biological_share, stimulus,
      inhibition, stimulus_length_mm, support_band_mm
    integrator, substeps,        StepControl             growth/integrator.py
      tolerance, max_strain_increment, min_dt_steps

Each parameter has its default, its check and its docstring there, once. A
check names the field, which is the key; the configuration (runs/config.py)
adds where the key sits in the file (`growth.tolerance`, or
`phases[0].growth.tolerance` for a phase's own stepping).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from growth.density import DensityParameters
from growth.integrator import StepControl
from growth.law import GrowthLawParameters


@dataclass(frozen=True)
class GrowthParameters:
    """The growth model of a run: its density, its law and its time stepping."""

    density: DensityParameters = field(default_factory=DensityParameters)
    law: GrowthLawParameters = field(default_factory=GrowthLawParameters)
    stepping: StepControl = field(default_factory=StepControl)

    @classmethod
    def keys(cls) -> dict[str, str]:
        """Every key of [growth], in the order of the file's reference, with the part
        (this class's field) whose dataclass holds it."""
        return {
            f.name: part.name
            for part in dataclasses.fields(cls)
            for f in dataclasses.fields(part.default_factory)
        }

    @classmethod
    def from_table(cls, table: dict) -> GrowthParameters:
        """The parameters a [growth] table gives, its other keys at their defaults.

        Raises:
            KeyError: naming a key that is not one of keys().
            models.ParameterError: from the dataclass whose field is out of range.
        """
        return cls().replace(**table)

    def replace(self, **changes) -> GrowthParameters:
        """These parameters with some keys of [growth] changed, each checked by the
        dataclass that holds it."""
        keys = self.keys()
        unknown = sorted(set(changes) - set(keys))
        if unknown:
            raise KeyError(f"not keys of [growth]: {unknown}")
        # Part by part in a fixed order, so that every rank names the same bad key.
        parts = {}
        for part in dataclasses.fields(self):
            mine = {k: v for k, v in changes.items() if keys[k] == part.name}
            if mine:
                parts[part.name] = dataclasses.replace(getattr(self, part.name), **mine)
        return dataclasses.replace(self, **parts)

    def table(self) -> dict:
        """The flat [growth] table of these parameters, every key."""
        return {k: getattr(getattr(self, part), k) for k, part in self.keys().items()}
