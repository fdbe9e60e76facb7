r"""Master devices behind one interface: what the operator's hand commands, its buttons, and a force-feedback sink.

Every device reports a :class:`DeviceState` of one of three kinds:

* ``pose`` — the device's end-effector pose ``bMd`` in its own base frame (a haptic stylus: Phantom Omni /
  Geomagic Touch, :class:`HapticDevice`); a mapping turns the pose *change* since the clutch closed into a slave
  motion (thesis eq. 5.2);
* ``twist`` — a velocity command ``(v, ω)`` in the device frame, m/s and rad/s (rate devices:
  :class:`KeyboardDevice`, :class:`GamepadDevice`, :class:`SpaceMouseDevice`); the mapping integrates it;
* ``joint`` — joint positions of a kinematic replica of the slave (:class:`LeaderArm`, the identical-cobot master
  of thesis §5.5.2); the mapping mirrors them 1:1 (eqs. 5.6–5.8).

Buttons are named, not numbered: ``clutch`` (the dead-man / clutch: the slave follows only while it is held —
rate devices and the leader arm, which have no clutch of their own, report it held while the device is enabled),
``tool`` (close the gripper, vacuum on, socket or cutter running), ``done`` and ``abort`` (a manual step).

:meth:`Device.render_force` is the force-feedback sink: it takes the force the mapping wants the hand to feel
(N, device axes), clips it to what the device can render and returns what it rendered. Only the haptic device and
the leader arm have motors; the others render nothing (and say so by returning zeros).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BUTTONS: tuple[str, ...] = ("clutch", "tool", "done", "abort")


class DeviceError(ValueError):
    """A device that does not exist, is not connected, or was given a bad input."""


@dataclass
class DeviceState:
    """One reading of a device (``kind`` says which of ``pose``, ``twist``, ``q`` is set)."""

    kind: Literal["pose", "twist", "joint"]
    t: float
    pose: FloatArray | None = None  # 4×4 bMd (m)
    twist: FloatArray | None = None  # (v, ω) in the device frame (m/s, rad/s)
    q: FloatArray | None = None  # joint positions (rad)
    buttons: dict[str, bool] = field(default_factory=dict)

    def pressed(self, name: str) -> bool:
        return bool(self.buttons.get(name, False))

    def vector(self) -> FloatArray:
        """The state as a flat vector (for recording): pose as position + rotation vector θu, or the twist, or q."""
        if self.kind == "pose" and self.pose is not None:
            from visuomotor.spatial.transforms import _thetau

            return np.concatenate([self.pose[:3, 3], _thetau(np.ascontiguousarray(self.pose[:3, :3]))])
        if self.kind == "twist" and self.twist is not None:
            return np.asarray(self.twist, dtype=float)
        return np.asarray(self.q if self.q is not None else np.zeros(0), dtype=float)

    def button_vector(self) -> NDArray[np.bool_]:
        return np.array([self.pressed(b) for b in BUTTONS], dtype=bool)


class Device(ABC):
    """A master device (see the module docstring)."""

    kind: ClassVar[Literal["pose", "twist", "joint"]]
    name: ClassVar[str]
    max_force_n: float = 0.0  # what the device can render (0: no force feedback)

    @abstractmethod
    def read(self, t: float) -> DeviceState:
        """The device's state at time ``t`` (s)."""

    def render_force(self, force: FloatArray) -> FloatArray:
        """Render ``force`` (N, device axes) to the hand, clipped to :attr:`max_force_n` in norm; returns what was
        rendered (zeros for a device without motors)."""
        f = np.asarray(force, dtype=float).reshape(3)
        if not np.all(np.isfinite(f)):
            raise DeviceError(f"force feedback must be finite, got {f}")
        if self.max_force_n <= 0.0:
            return np.zeros(3)
        n = float(np.linalg.norm(f))
        return f if n <= self.max_force_n else f * (self.max_force_n / n)


def _check_button(name: str) -> str:
    if name not in BUTTONS:
        raise DeviceError(f"unknown button {name!r}; buttons: {', '.join(BUTTONS)}")
    return name


