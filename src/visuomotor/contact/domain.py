r"""Domain randomization of the workpiece (thesis §4.3.2, Table 4.2, eqs. 4.11–4.13, deviation A13).

:class:`ParameterRange` is one randomized quantity with its global range ``[l₋, l₊]`` and the space it is
sampled in (``"log10"`` for stiffness — Table 4.2's log-uniform — or ``"linear"``). :class:`LinearCurriculum`
is the thesis' time-varying window:

.. math::
    F_N = F_0 + (1 − F_0)\,g(N),\quad g(N) = \min(1, N/N_{max}),\qquad
    l_{N±} = l_− + (1 ± F_N)\frac{l_+ − l_−}{2}

applied in the parameter's own space (so for stiffness the window is centred on the log midpoint
10^6.5 ≈ 3.2e6 N/m, not the linear one ≈ 5e8), and ``g`` is clamped at 1: the thesis trains past
``N_max = 2500`` episodes, where the unclamped window would exceed the global range (A13).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

Space = Literal["linear", "log10"]


class ParameterRange(BaseModel):
    """Global range of one parameter and its sampling space (uniform in that space)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    low: float
    high: float
    space: Space = "linear"

    @model_validator(mode="after")
    def _check(self) -> "ParameterRange":
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"ParameterRange needs finite low ≤ high, got [{self.low}, {self.high}]")
        if self.space == "log10" and self.low <= 0:
            raise ValueError(f"a log10 range needs low > 0, got {self.low}")
        return self

    def _to(self, v: float) -> float:
        return math.log10(v) if self.space == "log10" else v

    def _from(self, u: float) -> float:
        return 10.0**u if self.space == "log10" else u

    def window(self, fraction: float) -> tuple[float, float]:
        """``(l_{N−}, l_{N+})`` for the window fraction ``F_N`` ∈ [0, 1], computed in the sampling space."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"fraction must be within [0, 1], got {fraction}")
        lo, hi = self._to(self.low), self._to(self.high)
        return self._from(lo + (1 - fraction) * (hi - lo) / 2), self._from(lo + (1 + fraction) * (hi - lo) / 2)

    def sample(self, rng: np.random.Generator, fraction: float = 1.0) -> float:
        a, b = self.window(fraction)
        return self._from(rng.uniform(self._to(a), self._to(b)))


class LinearCurriculum(BaseModel):
    """``F_N = F0 + (1 − F0)·min(1, N/N_max)`` (eqs. 4.11, 4.13); thesis F0 = 0.05, N_max = 2500."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    f0: float = Field(0.05, ge=0.0, le=1.0)
    n_max: int = Field(2500, ge=1, le=10**9)

    def fraction(self, episode: int) -> float:
        if episode < 0:
            raise ValueError(f"episode must be ≥ 0, got {episode}")
        return self.f0 + (1.0 - self.f0) * min(1.0, episode / self.n_max)


#: Table 4.2
STIFFNESS = ParameterRange(low=1e4, high=1e9, space="log10")
FRICTION = ParameterRange(low=0.1, high=1.2, space="linear")

#: Table 4.3 (deviation A12: the frictions of cases 3 and 4 lie outside the 0.1–1.2 training range)
CASE_STUDIES: dict[str, dict[str, float | bool]] = {
    "case1": {"stiffness": 9.22116e7, "friction": 0.95413, "in_distribution": True},
    "case2": {"stiffness": 2.19674e6, "friction": 0.797441, "in_distribution": True},
    "case3": {"stiffness": 5.06996e5, "friction": 1.32379, "in_distribution": False},
    "case4": {"stiffness": 9.79874e8, "friction": 1.40105, "in_distribution": False},
}
