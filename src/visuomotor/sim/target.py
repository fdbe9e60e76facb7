r"""Target motion: fixed, a periodic trajectory, or held by a second arm (thesis setup 1, case 3)."""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass
class SecondArmTarget(TargetMotion):
    """Tag on the flange of a second arm with ``q(t) = clip(q0 + a ⊙ sin(2π f t), limits)``.

    The marker arm's base is placed so that the tag is at ``wMo0`` at ``t = 0`` (the tag frame coincides with
    the marker arm's flange frame).
    """

    def __init__(self, wMo0: FloatArray, robot: object, q0: FloatArray, amplitude: FloatArray, frequency: float):
        super().__init__(wMo0)
        self.robot = robot
        self.q0 = np.asarray(q0, dtype=float)
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.frequency = float(frequency)
        self.wMb = self.wMo0 @ inverse(robot.fk(self.q0))  # type: ignore[attr-defined]

    def q(self, t: float) -> FloatArray:
        q = self.q0 + self.amplitude * np.sin(2 * np.pi * self.frequency * t)
        return np.clip(q, self.robot.q_min, self.robot.q_max)  # type: ignore[attr-defined]

    def wMo(self, t: float) -> FloatArray:
        return self.wMb @ self.robot.fk(self.q(t))  # type: ignore[attr-defined]

    @property
    def moving(self) -> bool:
        return True