# ----------------------------------------------------------------------------------------------------------------
# the haptic stylus
# ----------------------------------------------------------------------------------------------------------------
@dataclass
class HapticDevice(Device):
    """A pose device with a limited workspace and force feedback: defaults of a Phantom Omni / Geomagic Touch
    (usable workspace 160 × 120 × 70 mm, 3.3 N peak force, stylus with two buttons).

    The operator's hand sets :attr:`hand_pose` (device base frame); the stylus follows it inside the workspace box
    centred at :attr:`centre_m` and stops at its walls (the arm's mechanical range). ``buttons`` hold the stylus
    buttons (grey = ``clutch``, white = ``tool``).
    """

    kind: ClassVar[Literal["pose", "twist", "joint"]] = "pose"
    name: ClassVar[str] = "haptic"
    workspace_m: tuple[float, float, float] = (0.16, 0.12, 0.07)
    centre_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_force_n: float = 3.3
    hand_pose: FloatArray = field(default_factory=lambda: np.eye(4))
    buttons: dict[str, bool] = field(default_factory=dict)
    last_force_n: FloatArray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if min(self.workspace_m) <= 0 or self.max_force_n < 0:
            raise DeviceError(f"haptic workspace must be positive and max_force_n ≥ 0, got {self.workspace_m}, "
                              f"{self.max_force_n}")

    def clip(self, p: FloatArray) -> FloatArray:
        """A position (device frame) clipped to the workspace box."""
        c, h = np.asarray(self.centre_m), 0.5 * np.asarray(self.workspace_m)
        return np.clip(p, c - h, c + h)

    def inside(self, p: FloatArray, margin_m: float = 0.0) -> bool:
        c, h = np.asarray(self.centre_m), 0.5 * np.asarray(self.workspace_m) - margin_m
        return bool(np.all(np.abs(np.asarray(p) - c) <= h))

    def read(self, t: float) -> DeviceState:
        T = np.array(self.hand_pose, dtype=float)
        T[:3, 3] = self.clip(T[:3, 3])
        return DeviceState("pose", t, pose=T, buttons=dict(self.buttons))

    def render_force(self, force: FloatArray) -> FloatArray:
        self.last_force_n = super().render_force(force)
        return self.last_force_n


# ----------------------------------------------------------------------------------------------------------------
# rate devices
# ----------------------------------------------------------------------------------------------------------------
#: keyboard → twist direction (device frame = the slave base's axes): (index into (vx, vy, vz, ωx, ωy, ωz), sign)
KEYMAP: dict[str, tuple[int, float]] = {
    "ArrowUp": (0, 1.0), "ArrowDown": (0, -1.0), "ArrowLeft": (1, 1.0), "ArrowRight": (1, -1.0),
    "PageUp": (2, 1.0), "PageDown": (2, -1.0), "w": (0, 1.0), "s": (0, -1.0), "a": (1, 1.0), "d": (1, -1.0),
    "r": (2, 1.0), "f": (2, -1.0),
    "u": (3, 1.0), "j": (3, -1.0), "i": (4, 1.0), "k": (4, -1.0), "o": (5, 1.0), "l": (5, -1.0),
}
#: keyboard → button
KEY_BUTTONS: dict[str, str] = {" ": "tool", "Enter": "done", "Escape": "abort", "Shift": "clutch"}


@dataclass
class KeyboardDevice(Device):
    """Keys held → a constant-speed twist along the slave base's axes (:data:`KEYMAP`: arrows / w-a-s-d for x-y,
    PageUp/PageDown or r/f for z, u-j / i-k / o-l for rotations about x / y / z); space toggles the tool, Enter
    is "done", Escape "abort". A rate device is its own dead-man: no key, no motion (``clutch`` always held)."""

    kind: ClassVar[Literal["pose", "twist", "joint"]] = "twist"
    name: ClassVar[str] = "keyboard"
    speed_m_s: float = 0.05
    ang_speed_rad_s: float = 0.3
    held: set[str] = field(default_factory=set)
    tool_on: bool = False
    events: dict[str, bool] = field(default_factory=dict)  # latched one-shot buttons (done, abort)

    def key_down(self, key: str) -> None:
        if key not in KEYMAP and key not in KEY_BUTTONS:
            raise DeviceError(f"unmapped key {key!r}; keys: {', '.join(list(KEYMAP) + list(KEY_BUTTONS))}")
        b = KEY_BUTTONS.get(key)
        if b == "tool" and key not in self.held:
            self.tool_on = not self.tool_on
        elif b in ("done", "abort"):
            self.events[b] = True
        self.held.add(key)

    def key_up(self, key: str) -> None:
        self.held.discard(key)

    def twist(self) -> FloatArray:
        v = np.zeros(6)
        for k in self.held:
            if k in KEYMAP:
                i, s = KEYMAP[k]
                v[i] += s
        v[:3] = np.clip(v[:3], -1, 1) * self.speed_m_s
        v[3:] = np.clip(v[3:], -1, 1) * self.ang_speed_rad_s
        return v

    def read(self, t: float) -> DeviceState:
        buttons = {"clutch": True, "tool": self.tool_on, "done": self.events.pop("done", False),
                   "abort": self.events.pop("abort", False)}
        return DeviceState("twist", t, twist=self.twist(), buttons=buttons)


