r"""Fault injection in the servo loop (a scenario's ``faults:`` block) and the loop's reactions to bad measurements.

A fault is a list of **episodes**: each lasts ``duration_steps`` control periods and starts at the steps listed in
``at`` and/or with probability ``rate`` at every step (drawn once per run from ``seed``, or from the scenario's
seed). What each kind does to the loop, and how the loop reacts, **without being told which fault is active**
(the reaction reads only the data a real controller has: the corners, their capture time stamp and the joint
encoders):

| kind | what the controller receives | reaction (``reactions`` counter) |
|---|---|---|
| dropped_frame | no measurement | hold: zero twist (``no_frame``) |
| nan_corners | ``corners`` of the corners NaN | reject, zero twist (``non_finite_corners``) |
| missing_corners | ``corners`` corners left out | reject, zero twist (``wrong_corner_count``) |
| corner_order | the corners in a cyclically shifted order | reorder: matched to the last accepted corners (``reordered``) |
| latency_spike | the measurement of ``delay_steps`` periods ago, stamped with its capture step | hold when older than ``max_age_steps`` or than one already used (``late_frame``), else use it; ``perception_late`` after ``max_lost_steps`` in a row |
| frozen_camera | the previous frame again, same stamp | hold (``stale_frame``); ``camera_frozen`` after ``max_lost_steps`` in a row |
| joint_stuck | joint ``joint`` (0-based) ignores its velocity command | encoder vs. commanded motion: after ``joint_fault_steps`` periods off by more than half the commanded step, zero command and end as ``joint_fault`` |

A rejected or held step counts as a lost step (``max_lost_steps`` in a row end the run, with the status of the
last reason: ``features_lost``, ``camera_frozen``, ``perception_late``, or ``numerical_failure`` for a non-finite
law output). The run's summary lists the steps each kind was active and the reactions taken.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

FloatArray = NDArray[np.float64]

FaultKind = Literal["dropped_frame", "nan_corners", "missing_corners", "corner_order", "latency_spike",
                    "frozen_camera", "joint_stuck"]
FAULT_KINDS: tuple[str, ...] = FaultKind.__args__  # type: ignore[attr-defined]


class FaultSpec(BaseModel):
    """One fault of a scenario's ``faults.events`` list."""

    model_config = ConfigDict(extra="forbid")

    kind: FaultKind
    rate: float = Field(0.0, ge=0.0, le=1.0)  # probability that an episode starts at a step
    at: list[int] = Field(default_factory=list)  # steps at which an episode starts
    duration_steps: int = Field(1, ge=1, le=100_000)
    corners: int = Field(1, ge=1, le=4)  # nan_corners, missing_corners
    delay_steps: int = Field(3, ge=1, le=1000)  # latency_spike
    joint: int = Field(0, ge=0, le=15)  # joint_stuck

    @model_validator(mode="after")
    def _check(self) -> "FaultSpec":
        if self.rate == 0.0 and not self.at:
            raise ValueError(f"faults.events: a {self.kind} fault needs a rate in (0, 1] or 'at' steps")
        if any(s < 0 for s in self.at):
            raise ValueError(f"faults.events.at: steps must be >= 0, got {self.at}")
        return self


class FaultsConfig(BaseModel):
    """A scenario's ``faults:`` block: the events and the reaction thresholds."""

    model_config = ConfigDict(extra="forbid")

    events: list[FaultSpec] = Field(default_factory=list)
    seed: int | None = Field(None, ge=0, le=2**32 - 1)  # default: the scenario's seed
    # a measurement older than this many control periods is not used (4: 100 ms at the default 25 ms period; a
    # delay that short against the servo's time constant 1/λ ≥ 0.25 s leaves the loop stable)
    max_age_steps: int = Field(4, ge=0, le=1000)
    joint_fault_steps: int = Field(3, ge=1, le=1000)


def schedule(spec: FaultSpec, n_steps: int, rng: np.random.Generator) -> NDArray[np.bool_]:
    """Steps (``n_steps``) at which ``spec`` is active: episodes from its ``at`` steps and its per-step ``rate``."""
    starts = np.zeros(n_steps, dtype=bool)
    if spec.rate > 0.0:
        starts |= rng.random(n_steps) < spec.rate
    at = np.asarray([s for s in spec.at if s < n_steps], dtype=int)
    starts[at] = True
    # an episode covers its start and the following duration_steps - 1 steps
    active = np.convolve(starts.astype(int), np.ones(spec.duration_steps, dtype=int))[:n_steps] > 0
    return active


