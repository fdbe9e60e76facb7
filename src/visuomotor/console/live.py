r"""The console's live simulation: one cell, one teleoperated arm, camera views rendered as JPEG frames.

A background thread ticks a :class:`~visuomotor.teleop.session.TeleopSession` (keyboard and gamepad twists through
the Cartesian mapping, axes = the cell's) in real time; ``render_workers`` other threads (default 2, each with its
own GL context) render the views round-robin at ``fps`` per view. A worker copies the scene out of the simulation
under the lock and draws and JPEG-encodes it outside it (MuJoCo's ``mjr_render`` and OpenCV's encoder release the
GIL). Most of a software-rendered frame (Mesa llvmpipe) is the driver's per-draw work, single-threaded per
context, so two contexts on two cores render more frames per second than one.
Inputs from the page (:meth:`LiveCell.handle`) change the devices immediately; every frame carries the sequence
number of the last input applied before it was rendered, so a client can time key press → simulation → frame.
``done`` / ``abort`` resolve the flagged step (:meth:`LiveCell.wait_decision`), the console operator of
``visuomotor disassemble``.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from visuomotor.teleop.devices import Device, DeviceError, DeviceState, GamepadDevice, KeyboardDevice


@dataclass
class ConsoleDevice(Device):
    """The page's keyboard and gamepad as one rate device (twists add, buttons OR)."""

    kind = "twist"  # type: ignore[assignment]
    name = "console"  # type: ignore[assignment]
    keyboard: KeyboardDevice = field(default_factory=KeyboardDevice)
    gamepad: GamepadDevice = field(default_factory=GamepadDevice)
    clutch: bool = True  # the page's clutch toggle: released = the arm holds still

    def read(self, t: float) -> DeviceState:
        a, b = self.keyboard.read(t), self.gamepad.read(t)
        buttons = {k: bool(a.buttons.get(k)) or bool(b.buttons.get(k)) for k in ("tool", "done", "abort")}
        buttons["clutch"] = self.clutch
        return DeviceState("twist", t, twist=np.asarray(a.twist) + np.asarray(b.twist), buttons=buttons)


def frame_message(view: int, ack: int, seq: int, jpeg: bytes) -> bytes:
    """Binary frame message: ``<B view><I ack input seq><I frame seq>`` + JPEG bytes."""
    return struct.pack("<BII", view, ack & 0xFFFFFFFF, seq & 0xFFFFFFFF) + jpeg