@dataclass
class GamepadDevice(Device):
    """A gamepad in the browser Gamepad API's *standard* layout: left stick → x/y, right stick → z and yaw,
    the shoulder buttons LB/RB → roll, the triggers LT/RT → pitch; A (0) toggles the tool, B (1) is "done",
    Back (8) "abort". Sticks have a dead zone; output is ``speed · axis`` after it."""

    kind: ClassVar[Literal["pose", "twist", "joint"]] = "twist"
    name: ClassVar[str] = "gamepad"
    speed_m_s: float = 0.08
    ang_speed_rad_s: float = 0.4
    dead_zone: float = 0.12
    axes: list[float] = field(default_factory=lambda: [0.0] * 4)
    pressed: list[bool] = field(default_factory=lambda: [False] * 17)
    tool_on: bool = False
    _prev_a: bool = False

    def update(self, axes: list[float], buttons: list[bool | float]) -> None:
        """The browser's ``gamepad.axes`` (≥ 4 values in [-1, 1]) and ``gamepad.buttons[i].pressed``."""
        a = np.asarray(axes, dtype=float)
        if a.size < 4 or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1.0 + 1e-6):
            raise DeviceError(f"gamepad axes must be ≥ 4 finite values in [-1, 1], got {list(axes)}")
        self.axes = a[:4].tolist()
        self.pressed = [bool(b) for b in buttons] + [False] * max(0, 17 - len(buttons))
        if self.pressed[0] and not self._prev_a:
            self.tool_on = not self.tool_on
        self._prev_a = self.pressed[0]

    def _dz(self, x: float) -> float:
        if abs(x) < self.dead_zone:
            return 0.0
        return math.copysign((abs(x) - self.dead_zone) / (1.0 - self.dead_zone), x)

    def read(self, t: float) -> DeviceState:
        lx, ly, rx, ry = (self._dz(x) for x in self.axes)
        p = self.pressed
        v = np.array([-ly * self.speed_m_s, -lx * self.speed_m_s, -ry * self.speed_m_s,
                      (float(p[5]) - float(p[4])) * self.ang_speed_rad_s,
                      (float(p[7]) - float(p[6])) * self.ang_speed_rad_s, -rx * self.ang_speed_rad_s])
        return DeviceState("twist", t, twist=v, buttons={"clutch": True, "tool": self.tool_on, "done": p[1],
                                                          "abort": p[8]})


