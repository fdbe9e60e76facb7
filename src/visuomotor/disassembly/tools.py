r"""End-of-arm tools of the disassembly cell: their specifications and the physics that sizes them.

* :class:`ParallelGripperSpec` — two fingers squeezing with a configured grasp force ``F`` (40 N Schunk, 50/60 N
  Franka Hand in the thesis; ``F`` is the sum of the two jaw forces, Schunk's definition); friction holds a part
  of weight ``m g`` while ``µ F ≥ m (g + a)``.
* :class:`SuctionSpec` — vacuum cups: the theoretical holding force is ``F = Δp · A`` with ``A`` the total cup
  area (40 kPa on the VG10 in the thesis). Vendors divide it by a safety factor (2 for a vertical lift, up to 4
  for shear/acceleration) when sizing; the *simulated* cup holds exactly ``Δp·A·η`` (``η`` the seal efficiency),
  so a leak that lowers ``Δp`` drops the part as soon as the load exceeds it.
* :class:`NutrunnerSpec` — a socket tool for 7–19 mm hexagons. ``mode="impact"`` (the thesis' custom impact
  wrench) delivers torque pulses whose reaction is taken by the internal hammer, so the arm only feels the small
  motor torque; ``mode="continuous"`` (a nutrunner) reacts its full torque into the wrist — a Panda's 12 N·m
  wrist cannot hold an M8 breakaway of ~30 N·m, which the simulation reproduces.
* :class:`CutterSpec` — the chapter-4 motorised cutter: a force band (4–8 N) on the surface.
* :class:`CameraSpec` — an eye-in-hand or fixed RGB camera (RealSense D435-like 640×480 by default).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

G = 9.81


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid")


def suction_holding_force(vacuum_pa: float, cup_diameter_m: float, n_cups: int = 1, efficiency: float = 1.0) -> float:
    """Holding force (N) of ``n_cups`` round cups of ``cup_diameter_m`` at a vacuum (pressure difference to the
    atmosphere) of ``vacuum_pa``: ``F = η · Δp · n π d²/4``."""
    if not (vacuum_pa >= 0 and cup_diameter_m > 0 and n_cups >= 1 and 0 < efficiency <= 1):
        raise ValueError(f"need vacuum >= 0 Pa, cup diameter > 0 m, n_cups >= 1, 0 < efficiency <= 1; got "
                         f"{vacuum_pa}, {cup_diameter_m}, {n_cups}, {efficiency}")
    return efficiency * vacuum_pa * n_cups * math.pi * cup_diameter_m**2 / 4.0


def friction_grip_capacity(grasp_force_n: float, friction: float) -> float:
    """Largest tangential load (N) a two-jaw friction grasp holds: ``µ · F``.

    ``F`` is the gripping force as vendors define it (Schunk): the sum of the two jaw forces, so each of the two
    contact faces carries ``F/2`` normal and up to ``µ F/2`` tangential force."""
    if not (grasp_force_n >= 0 and friction >= 0):
        raise ValueError(f"need grasp force >= 0 N and friction >= 0, got {grasp_force_n}, {friction}")
    return friction * grasp_force_n


class ParallelGripperSpec(_Spec):
    """Two-finger parallel gripper (Schunk, Franka Hand)."""

    kind: Literal["gripper"] = "gripper"
    name: str = "parallel gripper"
    grasp_force_n: float = Field(40.0, gt=0, le=500)
    max_opening_m: float = Field(0.08, gt=0.005, le=0.5)
    finger_length_m: float = Field(0.045, gt=0.005, le=0.3)
    finger_friction: float = Field(0.8, gt=0, le=2)
    closing_speed_m_s: float = Field(0.05, gt=0, le=1.0)  # free finger speed (each), set by the finger damping
    mass_kg: float = Field(0.7, ge=0, le=20)
    length_m: float = Field(0.11, gt=0.01, le=0.5)  # flange to fingertip centre (TCP)

    def capacity_n(self) -> float:
        """Largest part weight plus inertial load the grasp holds (N)."""
        return friction_grip_capacity(self.grasp_force_n, self.finger_friction)


class SuctionSpec(_Spec):
    """Vacuum gripper (OnRobot VG10, Robotiq EPick): ``n_cups`` cups of ``cup_diameter_m`` at ``vacuum_kpa``."""

    kind: Literal["suction"] = "suction"
    name: str = "vacuum gripper"
    vacuum_kpa: float = Field(40.0, gt=0, le=95)
    cup_diameter_m: float = Field(0.04, gt=0.005, le=0.3)
    n_cups: int = Field(4, ge=1, le=64)
    cup_spacing_m: float = Field(0.07, gt=0, le=1)
    seal_efficiency: float = Field(0.9, gt=0, le=1)
    safety_factor: float = Field(2.0, ge=1, le=10)  # the sizing rule the skill checks before lifting
    mass_kg: float = Field(0.8, ge=0, le=20)
    length_m: float = Field(0.12, gt=0.01, le=0.5)  # flange to cup face (TCP)
    # the cups' bellows take up this much height difference: while one cup is pressed on a part, another whose face
    # is within ``bellows_stroke_m`` of the same part seals too (its bellows stretch to the surface). The cup geoms
    # are rigid, so without it a tool tilted by 0.5° seals one cup of four (0.9 mm across the diagonal)
    bellows_stroke_m: float = Field(0.002, ge=0, le=0.02)

    def holding_force_n(self, vacuum_kpa: float | None = None) -> float:
        """Simulated holding force (N) at ``vacuum_kpa`` (default: the nominal vacuum)."""
        v = self.vacuum_kpa if vacuum_kpa is None else vacuum_kpa
        return suction_holding_force(1e3 * v, self.cup_diameter_m, self.n_cups, self.seal_efficiency)

    def max_payload_kg(self, vacuum_kpa: float | None = None) -> float:
        """Heaviest part the sizing rule allows: ``F / (safety · g)``."""
        return self.holding_force_n(vacuum_kpa) / (self.safety_factor * G)

    def cup_area_m2(self) -> float:
        return self.n_cups * math.pi * self.cup_diameter_m**2 / 4.0


class NutrunnerSpec(_Spec):
    """Socket tool for hexagon fasteners (the thesis' universal socket takes 7–19 mm)."""

    kind: Literal["nutrunner"] = "nutrunner"
    name: str = "impact wrench"
    mode: Literal["impact", "continuous"] = "impact"
    socket_range_m: tuple[float, float] = (0.007, 0.019)
    motor_torque_nm: float = Field(3.0, gt=0, le=100)  # continuous motor torque (the arm feels this)
    impact_torque_nm: float = Field(80.0, gt=0, le=2000)  # peak torque of one impact (impact mode)
    impact_rate_hz: float = Field(20.0, gt=0, le=200)
    speed_rpm: float = Field(300.0, gt=0, le=3000)
    capture_radius_m: float = Field(0.0015, gt=0, le=0.01)  # socket chamfer: lateral offset that still seats
    capture_angle_deg: float = Field(3.0, gt=0, le=20)  # axis misalignment that still seats
    phase_tolerance_deg: float = Field(4.0, gt=0, le=30)  # hexagon phase that still drops on
    magnetic: bool = True  # the socket retains the fastener after release
    mass_kg: float = Field(1.6, ge=0, le=20)
    length_m: float = Field(0.16, gt=0.01, le=0.6)  # flange to socket mouth (TCP)

    @model_validator(mode="after")
    def _range(self) -> "NutrunnerSpec":
        lo, hi = self.socket_range_m
        if not 0 < lo <= hi <= 0.05:
            raise ValueError(f"socket_range_m must be 0 < min <= max <= 0.05 m, got {self.socket_range_m}")
        return self

    def fits(self, across_flats_m: float) -> bool:
        lo, hi = self.socket_range_m
        return lo - 1e-9 <= across_flats_m <= hi + 1e-9

    def max_torque_nm(self) -> float:
        return self.impact_torque_nm if self.mode == "impact" else self.motor_torque_nm


class CutterSpec(_Spec):
    """The chapter-4 motorised slitting cutter, held in a 4–8 N force band on the surface."""

    kind: Literal["cutter"] = "cutter"
    name: str = "motorised cutter"
    force_band_n: tuple[float, float] = (4.0, 8.0)
    tolerance_m: float = Field(0.0025, gt=0, le=0.05)  # a cut within ± this of the path succeeds
    speed_m_s: float = Field(0.02, gt=0, le=0.5)
    cutting_force_n: float = Field(2.0, gt=0, le=100)  # the blade cuts where it presses at least this hard
    mass_kg: float = Field(0.9, ge=0, le=20)
    length_m: float = Field(0.36017 - 0.126, gt=0.01, le=0.6)  # iiwa media flange to cutter tip (thesis TCP)

    @model_validator(mode="after")
    def _band(self) -> "CutterSpec":
        lo, hi = self.force_band_n
        if not 0 <= lo < hi <= 100:
            raise ValueError(f"force_band_n must be 0 <= low < high <= 100 N, got {self.force_band_n}")
        if self.cutting_force_n >= lo:
            raise ValueError(f"cutting_force_n must be below the force band's low end {lo} N, "
                             f"got {self.cutting_force_n}")
        return self


class CameraSpec(_Spec):
    """A pinhole RGB camera (intrinsics in pixels). The default is RealSense D435-like colour at 640×480."""

    width: int = Field(640, ge=16, le=4096)
    height: int = Field(480, ge=16, le=4096)
    px: float = Field(615.0, gt=1, le=1e5)
    py: float = Field(615.0, gt=1, le=1e5)
    u0: float = Field(320.0, ge=0, le=4096)
    v0: float = Field(240.0, ge=0, le=4096)
    pixel_noise: float = Field(0.3, ge=0, le=10)  # std of detected keypoints (px)
    fps: float = Field(25.0, gt=0, le=500)


ToolSpec = ParallelGripperSpec | SuctionSpec | NutrunnerSpec | CutterSpec

#: tools of the thesis' set-ups (§5.4, §5.5)
TOOLS: dict[str, ToolSpec] = {
    "schunk_gripper": ParallelGripperSpec(name="Schunk two-finger gripper", grasp_force_n=40.0, mass_kg=0.9),
    "franka_hand": ParallelGripperSpec(name="Franka Hand", grasp_force_n=50.0, max_opening_m=0.08, mass_kg=0.73,
                                       length_m=0.1034),
    "vg10": SuctionSpec(name="OnRobot VG10 (star)", vacuum_kpa=40.0, cup_diameter_m=0.04, n_cups=4, mass_kg=1.6),
    "epick": SuctionSpec(name="Robotiq EPick", vacuum_kpa=40.0, cup_diameter_m=0.03, n_cups=2,
                         cup_spacing_m=0.05, mass_kg=0.7),
    "impact_wrench": NutrunnerSpec(name="custom impact wrench, universal socket 7–19 mm"),
    "cutter": CutterSpec(),
}
