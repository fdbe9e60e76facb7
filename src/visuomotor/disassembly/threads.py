r"""Threaded fasteners: ISO metric coarse threads and a threaded joint with breakaway and running torque.

A screw couples rotation and axial travel through its pitch ``p`` (m per turn): turning the fastener by ``θ`` rad in
the loosening sense moves it out of its hole by

.. math:: x = p\,\frac{θ}{2π},\qquad \text{turns to release} = \frac{L_e}{p},

with ``L_e`` the engaged thread length. Torque (N·m) needed to turn it:

* **breakaway** ``T_b`` — the first loosening of a tightened fastener must overcome the friction of the clamped
  joint (under the head and in the thread): commonly 1.1–1.5× the tightening torque; corroded or thread-locked
  fasteners exceed 2×. A *seized* fastener's ``T_b`` exceeds what the tool can deliver.
* **running** ``T_r`` — once loose the clamp load is gone; only thread friction and any prevailing-torque
  element remain (default 10 % of the tightening torque).
* **static** ``T_s`` — to restart a loosened fastener that has stopped: ``stiction_factor · T_r``.

The joint is a small state machine: ``tight`` (held until the applied torque exceeds ``T_b``), then ``loose``
(turning against ``T_r``; it re-sticks when it stops and restarts above ``T_s``), then ``released`` once
``x ≥ L_e``. :class:`ThreadedJoint` is the reference model; the MuJoCo cell implements the same states with a joint
lock and ``frictionloss`` (:mod:`visuomotor.disassembly.cell`) and is tested against it.

Values: ISO 261/262 coarse pitches; across-flats of hexagon heads per ISO 4017/4032 (M10: 16 mm, M12: 18 mm);
head and nut heights per ISO 4017 / ISO 4032; tightening torques of property class 8.8, lightly oiled
(µ ≈ 0.14), rounded engineering-handbook values. All of them are defaults a pack file may override.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

#: ISO metric coarse threads: pitch (m), hexagon across flats (m), bolt-head height (m), nut height (m),
#: tightening torque of a property-class 8.8 fastener, lightly oiled (N·m)
ISO_METRIC: dict[str, dict[str, float]] = {
    "M4": {"diameter": 0.004, "pitch": 0.0007, "across_flats": 0.007, "head_height": 0.0028,
           "nut_height": 0.0032, "tightening_torque": 3.0},
    "M5": {"diameter": 0.005, "pitch": 0.0008, "across_flats": 0.008, "head_height": 0.0035,
           "nut_height": 0.0047, "tightening_torque": 6.0},
    "M6": {"diameter": 0.006, "pitch": 0.001, "across_flats": 0.010, "head_height": 0.004,
           "nut_height": 0.0052, "tightening_torque": 10.0},
    "M8": {"diameter": 0.008, "pitch": 0.00125, "across_flats": 0.013, "head_height": 0.0053,
           "nut_height": 0.0068, "tightening_torque": 25.0},
    "M10": {"diameter": 0.010, "pitch": 0.0015, "across_flats": 0.016, "head_height": 0.0064,
            "nut_height": 0.0084, "tightening_torque": 49.0},
    "M12": {"diameter": 0.012, "pitch": 0.00175, "across_flats": 0.018, "head_height": 0.0075,
            "nut_height": 0.0108, "tightening_torque": 85.0},
}


def thread(size: str) -> dict[str, float]:
    """Data of an ISO metric coarse thread (``"M4"`` … ``"M12"``); ``ValueError`` listing the known sizes."""
    try:
        return ISO_METRIC[size]
    except (KeyError, TypeError):
        raise ValueError(f"unknown thread {size!r}; known sizes: {', '.join(ISO_METRIC)}") from None


def travel(turn_angle_rad: float, pitch_m: float) -> float:
    """Axial travel (m) of a screw turned by ``turn_angle_rad`` in the loosening sense: ``p θ / 2π``."""
    return pitch_m * turn_angle_rad / (2.0 * math.pi)


def turns_to_release(engaged_length_m: float, pitch_m: float) -> float:
    """Turns (revolutions) that release a fastener engaged over ``engaged_length_m``: ``L_e / p``."""
    if pitch_m <= 0 or engaged_length_m < 0:
        raise ValueError(f"need pitch > 0 m and engaged length >= 0 m, got {pitch_m}, {engaged_length_m}")
    return engaged_length_m / pitch_m


ThreadState = Literal["tight", "loose", "released"]


@dataclass
class ThreadedJoint:
    """Reference state machine of a threaded fastener (see the module docstring).

    Attributes:
        pitch: m per turn.  engaged_length: ``L_e``, m.  breakaway_torque: ``T_b``, N·m.
        running_torque: ``T_r``, N·m.  stiction_factor: ``T_s = stiction_factor · T_r``.
    """

    pitch: float
    engaged_length: float
    breakaway_torque: float
    running_torque: float
    stiction_factor: float = 1.3
    state: ThreadState = "tight"
    angle: float = 0.0  # rad turned in the loosening sense
    moving: bool = False
    history: list[tuple[float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("pitch", "engaged_length", "breakaway_torque", "running_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
        if self.running_torque > self.breakaway_torque:
            raise ValueError(f"running_torque ({self.running_torque} N·m) must not exceed breakaway_torque "
                             f"({self.breakaway_torque} N·m)")
        if self.stiction_factor < 1.0:
            raise ValueError(f"stiction_factor must be >= 1, got {self.stiction_factor}")

    @property
    def travel(self) -> float:
        """Axial travel out of the hole (m)."""
        return travel(self.angle, self.pitch)

    @property
    def static_torque(self) -> float:
        """Torque (N·m) that starts the fastener turning from rest in its current state."""
        if self.state == "tight":
            return self.breakaway_torque
        if self.state == "loose":
            return self.stiction_factor * self.running_torque
        return 0.0

    def step(self, applied_torque: float, dt: float, inertia: float = 1e-4) -> float:
        """Advance by ``dt`` (s) under ``applied_torque`` (N·m, loosening positive) acting on a rotor of
        ``inertia`` (kg·m²). Returns the angular speed (rad/s) at the end of the step. Unscrewing happens only in
        the loosening sense here (a tightening torque on a tight fastener does nothing)."""
        if self.state == "released":
            return 0.0
        omega = getattr(self, "_omega", 0.0)
        if not self.moving:
            if applied_torque <= self.static_torque:
                self._omega = 0.0
                return 0.0
            self.moving = True
            if self.state == "tight":
                self.state = "loose"
        net = applied_torque - math.copysign(self.running_torque, omega if omega != 0.0 else 1.0)
        omega_new = omega + net / inertia * dt
        if omega_new <= 0.0:  # friction stopped it within the step: it sticks again
            self.moving = False
            self._omega = 0.0
            return 0.0
        self.angle += 0.5 * (omega + omega_new) * dt
        self._omega = omega_new
        self.history.append((self.angle, applied_torque))
        if self.travel >= self.engaged_length:
            self.state = "released"
            self.moving = False
        return omega_new