@dataclass
class FaultInjector:
    """The faults of one run: corrupts the measurement stream and the joint motion at the scheduled steps."""

    cfg: FaultsConfig
    n_steps: int
    seed: int
    active: dict[str, NDArray[np.bool_]] = field(init=False)
    _specs: dict[str, FaultSpec] = field(init=False)
    _history: list[tuple[FloatArray, int]] = field(init=False, default_factory=list)
    _delivered: tuple[FloatArray, int] | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        rng = np.random.default_rng([self.cfg.seed if self.cfg.seed is not None else self.seed, 0xFA17])
        self.active, self._specs = {}, {}
        for spec in self.cfg.events:  # one entry per kind: several events of a kind are merged
            mask = schedule(spec, self.n_steps, rng)
            self.active[spec.kind] = self.active.get(spec.kind, np.zeros(self.n_steps, dtype=bool)) | mask
            self._specs[spec.kind] = spec

    def on(self, kind: str, k: int) -> bool:
        a = self.active.get(kind)
        return bool(a is not None and k < a.size and a[k])

    def measure(self, k: int, uv: FloatArray) -> tuple[FloatArray | None, int]:
        """What the controller receives at step ``k`` for the camera's corners ``uv`` (N, 2): the (possibly
        corrupted) corners or ``None``, and their capture step (the time stamp)."""
        self._history.append((uv, k))
        keep = max((s.delay_steps for s in self._specs.values() if s.kind == "latency_spike"), default=0) + 1
        del self._history[:-keep]
        out: tuple[FloatArray | None, int] = (uv, k)
        if self.on("frozen_camera", k) and self._delivered is not None:
            out = self._delivered
        elif self.on("latency_spike", k):
            d = self._specs["latency_spike"].delay_steps
            out = self._history[max(0, len(self._history) - 1 - d)]
        if out[0] is not None:
            self._delivered = (out[0], out[1])
        if self.on("dropped_frame", k):
            return None, k
        px = out[0]
        if px is None:
            return None, out[1]
        if self.on("corner_order", k):
            px = np.roll(px, 1, axis=0)
        if self.on("nan_corners", k):
            px = px.copy()
            px[: self._specs["nan_corners"].corners] = np.nan
        if self.on("missing_corners", k):
            px = px[self._specs["missing_corners"].corners:]
        return px, out[1]

    def move_joints(self, k: int, q: FloatArray, q_next: FloatArray) -> FloatArray:
        """The joint positions after step ``k``: ``q_next`` except a stuck joint, which stays at ``q``."""
        if self.on("joint_stuck", k):
            j = self._specs["joint_stuck"].joint
            if j >= q.size:
                raise ValueError(f"faults.events: joint_stuck joint must be within 0..{q.size - 1}, got {j}")
            q_next = q_next.copy()
            q_next[j] = q[j]
        return q_next

    def seen(self) -> dict[str, int]:
        """Steps each injected kind was active."""
        return {kind: int(a.sum()) for kind, a in self.active.items()}


def reorder_corners(uv: FloatArray, previous: FloatArray | None) -> tuple[FloatArray, bool]:
    """``uv`` (N, 2) in the order that best matches the last accepted corners ``previous``: the cyclic shift (a
    tag's corners can only come in a rotated order) with the smallest summed squared displacement, taken when it
    is at most a quarter of the given order's. Returns ``(corners, reordered)``."""
    if previous is None or previous.shape != uv.shape:
        return uv, False
    idx = _shifts(uv.shape[0])  # idx[s, i] = (i + s) mod N: row s is the order shifted by s
    costs = np.square(uv[idx] - previous).sum(axis=(1, 2))
    best = int(costs.argmin())
    if best != 0 and costs[best] <= 0.25 * costs[0]:
        return uv[idx[best]], True
    return uv, False


_SHIFTS: dict[int, NDArray[np.intp]] = {}


def _shifts(n: int) -> NDArray[np.intp]:
    if n not in _SHIFTS:
        _SHIFTS[n] = (np.arange(n)[None, :] + np.arange(n)[:, None]) % n
    return _SHIFTS[n]


def joint_tracking_fault(q_measured: FloatArray, q_expected: FloatArray, q_prev: FloatArray) -> NDArray[np.bool_]:
    """Joints whose encoder reading ``q_measured`` missed the commanded step ``q_expected − q_prev`` by more than
    half of it (and by more than 1e-6 rad): a joint that does not respond."""
    step = np.abs(q_expected - q_prev)
    return (np.abs(q_measured - q_expected) > np.maximum(0.5 * step, 1e-6)) & (step > 2e-6)


#: the run status when ``max_lost_steps`` lost steps in a row end a run, by the last step's reason
LOST_STATUS = {"stale_frame": "camera_frozen", "late_frame": "perception_late", "non_finite_twist": "numerical_failure"}


@dataclass
class MeasurementScreen:
    """The controller's check of each measurement before the law sees it (see the module's table): returns the
    corners to use, or ``None`` and the reason; counts every reason in ``reactions``."""

    n_points: int
    max_age_steps: int = 4
    previous: FloatArray | None = None
    last_stamp: int = -1
    reactions: dict[str, int] = field(default_factory=dict)

    def count(self, reason: str) -> None:
        self.reactions[reason] = self.reactions.get(reason, 0) + 1

    def accept(self, uv: FloatArray | None, stamp: int, k: int) -> tuple[FloatArray | None, str | None]:
        why: str | None = None
        if uv is None:
            why = "no_frame"
        elif stamp == self.last_stamp:
            why = "stale_frame"
        elif stamp < self.last_stamp or k - stamp > self.max_age_steps:
            why = "late_frame"
        else:
            self.last_stamp = stamp
            if uv.shape != (self.n_points, 2):
                why = "wrong_corner_count"
            elif not np.isfinite(uv).all():
                why = "non_finite_corners"
        if why is not None:
            self.count(why)
            return None, why
        assert uv is not None
        uv, reordered = reorder_corners(uv, self.previous)
        if reordered:
            self.count("reordered")
        self.previous = uv
        return uv, None
