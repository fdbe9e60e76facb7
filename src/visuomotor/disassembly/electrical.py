r"""Per-module electrical state, the test bed that measures it and the sorting rule that picks a bin.

End-of-life packs differ module by module, so sorting has something to decide. :func:`module_states` draws, from
one seed, every module's

* state of charge ``SoC ~ U(soc_min, soc_max)`` and its open-circuit voltage
  ``OCV = series · V_cell(SoC)`` (a LiMn₂O₄-blend cell curve, :data:`OCV_CURVE`);
* state of health ``SoH ~ N(soh_mean, soh_std)`` clipped to ``[soh_min, 1]``, capacity ``SoH · C_nominal``;
* internal resistance ``R = R_new · (1 + resistance_aging · (1 − SoH)) · LogNormal(0, resistance_spread)``;
* with probability ``defect_rate`` a defect: ``self_discharge`` (OCV collapsed by an internal soft short) or
  ``high_resistance`` (a failing weld or tab: ``R × 3``).

The test bed (:class:`TestBed`) measures OCV, R and SoH with the noise of real instruments and a finite test time;
:class:`SortingPolicy` maps a measurement to ``reuse`` / ``second_life`` / ``recycle`` (``waste`` is for non-battery
parts). The thesis gives no thresholds; the defaults follow common second-life practice (≥ 80 % SoH reusable in
the original application, 60–80 % for stationary storage).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

BINS = ("reuse", "second_life", "recycle", "waste")

#: cell open-circuit voltage (V) against state of charge, LMO/LNO blend (typical shape; uncertain values)
OCV_CURVE = (np.linspace(0.0, 1.0, 11), np.array([3.00, 3.55, 3.65, 3.72, 3.78, 3.84, 3.90, 3.96, 4.03, 4.10, 4.18]))


def cell_ocv(soc: float | np.ndarray) -> float | np.ndarray:
    """Cell open-circuit voltage (V) at state of charge ``soc`` ∈ [0, 1] (linear interpolation of the curve)."""
    return np.interp(soc, *OCV_CURVE)


class ElectricalSpec(BaseModel):
    """Distribution of module states in a pack file's ``electrical`` section."""

    model_config = ConfigDict(extra="forbid")
    soc_min: float = Field(0.15, ge=0, le=1)
    soc_max: float = Field(0.6, ge=0, le=1)
    soh_mean: float = Field(0.78, gt=0, le=1)
    soh_std: float = Field(0.08, ge=0, le=0.5)
    soh_min: float = Field(0.4, gt=0, le=1)
    resistance_aging: float = Field(2.5, ge=0, le=50)
    resistance_spread: float = Field(0.08, ge=0, le=1)
    defect_rate: float = Field(0.04, ge=0, le=1)

    @model_validator(mode="after")
    def _order(self) -> "ElectricalSpec":
        if self.soc_min > self.soc_max:
            raise ValueError(f"soc_min ({self.soc_min}) must be <= soc_max ({self.soc_max})")
        return self


@dataclass(frozen=True)
class ModuleState:
    """True electrical state of one module."""

    soc: float
    ocv_v: float
    soh: float
    capacity_ah: float
    resistance_ohm: float
    defect: str | None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def module_states(pack: Any, seed: int) -> dict[str, ModuleState]:
    """Seeded true state of every module of ``pack`` (a :class:`~visuomotor.disassembly.pack.PackModel`)."""
    spec = ElectricalSpec(**pack.electrical)
    rng = np.random.default_rng(seed)
    out: dict[str, ModuleState] = {}
    for m in pack.modules():
        mt = pack.module_types[m.module_type]
        soc = float(rng.uniform(spec.soc_min, spec.soc_max))
        soh = float(np.clip(rng.normal(spec.soh_mean, spec.soh_std), spec.soh_min, 1.0))
        r = mt.internal_resistance_ohm * (1 + spec.resistance_aging * (1 - soh)) * float(
            rng.lognormal(0.0, spec.resistance_spread))
        ocv = mt.series * float(cell_ocv(soc))
        defect = None
        if rng.uniform() < spec.defect_rate:
            defect = "self_discharge" if rng.uniform() < 0.5 else "high_resistance"
            if defect == "self_discharge":
                ocv = mt.series * float(rng.uniform(1.0, 2.8))
            else:
                r *= 3.0
        out[m.id] = ModuleState(soc=soc, ocv_v=ocv, soh=soh, capacity_ah=soh * mt.capacity_ah, resistance_ohm=r,
                                defect=defect)
    return out


@dataclass(frozen=True)
class Measurement:
    """What the test bed reports."""

    ocv_v: float
    resistance_ohm: float
    soh: float
    duration_s: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class TestBed(BaseModel):
    """Module test bed: contact pads plus a source-measure unit. ``duration_s`` is the simulated test time (an
    accelerated stand-in for the real partial-discharge test); the noise values are one standard deviation."""

    model_config = ConfigDict(extra="forbid")
    __test__ = False  # not a pytest test class
    duration_s: float = Field(3.0, ge=0, le=3600)
    ocv_noise_v: float = Field(0.002, ge=0, le=1)
    resistance_noise: float = Field(0.03, ge=0, le=1)  # relative
    soh_noise: float = Field(0.02, ge=0, le=1)

    def measure(self, state: ModuleState, rng: np.random.Generator) -> Measurement:
        return Measurement(
            ocv_v=state.ocv_v + float(rng.normal(0, self.ocv_noise_v)),
            resistance_ohm=state.resistance_ohm * (1 + float(rng.normal(0, self.resistance_noise))),
            soh=float(np.clip(state.soh + rng.normal(0, self.soh_noise), 0, 1)), duration_s=self.duration_s)


class SortingPolicy(BaseModel):
    """Bin from a measurement: defects and out-of-window voltages → recycle; then by SoH."""

    model_config = ConfigDict(extra="forbid")
    reuse_soh: float = Field(0.80, gt=0, le=1)
    second_life_soh: float = Field(0.60, gt=0, le=1)
    min_cell_ocv_v: float = Field(3.0, gt=0, le=5)  # below: deeply discharged or shorted
    max_resistance_factor: float = Field(2.0, gt=0, le=100)  # × the new module's resistance

    def decide(self, m: Measurement, series: int, r_new_ohm: float) -> Literal["reuse", "second_life", "recycle"]:
        if m.ocv_v < series * self.min_cell_ocv_v or m.resistance_ohm > self.max_resistance_factor * r_new_ohm:
            return "recycle"
        if m.soh >= self.reuse_soh:
            return "reuse"
        if m.soh >= self.second_life_soh:
            return "second_life"
        return "recycle"