@dataclass
class SpaceMouseDevice(Device):
    """A 3Dconnexion SpaceMouse through ``pyspacemouse`` (optional extra ``visuomotor[teleop]``): six normalised
    axes in [-1, 1] → ``(speed · (x, y, z), ang_speed · (roll, pitch, yaw))``; left button = tool, right = done.
    :meth:`from_axes` converts a reading without the hardware (tests, the console)."""

    kind: ClassVar[Literal["pose", "twist", "joint"]] = "twist"
    name: ClassVar[str] = "spacemouse"
    speed_m_s: float = 0.08
    ang_speed_rad_s: float = 0.5
    dead_zone: float = 0.05
    _dev: Any = None
    _axes: FloatArray = field(default_factory=lambda: np.zeros(6))
    _buttons: tuple[bool, bool] = (False, False)

    def open(self) -> "SpaceMouseDevice":
        try:
            import pyspacemouse  # type: ignore[import-not-found]
        except ImportError:
            raise DeviceError("the SpaceMouse needs pyspacemouse and hidapi: pip install 'visuomotor[teleop]' "
                              "(or pip install pyspacemouse)") from None
        if not pyspacemouse.open():
            raise DeviceError("no SpaceMouse found (is it plugged in, and may this user read /dev/hidraw*?)")
        self._dev = pyspacemouse
        return self

    def from_axes(self, axes: FloatArray, buttons: tuple[bool, bool] = (False, False)) -> None:
        a = np.asarray(axes, dtype=float).reshape(-1)
        if a.size != 6 or not np.all(np.isfinite(a)):
            raise DeviceError(f"a SpaceMouse reading has 6 finite axes, got {axes}")
        self._axes = np.clip(a, -1.0, 1.0)
        self._buttons = (bool(buttons[0]), bool(buttons[1]))

    def read(self, t: float) -> DeviceState:
        if self._dev is not None:
            s = self._dev.read()
            self.from_axes(np.array([s.x, s.y, s.z, s.roll, s.pitch, s.yaw]),
                           (bool(s.buttons[0]), bool(s.buttons[1]) if len(s.buttons) > 1 else False))
        a = np.where(np.abs(self._axes) < self.dead_zone, 0.0, self._axes)
        v = np.concatenate([a[:3] * self.speed_m_s, a[3:] * self.ang_speed_rad_s])
        return DeviceState("twist", t, twist=v, buttons={"clutch": True, "tool": self._buttons[0],
                                                          "done": self._buttons[1], "abort": False})