class LiveCell:
    """See the module docstring. ``task``/``target`` choose the cell's state and the arm (the tool's)."""

    def __init__(self, pack: str = "leaf2011", setup: str | None = None, task: str = "unbolt", target: str | None = None,
                 seed: int = 0, size: tuple[int, int] = (640, 480), fps: float = 25.0, eye_in_hand: bool = True,
                 plan: list[dict[str, Any]] | None = None, flag: dict[str, Any] | None = None,
                 state: Any = None, pack_model: Any = None, setup_spec: Any = None, render_workers: int = 2) -> None:
        from visuomotor.teleop.mappings import CartesianDeltaMapper
        from visuomotor.teleop.session import SessionConfig, TeleopSession
        from visuomotor.teleop.tasks import TeleopTaskConfig, _arm_for, build_cell, hand_over

        if not (1 <= fps <= 60) or min(size) < 16 or max(size) > 1920:
            raise ValueError(f"fps must be within 1..60 and the view size within 16..1920 px, got {fps}, {size}")
        if not 1 <= render_workers <= 8:
            raise ValueError(f"render_workers must be within 1..8, got {render_workers}")
        cfg = TeleopTaskConfig(task=task, pack=pack, setup=setup, target=target, seed=seed, record=False)
        self.cell, self.target, skill = build_cell(cfg, video_size=size, state=state, pack_model=pack_model,
                                                   setup_spec=setup_spec)
        kinds = ("nutrunner",) if skill == "unbolt" else ("suction",) if skill == "sort" else ("gripper", "suction")
        self.arm = _arm_for(self.cell, kinds)
        hand_over(self.cell, self.arm)  # a parked arm is brought to its working posture first
        self.device = ConsoleDevice()
        self.session = TeleopSession(self.cell, self.arm.id, self.device, CartesianDeltaMapper(),
                                     SessionConfig(record=False))
        self.size, self.fps = size, fps
        # cylinders and capsules (shanks, cups, links) drawn with 12 facets around, not 28, and box faces as one
        # quad, not 4 x 4 (the 340 boxes of pack, fixtures and bins were two thirds of an overview frame): 40 %
        # less time per software-rendered frame (llvmpipe). Only the per-vertex shading of large faces under the
        # spotlight changes, by under 1 % of the image's mean intensity (docs/teleop.md)
        self.cell.model.vis.quality.numslices = 12
        self.cell.model.vis.quality.numstacks = 8
        self.cell.model.vis.quality.numquads = 1
        self.views = [f"cam:{c.id}" for c in self.cell.setup.cameras]
        if eye_in_hand and self.arm.camera:
            self.views.append(self.arm.camera)
        self.view_names = [v.replace("cam:", "") for v in self.views]
        self.frames: list[bytes | None] = [None] * len(self.views)
        self.frame_seq = [0] * len(self.views)
        self.frame_ack = [0] * len(self.views)
        self.plan = plan or []
        self.flag = flag or {"task": f"{task} {self.target}", "name": f"{task} {self.target}", "level": "S-At",
                             "reason": "console session", "arm": self.arm.id}
        self.input_seq = 0
        self.applied_seq = 0
        self.decision: str | None = None
        self._decided = threading.Event()
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._render_threads: list[threading.Thread] = []
        self.render_workers = render_workers
        self._sched = threading.Lock()  # frame slots and publication
        self._slot, self._slot_t = 0, time.perf_counter()
        self._slot_shown = [-1] * len(self.views)
        self._ack_rendered = 0  # the newest applied input that a frame in the making shows
        self.render_ms: list[float] = []
        self.error: str | None = None

    # ------------------------------------------------------------------------------------------- inputs
    def handle(self, msg: dict[str, Any]) -> None:
        """Apply a page message: ``{"type": "key", "key", "down"}``, ``{"type": "gamepad", "axes", "buttons"}``,
        ``{"type": "clutch", "on"}``, ``{"type": "done"}``, ``{"type": "abort"}``; ``seq`` (optional) numbers it.
        Bad messages raise :class:`~visuomotor.teleop.devices.DeviceError` (ValueError)."""
        if not isinstance(msg, dict) or "type" not in msg:
            raise DeviceError(f"a console message is an object with a 'type', got {msg!r}")
        kind = msg["type"]
        with self.lock:
            if kind == "key":
                key = str(msg.get("key", ""))
                (self.device.keyboard.key_down if msg.get("down", True) else self.device.keyboard.key_up)(key)
            elif kind == "gamepad":
                self.device.gamepad.update(list(msg.get("axes", [])), list(msg.get("buttons", [])))
            elif kind == "clutch":
                self.device.clutch = bool(msg.get("on", True))
            elif kind in ("done", "abort"):
                self.decision = kind
                self._decided.set()
            else:
                raise DeviceError(f"unknown console message type {kind!r}; types: key, gamepad, clutch, done, abort")
            if "seq" in msg:
                self.input_seq = max(self.input_seq, int(msg["seq"]))

    def wait_decision(self, timeout: float | None = None) -> str | None:
        """Block until the page says ``done`` or ``abort`` (``None`` after ``timeout`` s)."""
        self._decided.wait(timeout)
        return self.decision

    # --------------------------------------------------------------------------------------------- state
    def state(self) -> dict[str, Any]:
        with self.lock:
            s = self.session
            T = s.tcp()
            w = self.cell.wrench_ext(self.arm.id, noisy=False)
            return {"t": self.cell.t, "arm": self.arm.id, "target": self.target, "tcp_m": T[:3, 3].tolist(),
                    "wrench": w.tolist(), "force_n": float(np.linalg.norm(w[:3])), "peak_force_n": s.peak_force_n,
                    "failure": s.failure, "tool": self.device.read(self.cell.t).buttons.get("tool", False),
                    "clutch": self.device.clutch, "flag": self.flag, "plan": self.plan, "views": self.view_names,
                    "frame_seq": list(self.frame_seq), "input_seq": self.input_seq, "decision": self.decision,
                    "render_ms": float(np.mean(self.render_ms[-50:])) if self.render_ms else None,
                    "error": self.error}

    # ---------------------------------------------------------------------------------------------- loop
    def start(self) -> "LiveCell":
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="visuomotor-console-sim", daemon=True)
            self._thread.start()
            self._render_threads = [threading.Thread(target=self._render_loop, name=f"visuomotor-console-render{i}",
                                                     daemon=True) for i in range(self.render_workers)]
            for th in self._render_threads:
                th.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for th in (self._thread, *self._render_threads):
            if th is not None:
                th.join(timeout=5)

    def _run(self) -> None:
        """The simulation in real time: it never runs ahead of the wall clock."""
        t_wall0, t_sim0 = time.perf_counter(), self.cell.t
        while not self._stop.is_set():
            with self.lock:
                applied = self.input_seq
                if self.cell.t - t_sim0 < time.perf_counter() - t_wall0:
                    self.session.tick()
                self.applied_seq = applied
            if self.cell.t - t_sim0 >= time.perf_counter() - t_wall0:
                time.sleep(0.001)

    def _next_slot(self, period: float) -> tuple[int, float]:
        """The next frame slot (its number and wall time) for a render worker: slots ``period`` apart, never
        more than one period in the past (a slow frame does not cause a burst)."""
        with self._sched:
            k, t = self._slot, self._slot_t
            self._slot += 1
            self._slot_t = max(t + period, time.perf_counter() - period)
            return k, t

    def _render_loop(self) -> None:
        """One render worker (its own GL context): slot ``k`` renders view ``k mod n``. Several workers overlap,
        since most of a software-rendered frame is the driver's per-draw work on one core."""
        import cv2
        import mujoco

        try:
            renderer = mujoco.Renderer(self.cell.model, self.size[1], self.size[0])
        except Exception as exc:  # noqa: BLE001 - no GL context: the console still serves state
            self.error = f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl"
            return
        period = 1.0 / (self.fps * max(1, len(self.views)))
        try:
            while not self._stop.is_set():
                k, t_slot = self._next_slot(period)
                # wait for the slot, or start at once when the simulation has applied an input that no frame
                # shows yet, though never before the previous slot's time: a frame moves earlier by at most one
                # period, and the slots stay on their grid (the same rate however fast inputs come)
                while not self._stop.is_set() and (now := time.perf_counter()) < t_slot:
                    if self.applied_seq > self._ack_rendered and now >= t_slot - period:
                        break
                    time.sleep(min(t_slot - now, 0.001))
                v = k % len(self.views)
                t0 = time.perf_counter()
                with self.lock:  # the scene is copied out of the simulation's state; drawing needs no lock
                    renderer.update_scene(self.cell.data, camera=self.views[v])
                    ack = self.applied_seq
                    self._ack_rendered = max(self._ack_rendered, ack)
                img = renderer.render()
                ok, buf = cv2.imencode(".jpg", img[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 75])
                with self._sched:
                    self.render_ms.append(1e3 * (time.perf_counter() - t0))
                    if ok and k > self._slot_shown[v]:  # a frame that finished late never replaces a newer one
                        self._slot_shown[v] = k
                        self.frames[v] = buf.tobytes()
                        self.frame_ack[v] = ack
                        self.frame_seq[v] += 1
        finally:
            renderer.close()
