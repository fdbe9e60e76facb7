r"""The common interface of visual-servoing control laws and the :class:`Servo` task that runs one.

A control law maps a :class:`Measurement` (features and pose estimates, in the controller's *believed*
calibration) to a camera twist ``v_c = (v, ω)`` expressed in the current camera frame. Each law implements two
methods, like ViSP's ``vpServo`` built from features + desired features:

* :meth:`ControlLaw.error` — the error ``e`` the law regulates (``e = s − s*``);
* :meth:`ControlLaw.direction` — the vector ``d`` such that ``v_c = −λ d`` (``d = L̂⁺e`` for classic laws).

:class:`Servo` adds what is common to all laws: the (adaptive) gain ``λ`` evaluated on ``‖d‖∞`` (ViSP) or on
``‖e‖``, the optional continuous start of Mansard & Chaumette 2007
``v = −λ d + λ d(0) e^{−μ t}``, and saturation of the twist by uniform scaling (ViSP
``vpRobot::saturateVelocities``: every component divided by ``max_i |v_i|/v_max,i`` when that exceeds 1).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit
from visuomotor.servo.gain import ConstantGain, Gain, GainNorm, gain_argument
from visuomotor.spatial import inverse

FloatArray = NDArray[np.float64]


class FeaturesUnavailable(ValueError):
    """The measurement cannot drive this law (NaN features, no pose estimate, non-positive depth)."""


@dataclass
class Measurement:
    """Everything a control law may use at one iteration, all in the believed calibration.

    Attributes:
        s: current image points ``(N, 2)``, normalized coordinates.
        s_star: desired image points ``(N, 2)``.
        Z: current depth estimate per point ``(N,)`` in metres (from the pose estimate).
        Z_star: desired depth per point ``(N,)``.
        cMo: estimated pose of the object in the current camera frame (4×4), or ``None``.
        cdMo: desired pose of the object in the desired camera frame (4×4), or ``None``.
        points_o: object model points ``(N, 3)`` in metres (as believed), or ``None``.
    """

    s: FloatArray
    s_star: FloatArray
    Z: FloatArray
    Z_star: FloatArray
    cMo: FloatArray | None = None
    cdMo: FloatArray | None = None
    points_o: FloatArray | None = None

    def image_error(self) -> FloatArray:
        """``e = s − s*`` flattened to ``(2N,)``."""
        return (self.s - self.s_star).ravel()

    def cdMc(self) -> FloatArray:
        """Estimated pose of the current camera in the desired camera frame, ``c*Mc = c*Mo · (cMo)⁻¹``."""
        if self.cMo is None or self.cdMo is None:
            raise FeaturesUnavailable("this law needs the pose estimate cMo and the desired pose cdMo")
        return self.cdMo @ inverse(self.cMo)

    def validate(self) -> None:
        """Raise :class:`FeaturesUnavailable` if the features cannot drive a law (NaN, Z ≤ 0, shapes, collinear)."""
        if self.s.shape != self.s_star.shape or self.s.ndim != 2 or self.s.shape[1] != 2:
            raise FeaturesUnavailable(
                f"features s {self.s.shape} and s_star {self.s_star.shape} must both have shape (N, 2)"
            )
        n = self.s.shape[0]
        if n < 3:
            raise FeaturesUnavailable(f"features s need at least 3 non-collinear points, got {n}")
        if self.Z.shape != (n,) or self.Z_star.shape != (n,):
            raise FeaturesUnavailable(f"depths Z {self.Z.shape} and Z_star {self.Z_star.shape} must be ({n},)")
        code = _validate_code(self.s, self.s_star, self.Z, self.Z_star)
        if code:
            raise FeaturesUnavailable(_VALIDATION_MESSAGES[code])


_VALIDATION_MESSAGES = {
    1: "features must be finite (got NaN or infinity)",
    2: "depths Z and Z_star must be finite and > 0 m",
    3: "features s need at least 3 non-collinear points (they are collinear)",
    4: "features s_star need at least 3 non-collinear points (they are collinear)",
}


class ControlLaw(ABC):
    """Abstract visual-servoing law: ``v_c = −λ · direction(m, error(m))``."""

    #: short identifier used by the CLI, scenario files and reports
    name: str = "law"
    #: whether :meth:`direction` needs ``cMo``/``cdMo`` (3-D information)
    needs_pose: bool = False

    @abstractmethod
    def error(self, m: Measurement) -> FloatArray:
        """The error the law regulates (``e = s − s*`` in its own feature space)."""

    @abstractmethod
    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        """The 6-vector ``d`` (units of a twist per unit gain) with ``v_c = −λ d``."""


@dataclass
class ServoOutput:
    """Result of one :meth:`Servo.compute` call."""

    twist: FloatArray  # (6,) camera twist (m/s, rad/s) in the current camera frame
    error: FloatArray  # the law's error
    direction: FloatArray  # d with v = −λ d (before continuous start and saturation)
    gain: float
    saturation_scale: float  # ≥ 1 when the twist was scaled down


@dataclass
class Servo:
    """A visual-servoing task: a control law with its gain, continuous start and twist saturation.

    Args:
        law: the control law.
        gain: :class:`~visuomotor.servo.gain.ConstantGain` or :class:`~visuomotor.servo.gain.AdaptiveGain`.
        gain_norm: argument of the gain: ``"inf_of_Lpinv_e"`` (ViSP, default), ``"l2_e"``, ``"inf_e"``.
        continuous_start_mu: μ in 1/s of the continuous start (``None`` = off; ViSP/author's code use 4).
        max_linear: saturation of the linear velocity components in m/s (``None`` = no saturation).
        max_angular: saturation of the angular velocity components in rad/s.
    """

    law: ControlLaw
    gain: Gain = field(default_factory=lambda: ConstantGain(0.5))
    gain_norm: GainNorm = "inf_of_Lpinv_e"
    continuous_start_mu: float | None = None
    max_linear: float | None = None
    max_angular: float | None = None
    _d0: FloatArray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.continuous_start_mu is not None and not 0.0 < self.continuous_start_mu <= 1e3:
            raise ValueError(f"continuous_start_mu must be within (0, 1000] 1/s, got {self.continuous_start_mu}")
        for name in ("max_linear", "max_angular"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be > 0, got {v}")

    def reset(self) -> None:
        """Forget the initial direction used by the continuous start."""
        self._d0 = None

    def compute(self, m: Measurement, t: float = 0.0) -> ServoOutput:
        """Camera twist for measurement ``m`` at time ``t`` (s) since the servo started.

        Raises :class:`FeaturesUnavailable` when ``m`` cannot drive the law; callers then command zero.
        """
        m.validate()
        e = self.law.error(m)
        d = self.law.direction(m, e)
        if not math.isfinite(float(d.sum())):
            raise FeaturesUnavailable(f"law {self.law.name} produced a non-finite direction")
        lam = self.gain(gain_argument(self.gain_norm, e, d))
        v = -lam * d
        if self.continuous_start_mu is not None:
            if self._d0 is None:
                self._d0 = d.copy()
            v = v + lam * self._d0 * np.exp(-self.continuous_start_mu * t)
        v, scale = saturate_twist(v, self.max_linear, self.max_angular)
        return ServoOutput(twist=v, error=e, direction=d, gain=lam, saturation_scale=scale)


def saturate_twist(
    v: FloatArray, max_linear: float | None, max_angular: float | None
) -> tuple[FloatArray, float]:
    """Uniformly scale ``v`` so that ``|v_i| ≤ max_linear`` (i < 3) and ``|ω_i| ≤ max_angular``."""
    ratio = 1.0
    vl = v.tolist()
    if max_linear is not None:
        ratio = max(ratio, max(abs(vl[0]), abs(vl[1]), abs(vl[2])) / max_linear)
    if max_angular is not None:
        ratio = max(ratio, max(abs(vl[3]), abs(vl[4]), abs(vl[5])) / max_angular)
    if ratio > 1.0:
        return v / ratio, ratio
    return v, 1.0


@jit
def _pinv(A: FloatArray, threshold: float) -> FloatArray:
    U, sigma, Vt = np.linalg.svd(A, full_matrices=False)
    cutoff = threshold * sigma[0]
    out = np.zeros((A.shape[1], A.shape[0]))
    for k in range(sigma.shape[0]):
        if sigma[k] > cutoff:  # out += outer(Vt[k], U[:, k]) / σ_k, without the temporaries
            for i in range(out.shape[0]):
                for j in range(out.shape[1]):
                    out[i, j] += Vt[k, i] * U[j, k] / sigma[k]
    return out


def pinv(A: FloatArray, threshold: float = 1e-6) -> FloatArray:
    """SVD pseudo-inverse with singular values below ``threshold·σ_max`` treated as zero (ViSP default 1e-6)."""
    return _pinv(np.ascontiguousarray(A, dtype=float), float(threshold))


@jit
def _validate_code(s: FloatArray, s_star: FloatArray, Z: FloatArray, Z_star: FloatArray) -> int:
    """0 = fine; 1 = non-finite features; 2 = bad depth; 3 = s collinear; 4 = s* collinear."""
    for i in range(s.shape[0]):
        for j in range(2):
            if not (np.isfinite(s[i, j]) and np.isfinite(s_star[i, j])):
                return 1
        if not (np.isfinite(Z[i]) and Z[i] > 0.0 and Z_star[i] > 0.0):
            return 2
    for k, pts in enumerate((s, s_star)):
        mx, my = pts[:, 0].mean(), pts[:, 1].mean()
        cxx = cyy = cxy = 0.0
        for i in range(pts.shape[0]):
            dx, dy = pts[i, 0] - mx, pts[i, 1] - my
            cxx += dx * dx
            cyy += dy * dy
            cxy += dx * dy
        if cxx * cyy - cxy * cxy <= 1e-12 * max((cxx + cyy) ** 2, 1e-300):
            return 3 + k
    return 0