# ----------------------------------------------------------------------------------------------------------------
# the identical-arm leader
# ----------------------------------------------------------------------------------------------------------------
@dataclass
class LeaderArm(Device):
    r"""A hand-guided kinematic replica of the slave (the identical-cobot master, thesis §5.5.2).

    The leader has no inertia worth modelling against the damping a person feels when guiding a Panda in
    gravity-compensated torque mode, so its joints move as a damped system driven by the hand's wrench at the
    flange and the feedback torque of the mapping (eq. 5.8: ``τ_l = τ_ext − K_{d,l} q̇_l``):

    .. math::  (D_l + J_l^\top B_h J_l)\,\dot q_l = J_l^\top F_{hand} + τ_{fb}, \quad |\dot q_l| ≤ \dot q_{max}

    with ``D_l`` the leader damping per joint (N·m·s/rad) and ``B_h`` the damping of the hand and arm holding it.
    ``chain`` is the slave's kinematic chain (same base).
    """

    kind: ClassVar[Literal["pose", "twist", "joint"]] = "joint"
    name: ClassVar[str] = "leader_arm"
    chain: Any = None
    q: FloatArray = field(default_factory=lambda: np.zeros(0))
    damping: FloatArray = field(default_factory=lambda: np.array([35.0, 35.0, 35.0, 35.0, 10.0, 10.0, 8.0]))
    dq_max: FloatArray = field(default_factory=lambda: np.array([1.9, 1.9, 1.9, 1.9, 2.2, 2.2, 2.2]))
    max_force_n: float = 60.0  # a Panda rendering 1:1 feedback at the flange (its 87 N·m joints allow more)
    buttons: dict[str, bool] = field(default_factory=lambda: {"clutch": True})
    fMt: FloatArray = field(default_factory=lambda: np.eye(4))
    tau_fb: FloatArray = field(default_factory=lambda: np.zeros(0))
    hand_pose: FloatArray | None = None  # where the hand holding the flange means to be (world); None: hands off
    hand_gains: tuple[float, float, float, float, float] = (400.0, 6.0, 20.0, 0.3, 60.0)  # k, k_rot, b, b_rot, F_max

    def __post_init__(self) -> None:
        if self.chain is None:
            raise DeviceError("a leader arm needs the kinematic chain of the arm it mirrors")
        n = self.chain.n
        if self.q.size == 0:
            self.q = np.array(self.chain.q_home, dtype=float)
        self.damping = _per_joint(self.damping, n, "damping")
        self.dq_max = _per_joint(self.dq_max, n, "dq_max")
        self.tau_fb = np.zeros(n)

    def tcp(self) -> tuple[FloatArray, FloatArray]:
        """The leader's TCP pose (world) and its 6×n Jacobian (TCP point velocity, angular velocity)."""
        from visuomotor.sim.mjarm import _tcp_state

        X = self.chain.fk_all(self.q)
        return _tcp_state(np.ascontiguousarray(X), np.ascontiguousarray(self.fMt))

    def guide(self, wrench_hand: FloatArray, dt: float, hand_damping: tuple[float, float] = (0.0, 0.0),
              J: FloatArray | None = None) -> None:
        """Advance the leader by ``dt`` under the hand's wrench (N, N·m at the TCP, world axes) and the current
        feedback torque :attr:`tau_fb`; the hand's own damping ``(b_v N·s/m, b_ω N·m·s/rad)`` on the TCP's motion
        is applied implicitly, ``(D + J^⊤ B J) q̇ = J^⊤ F + τ_fb``; joints stop at their limits. ``J``: the
        TCP Jacobian at the current joints, if the caller has it."""
        if J is None:
            _, J = self.tcp()
        rhs = J.T @ np.asarray(wrench_hand, dtype=float) + self.tau_fb
        if hand_damping[0] > 0 or hand_damping[1] > 0:
            B = np.diag([hand_damping[0]] * 3 + [hand_damping[1]] * 3)
            qd = np.linalg.solve(np.diag(self.damping) + J.T @ B @ J, rhs)
        else:
            qd = rhs / self.damping
        qd = np.clip(qd, -self.dq_max, self.dq_max)
        self.q = np.clip(self.q + qd * dt, self.chain.q_min, self.chain.q_max)
        self.qd = qd

    def hand_step(self, dt: float) -> None:
        """Advance by ``dt`` with the hand (a spring–damper toward :attr:`hand_pose`, gains :attr:`hand_gains`:
        N/m, N·m/rad, N·s/m, N·m·s/rad, force cap N) on the TCP; without a hand the leader only feels the
        feedback."""
        k, k_rot, b, b_rot, f_max = self.hand_gains
        if self.hand_pose is None:
            self.guide(np.zeros(6), dt)
            return
        from visuomotor.spatial.transforms import _thetau

        wMt, J = self.tcp()
        H = self.hand_pose
        f = k * (H[:3, 3] - wMt[:3, 3])
        n = float(np.linalg.norm(f))
        if n > f_max:
            f *= f_max / n
        tq = k_rot * _thetau(np.ascontiguousarray(H[:3, :3] @ wMt[:3, :3].T))
        self.guide(np.concatenate([f, tq]), dt, (b, b_rot), J)

    def read(self, t: float) -> DeviceState:
        return DeviceState("joint", t, q=self.q.copy(), buttons=dict(self.buttons))

    def render_torque(self, tau: FloatArray) -> FloatArray:
        """Joint torques fed back to the leader (eq. 5.8), clipped so that the equivalent TCP force stays within
        :attr:`max_force_n`; returns what was applied."""
        tau = np.asarray(tau, dtype=float)
        if not np.all(np.isfinite(tau)):
            raise DeviceError(f"feedback torque must be finite, got {tau}")
        _, J = self.tcp()
        f = np.linalg.lstsq(J[:3].T, tau, rcond=None)[0]
        n = float(np.linalg.norm(f))
        if n > self.max_force_n:
            tau = tau * (self.max_force_n / n)
        self.tau_fb = tau
        return tau

    qd: FloatArray = field(default_factory=lambda: np.zeros(0))


def _per_joint(v: FloatArray, n: int, name: str) -> FloatArray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.size < n:
        raise DeviceError(f"{name} needs {n} values (one per joint), got {a.size}")
    a = a[:n]
    if np.any(a <= 0) or not np.all(np.isfinite(a)):
        raise DeviceError(f"{name} must be positive and finite, got {a}")
    return a


DEVICES: dict[str, type[Device]] = {c.name: c for c in (HapticDevice, KeyboardDevice, GamepadDevice,
                                                           SpaceMouseDevice, LeaderArm)}


def make_device(name: str, **kwargs: Any) -> Device:
    """A device by name (:data:`DEVICES`: haptic, keyboard, gamepad, spacemouse, leader_arm)."""
    if name not in DEVICES:
        raise DeviceError(f"unknown device {name!r}; devices: {', '.join(DEVICES)}")
    return DEVICES[name](**kwargs)  # type: ignore[call-arg]
