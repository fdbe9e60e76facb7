r"""Control gains: constant and adaptive (ViSP ``vpAdaptiveGain``; thesis eq. 2.18 with deviation A3).

Adaptive gain:  :math:`λ(x) = (λ_0 - λ_∞)\,e^{-λ'_0 x/(λ_0 - λ_∞)} + λ_∞`

``λ0`` (``at_zero``) is the largest gain, used near convergence; ``λ∞`` (``at_infinity``) the gain for large
errors; ``λ'0`` (``slope_at_zero``) the magnitude of the slope at 0. The thesis prints the exponent coefficient
as ``k(0)/(k(0) − k(∞))``, a typo: with (4, 0.4, 30) the decay rate is 30/3.6 = 8.33, not 1.11.

The argument ``x`` is chosen by :data:`GainNorm` (see :func:`gain_argument`): ViSP evaluates it at
``‖L⁺e‖∞`` (a velocity-level quantity); the thesis text speaks of ``‖e‖``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Union

import numpy as np
from numpy.typing import NDArray

GainNorm = Literal["inf_of_Lpinv_e", "l2_e", "inf_e"]
GAIN_NORMS: tuple[str, ...] = ("inf_of_Lpinv_e", "l2_e", "inf_e")


@dataclass(frozen=True)
class ConstantGain:
    """``λ(x) = value``."""

    value: float

    def __post_init__(self) -> None:
        if not np.isfinite(self.value) or not 0.0 < self.value <= 1e3:
            raise ValueError(f"gain must be within (0, 1000], got {self.value}")

    def __call__(self, x: float) -> float:
        return self.value


@dataclass(frozen=True)
class AdaptiveGain:
    """``λ(x) = a·exp(−b·x) + c`` with ``a = λ0 − λ∞``, ``b = λ'0/a`` (0 if ``a ≈ 0``), ``c = λ∞``."""

    at_zero: float = 4.0
    at_infinity: float = 0.4
    slope_at_zero: float = 30.0

    def __post_init__(self) -> None:
        for name in ("at_zero", "at_infinity"):
            v = getattr(self, name)
            if not np.isfinite(v) or not 0.0 < v <= 1e3:
                raise ValueError(f"gain.{name} must be within (0, 1000], got {v}")
        if not np.isfinite(self.slope_at_zero) or not 0.0 <= self.slope_at_zero <= 1e5:
            raise ValueError(f"gain.slope_at_zero must be within [0, 1e5], got {self.slope_at_zero}")
        if self.at_infinity > self.at_zero:
            raise ValueError(
                f"gain.at_infinity ({self.at_infinity}) must not exceed gain.at_zero ({self.at_zero})"
            )

    def __call__(self, x: float) -> float:
        a = self.at_zero - self.at_infinity
        if a < 1e-12:
            return self.at_infinity
        return a * math.exp(-(self.slope_at_zero / a) * x) + self.at_infinity


Gain = Union[ConstantGain, AdaptiveGain]


def gain_argument(norm: GainNorm, e: NDArray[np.float64], direction: NDArray[np.float64]) -> float:
    """Value at which the gain is evaluated: ``‖L⁺e‖∞`` (``direction`` is the law's ``L⁺e``), ``‖e‖₂`` or ``‖e‖∞``."""
    if norm == "inf_of_Lpinv_e":
        return max(abs(x) for x in direction.tolist())
    if norm == "l2_e":
        return float(np.sqrt(e @ e))
    if norm == "inf_e":
        return float(np.max(np.abs(e)))
    raise ValueError(f"gain_norm must be one of {GAIN_NORMS}, got {norm!r}")
