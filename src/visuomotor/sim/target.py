r"""Target motion: fixed, a periodic trajectory, or held by a second arm (thesis setup 1, case 3)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from visuomotor.spatial import inverse, pose_from_vector

FloatArray = NDArray[np.float64]


class TargetMotion:
    """``wMo(t)``: pose of the target in the world at time ``t`` (s)."""

    def __init__(self, wMo0: FloatArray) -> None:
        self.wMo0 = np.asarray(wMo0, dtype=float)

    def wMo(self, t: float) -> FloatArray:
        return self.wMo0

    @property
    def moving(self) -> bool:
        return False


class TrajectoryTarget(TargetMotion):
    """``wMo(t) = wMo(0)·pose(a ⊙ sin(2π f t + φ))`` with ``a`` a ViSP pose 6-vector of amplitudes."""

    def __init__(self, wMo0: FloatArray, amplitude: FloatArray, frequency: float, phase: FloatArray) -> None:
        super().__init__(wMo0)
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.frequency = float(frequency)
        self.phase = np.asarray(phase, dtype=float)

    def wMo(self, t: float) -> FloatArray:
        offset = self.amplitude * (np.sin(2 * np.pi * self.frequency * t + self.phase) - np.sin(self.phase))
        return self.wMo0 @ pose_from_vector(offset)

    @property
    def moving(self) -> bool:
        return True


#: tag mounting on a marker arm's flange, ``fMo``: tag z opposite the flange z, so the printed (−z) face of the tag
#: looks away from the arm that holds it
TAG_ON_FLANGE = np.diag([1.0, -1.0, -1.0, 1.0])


class SecondArmTarget(TargetMotion):
    """Tag on the flange of a second arm with ``q(t) = clip(q0 + a ⊙ sin(2π f t), limits)``.

    ``wMo(t) = wMb · fk(q(t)) · fMo`` with ``fMo`` = :data:`TAG_ON_FLANGE`; the marker arm's base ``wMb`` is placed
    so that the tag is at ``wMo0`` at ``t = 0``.
    """

    def __init__(self, wMo0: FloatArray, robot: object, q0: FloatArray, amplitude: FloatArray, frequency: float,
                 fMo: FloatArray = TAG_ON_FLANGE):
        super().__init__(wMo0)
        self.robot = robot
        self.q0 = np.asarray(q0, dtype=float)
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.frequency = float(frequency)
        self.fMo = np.asarray(fMo, dtype=float)
        self.wMb = self.wMo0 @ inverse(robot.fk(self.q0) @ self.fMo)  # type: ignore[attr-defined]

    def q(self, t: float) -> FloatArray:
        q = self.q0 + self.amplitude * np.sin(2 * np.pi * self.frequency * t)
        return np.clip(q, self.robot.q_min, self.robot.q_max)  # type: ignore[attr-defined]

    def wMo(self, t: float) -> FloatArray:
        return self.wMb @ self.robot.fk(self.q(t)) @ self.fMo  # type: ignore[attr-defined]

    @property
    def moving(self) -> bool:
        return True
