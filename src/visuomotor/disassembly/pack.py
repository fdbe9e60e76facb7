r"""Battery packs as data: a validated pack file (YAML/JSON) → :class:`PackModel`.

A pack file describes a pack the way a disassembly engineer does, without code:

* ``cell_types`` and ``module_types`` (size, mass, series/parallel cells, nominal electrical values);
* ``stacks`` of modules: how many, where, the **stacking axis** and the **module orientation** (which pack axis
  each of the module's length / width / thickness axes lies along — "on edge" or "flat" follows from it), the
  clamping end plate and its bolts, the stack mounting nuts, the series bus bars with their terminal bolts, the
  bus-bar cover and terminal covers;
* further ``components`` (cases, covers, battery controller, junction box, service plug, brackets…) with box
  geometry, mass, what they rest on (``parent``), the fasteners that hold them (explicit positions or a
  perimeter pattern), what else must come off first (``blocked_by``) and any sealant/glue force
  (``adhesion_n``);
* ``benchmark_targets``: per skill (``unbolt``, ``remove_part``, ``sort``, ``cut``) the expanded ids the benchmark
  runs it on, each checked to be of a kind the skill acts on (threaded fasteners, removable parts, modules, module
  covers);
* ``parameters`` that are uncertain and therefore not constants: any value written ``"${name}"`` takes
  ``parameters[name]``, and a user overrides them per run (``{"parameters.name": value}``).

:func:`load_pack` expands that description into explicit :class:`Component` and :class:`Fastener` records with
pack-frame poses, and checks it: every reference resolves, masses add up (a module is at least as heavy as its
cells and cover, the listed parts no heavier than the pack), parts lie inside the lower case, stacks are
face-to-face. Errors raise :class:`PackError` naming the field.

Frames and units: the **pack frame** ``p`` of each file (the Leaf's: origin at the centre of the lower-case
floor, x to the vehicle front, y to the left, z up); poses as ``pos_m`` (m) and ``rpy_deg`` (roll, pitch, yaw
about the fixed x, y, z axes, degrees); a fastener's ``axis`` points out of its hole, the direction it travels
when loosened. SI units everywhere else.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from visuomotor._jit import jit
from visuomotor.disassembly.electrical import ElectricalSpec
from visuomotor.disassembly.threads import ISO_METRIC, thread

FloatArray = NDArray[np.float64]
PACK_DIR = Path(__file__).parent / "packs"

#: densities (kg/m³) for parts whose mass the file does not give
DENSITY = {"steel": 7850.0, "aluminium": 2700.0, "copper": 8960.0, "plastic": 1200.0, "pcb": 1850.0,
           "composite": 1600.0, "cell": 2300.0}

ComponentType = Literal[
    "lower_case", "upper_case", "service_plug", "controller", "junction_box", "cover", "bus_bar", "bus_bar_cover",
    "terminal_cover", "end_plate", "stack_frame", "module", "module_cover", "cell", "member", "bracket", "harness",
    "heater",
]
FastenerKind = Literal["bolt", "nut", "screw", "clip", "connector"]
GraspKind = Literal["gripper", "suction", "none"]
#: what a benchmark target of each skill must be: fastener kinds (unbolt) or component types
BENCHMARK_TARGET_TYPES: dict[str, tuple[str, ...]] = {
    "unbolt": ("bolt", "nut", "screw"),  # threaded fasteners
    "remove_part": ("upper_case", "service_plug", "controller", "junction_box", "cover", "bus_bar", "bus_bar_cover",
                    "terminal_cover", "end_plate", "module", "module_cover", "cell", "member", "bracket", "heater"),
    "sort": ("module", "cell"),
    "cut": ("module_cover", "cover", "bus_bar_cover"),  # what the cut skill accepts; the benchmark cuts module covers
}
AXES = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0),
        "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}


class PackError(ValueError):
    """A pack file is invalid; the message names the field."""


# ==================================================================================================================
# file schema
# ==================================================================================================================
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _vec3(v: list[float], name: str, positive: bool = False) -> list[float]:
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{name} must be 3 finite numbers, got {v}")
    if positive and min(v) <= 0:
        raise ValueError(f"{name} must be > 0 in every direction (m), got {v}")
    if max(abs(x) for x in v) > 50.0:
        raise ValueError(f"{name} must be within ±50 m, got {v}")
    return [float(x) for x in v]


def _axis(v: str | list[float], name: str) -> list[float]:
    if isinstance(v, str):
        if v not in AXES:
            raise ValueError(f"{name} must be one of {sorted(AXES)} or a 3-vector, got {v!r}")
        return list(AXES[v])
    a = np.asarray(_vec3(list(v), name), dtype=float)
    n = float(np.linalg.norm(a))
    if n < 1e-9:
        raise ValueError(f"{name} must be a non-zero direction, got {v}")
    return (a / n).tolist()


class BoxSpec(_Strict):
    """A box: full extents ``size_m`` (m), centred at ``pos_m`` with orientation ``rpy_deg`` (parent frame)."""

    size_m: list[float]
    pos_m: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0])

    @field_validator("size_m")
    @classmethod
    def _s(cls, v: list[float]) -> list[float]:
        return _vec3(v, "size_m", positive=True)

    @field_validator("pos_m", "rpy_deg")
    @classmethod
    def _p(cls, v: list[float]) -> list[float]:
        return _vec3(v, "pos_m/rpy_deg")


class FastenerDefaults(_Strict):
    """Thread data of a fastener group; geometry defaults come from the ISO table."""

    kind: FastenerKind = "bolt"
    thread: str | None = "M6"
    engaged_length_m: float | None = Field(None, gt=0, le=0.2)
    tightening_torque_nm: float | None = Field(None, gt=0, le=1000)
    breakaway_factor: float = Field(1.3, ge=1.0, le=10.0)
    running_fraction: float = Field(0.1, gt=0, le=1.0)
    length_m: float | None = Field(None, gt=0, le=1.0)
    mass_kg: float | None = Field(None, gt=0, le=5.0)
    bin: Literal["reuse", "second_life", "recycle", "waste"] = "recycle"

    @field_validator("thread")
    @classmethod
    def _t(cls, v: str | None) -> str | None:
        if v is not None and v not in ISO_METRIC:
            raise ValueError(f"thread must be one of {list(ISO_METRIC)}, got {v!r}")
        return v

    @model_validator(mode="after")
    def _threaded(self) -> "FastenerDefaults":
        if self.kind in ("bolt", "nut", "screw") and self.thread is None:
            raise ValueError(f"a {self.kind} needs a thread (one of {list(ISO_METRIC)})")
        return self


class PerimeterPattern(_Strict):
    """Fasteners evenly spaced on the perimeter of a rectangle (centre, side lengths in x and y of the parent
    frame), ``per_side = (n_x, n_y)`` on the sides along x and along y; the four corners are included."""

    center_m: list[float]
    size_m: list[float] = Field(min_length=2, max_length=2)
    per_side: list[int] = Field(min_length=2, max_length=2)

    @field_validator("per_side")
    @classmethod
    def _n(cls, v: list[int]) -> list[int]:
        if min(v) < 2 or max(v) > 50:
            raise ValueError(f"per_side must be 2–50 fasteners per side (corners included), got {v}")
        return v

    def positions(self) -> list[list[float]]:
        cx, cy, cz = _vec3(self.center_m, "perimeter.center_m")
        lx, ly = self.size_m
        nx, ny = self.per_side
        pts: list[tuple[float, float]] = []
        xs = np.linspace(-lx / 2, lx / 2, nx)
        ys = np.linspace(-ly / 2, ly / 2, ny)
        pts += [(x, -ly / 2) for x in xs] + [(x, ly / 2) for x in xs]
        pts += [(-lx / 2, y) for y in ys[1:-1]] + [(lx / 2, y) for y in ys[1:-1]]
        return [[cx + x, cy + y, cz] for x, y in pts]


class FastenerGroup(FastenerDefaults):
    """Fasteners holding one component: at ``positions_m`` (the surface point under the head, pack frame) or on a
    ``perimeter``, all with the same ``axis`` (out of the hole)."""

    positions_m: list[list[float]] | None = None
    perimeter: PerimeterPattern | None = None
    axis: str | list[float] = "+z"

    @model_validator(mode="after")
    def _where(self) -> "FastenerGroup":
        if (self.positions_m is None) == (self.perimeter is None):
            raise ValueError("a fastener group needs exactly one of positions_m or perimeter")
        for p in self.positions_m or []:
            _vec3(p, "positions_m[i]")
        _axis(self.axis, "axis")
        return self

    def points(self) -> list[list[float]]:
        return self.positions_m if self.positions_m is not None else self.perimeter.positions()  # type: ignore[union-attr]


class ComponentSpec(_Strict):
    """One explicitly listed component (see the module docstring)."""

    id: str
    type: ComponentType
    name: str | None = None
    boxes: list[BoxSpec] = Field(min_length=1)
    mass_kg: float | None = Field(None, gt=0, le=1000)
    material: str = "steel"
    parent: str | None = None
    fasteners: list[FastenerGroup] = Field(default_factory=list)
    blocked_by: list[str] = Field(default_factory=list)
    covers: Literal["inside", "none"] = "none"  # "inside": blocks every part whose centre lies under it
    adhesion_n: float = Field(0.0, ge=0, le=5000)
    grasp: GraspKind | None = None
    bin: Literal["reuse", "second_life", "recycle", "waste"] = "recycle"

    @field_validator("id")
    @classmethod
    def _id(cls, v: str) -> str:
        _check_id(v)
        return v

    @field_validator("material")
    @classmethod
    def _mat(cls, v: str) -> str:
        if v not in DENSITY:
            raise ValueError(f"material must be one of {sorted(DENSITY)}, got {v!r}")
        return v


class CellTypeSpec(_Strict):
    size_m: list[float]
    mass_kg: float = Field(gt=0, le=50)
    capacity_ah: float = Field(gt=0, le=1000)
    nominal_voltage_v: float = Field(gt=0, le=10)
    chemistry: str = "Li-ion"

    @field_validator("size_m")
    @classmethod
    def _s(cls, v: list[float]) -> list[float]:
        return _vec3(v, "size_m", positive=True)


class ModuleTypeSpec(_Strict):
    """Module geometry in its own axes: ``size_m = (length, width, thickness)``; terminals on ``terminal_face``."""

    size_m: list[float]
    mass_kg: float = Field(gt=0, le=200)
    cell_type: str
    series: int = Field(ge=1, le=100)
    parallel: int = Field(ge=1, le=100)
    nominal_voltage_v: float = Field(gt=0, le=1000)
    capacity_ah: float | None = Field(None, gt=0, le=5000)
    internal_resistance_ohm: float = Field(gt=0, le=10)
    terminal_face: Literal["+width", "-width", "+length", "-length"] = "+width"
    terminal_spacing_m: float = Field(0.2, gt=0, le=5)
    terminal_height_m: float = Field(0.006, ge=0, le=0.1)  # terminal posts the bus bars sit on
    terminal_size_m: float = Field(0.012, gt=0, le=0.1)
    cover_mass_kg: float = Field(0.25, gt=0, le=50)
    cover_thickness_m: float = Field(0.001, gt=0, le=0.05)

    @field_validator("size_m")
    @classmethod
    def _s(cls, v: list[float]) -> list[float]:
        return _vec3(v, "size_m", positive=True)


class EndPlateSpec(_Strict):
    thickness_m: float = Field(0.012, gt=0, le=0.2)
    margin_m: float = Field(0.01, ge=0, le=0.2)  # how far the plate overhangs the module block
    mass_kg: float | None = Field(None, gt=0, le=100)
    material: str = "aluminium"
    bolts: FastenerDefaults = Field(default_factory=lambda: FastenerDefaults(thread="M8", engaged_length_m=0.016))
    bolt_inset_m: float = Field(0.025, gt=0, le=0.5)  # bolt centres from the plate edges


class MountingSpec(FastenerDefaults):
    count: Literal[2, 4] = 4
    bracket_m: float = Field(0.03, gt=0, le=0.5)  # how far the brackets stick out of the stack footprint


class BusBarSpec(_Strict):
    size_m: list[float] = Field(default_factory=lambda: [0.06, 0.02, 0.003])  # along the stack, across, thick
    mass_kg: float | None = Field(None, gt=0, le=10)
    bolts: FastenerDefaults = Field(default_factory=lambda: FastenerDefaults(thread="M6", engaged_length_m=0.008,
                                                                             tightening_torque_nm=5.5))


class CoverSpec(_Strict):
    thickness_m: float = Field(0.004, gt=0, le=0.1)
    mass_kg: float | None = Field(None, gt=0, le=100)
    material: str = "plastic"
    fastener: FastenerKind = "clip"
    adhesion_n: float = Field(0.0, ge=0, le=5000)
    bin: Literal["reuse", "second_life", "recycle", "waste"] = "waste"


class StackSpec(_Strict):
    """``count`` modules face to face along ``stacking_axis`` (pack frame), the block centred at ``center_m``;
    ``module_axes`` says which pack axis each module axis lies along."""

    id: str
    module_type: str
    count: int = Field(ge=1, le=500)
    center_m: list[float]
    stacking_axis: str = "+x"
    module_axes: dict[Literal["length", "width", "thickness"], str]
    gap_m: float = Field(0.001, ge=0, le=0.1)
    end_plate: EndPlateSpec = Field(default_factory=EndPlateSpec)
    mounting: MountingSpec | None = Field(default_factory=lambda: MountingSpec(kind="nut", thread="M8",
                                                                               engaged_length_m=0.012))
    bus_bars: BusBarSpec | None = Field(default_factory=BusBarSpec)
    bus_bar_cover: CoverSpec | None = Field(default_factory=CoverSpec)
    terminal_covers: bool = True
    parent: str = "lower_case"
    frame_blocked_by: list[str] = Field(default_factory=list)  # what must go before the whole stack comes out

    @field_validator("id")
    @classmethod
    def _id(cls, v: str) -> str:
        _check_id(v)
        return v

    @model_validator(mode="after")
    def _axes(self) -> "StackSpec":
        if set(self.module_axes) != {"length", "width", "thickness"}:
            raise ValueError("module_axes must give length, width and thickness")
        dirs = [tuple(_axis(v, f"module_axes.{k}")) for k, v in self.module_axes.items()]
        M = np.array(dirs)
        if not np.allclose(np.abs(M) @ np.abs(M).T, np.eye(3), atol=1e-9) or abs(abs(np.linalg.det(M)) - 1) > 1e-9:
            raise ValueError(f"module_axes must be three different pack axes (±x, ±y, ±z), got {self.module_axes}")
        if np.linalg.det(M) < 0:
            raise ValueError(f"module_axes must form a right-handed frame (length × width = thickness), got "
                             f"{self.module_axes}; reverse one of them")
        s = np.array(_axis(self.stacking_axis, "stacking_axis"))
        t = np.array(_axis(self.module_axes["thickness"], "module_axes.thickness"))
        if abs(abs(float(s @ t)) - 1.0) > 1e-9:
            raise ValueError("stacking_axis must be the modules' thickness axis (modules stack face to face), got "
                             f"stacking_axis {self.stacking_axis} and thickness along {self.module_axes['thickness']}")
        return self


class PackSpec(_Strict):
    """The whole pack file."""

    name: str
    title: str = ""
    description: str = ""
    frame: str = ""
    mass_kg: float = Field(gt=0, le=5000)
    published_envelope_m: list[float] | None = None
    parameters: dict[str, float] = Field(default_factory=dict)
    cell_types: dict[str, CellTypeSpec]
    module_types: dict[str, ModuleTypeSpec]
    stacks: list[StackSpec] = Field(default_factory=list)
    components: list[ComponentSpec] = Field(min_length=1)
    electrical: ElectricalSpec = Field(default_factory=ElectricalSpec)
    #: the benchmark's targets of each skill (expanded ids, e.g. ``front_lh.bb03.b01``), in a fixed order; the
    #: first one is the skill's default target. Checked against the expanded pack (:func:`_check_targets`).
    benchmark_targets: dict[str, list[str]] = Field(default_factory=dict)

    @field_validator("benchmark_targets")
    @classmethod
    def _targets(cls, v: dict[str, list[str]]) -> dict[str, list[str]]:
        for skill, ids in v.items():
            if skill not in BENCHMARK_TARGET_TYPES:
                raise ValueError(f"unknown skill {skill!r}; benchmark_targets keys must be among "
                                 f"{', '.join(BENCHMARK_TARGET_TYPES)}")
            if not ids:
                raise ValueError(f"{skill}: list at least one target (or leave the skill out)")
            dup = sorted({x for x in ids if ids.count(x) > 1})
            if dup:
                raise ValueError(f"{skill}: duplicate targets {', '.join(dup)}")
        return v

    @model_validator(mode="after")
    def _refs(self) -> "PackSpec":
        for m_name, m in self.module_types.items():
            if m.cell_type not in self.cell_types:
                raise ValueError(f"module_types.{m_name}.cell_type {m.cell_type!r} is not in cell_types "
                                 f"({sorted(self.cell_types)})")
        for i, s in enumerate(self.stacks):
            if s.module_type not in self.module_types:
                raise ValueError(f"stacks[{i}].module_type {s.module_type!r} is not in module_types "
                                 f"({sorted(self.module_types)})")
        if not any(c.type == "lower_case" for c in self.components):
            raise ValueError("components must include the lower_case (type lower_case) everything stands on")
        return self


def _check_id(v: str) -> None:
    if not v or not all(ch.isalnum() or ch in "_-" for ch in v):
        raise ValueError(f"ids use letters, digits, '_' and '-' only (dots are added by the expansion), got {v!r}")


# ==================================================================================================================
# expanded model
# ==================================================================================================================
def rotation_from_rpy_deg(rpy: list[float] | FloatArray) -> FloatArray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` from fixed-axis roll, pitch, yaw in degrees."""
    r, p, y = np.deg2rad(np.asarray(rpy, dtype=float))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@dataclass(frozen=True)
class Box:
    """A box in the pack frame: centre, rotation (columns = box axes) and full extents (m)."""

    center: FloatArray
    R: FloatArray
    size: FloatArray

    @property
    def volume(self) -> float:
        return float(np.prod(self.size))

    def corners(self) -> FloatArray:
        s = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]) * self.size
        return s @ self.R.T + self.center

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        c = self.corners()
        return c.min(axis=0), c.max(axis=0)


@dataclass
class Fastener:
    """One threaded fastener, clip or connector, with its pack-frame head pose.

    ``head_pos``: centre of the top of the head (or nut), pack frame; ``axis``: unit vector out of the hole (the
    loosening travel direction); ``seat_pos``: where the head sits on the clamped part.
    """

    id: str
    kind: FastenerKind
    thread: str | None
    holds: str  # the component it fastens
    seat_pos: FloatArray
    axis: FloatArray
    engaged_length_m: float
    tightening_torque_nm: float
    breakaway_torque_nm: float
    running_torque_nm: float
    length_m: float
    mass_kg: float
    bin: str = "recycle"

    @property
    def threaded(self) -> bool:
        return self.kind in ("bolt", "nut", "screw")

    @property
    def pitch_m(self) -> float:
        return thread(self.thread)["pitch"] if self.thread else 0.0

    @property
    def across_flats_m(self) -> float:
        return thread(self.thread)["across_flats"] if self.thread else 0.0

    @property
    def head_height_m(self) -> float:
        if not self.thread:
            return 0.004
        t = thread(self.thread)
        return t["nut_height"] if self.kind == "nut" else t["head_height"]

    @property
    def head_pos(self) -> FloatArray:
        return self.seat_pos + self.head_height_m * self.axis

    @property
    def turns_to_release(self) -> float:
        return self.engaged_length_m / self.pitch_m if self.threaded else 0.0

    def pMf(self) -> FloatArray:
        """Pose of the fastener frame in the pack frame: origin at the head top centre, z = axis, x towards a
        hexagon corner (fixed by a deterministic phase taken from the id)."""
        z = self.axis
        a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = a - (a @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        phase = np.deg2rad((sum(map(ord, self.id)) * 7) % 60)
        x, y = math.cos(phase) * x + math.sin(phase) * y, -math.sin(phase) * x + math.cos(phase) * y
        T = np.eye(4)
        T[:3, :3] = np.column_stack([x, y, z])
        T[:3, 3] = self.head_pos
        return T


@dataclass
class Component:
    """One part of the pack (see :data:`ComponentType`)."""

    id: str
    type: str
    name: str
    boxes: list[Box]
    mass_kg: float
    material: str
    parent: str | None
    fasteners: list[str] = field(default_factory=list)
    blocked_by: list[str] = field(default_factory=list)
    adhesion_n: float = 0.0
    grasp: str = "none"
    bin: str = "recycle"
    stack: str | None = None
    index: int | None = None  # position in its stack (modules), 0 = the fixed end
    module_type: str | None = None
    removal_axis: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    @property
    def center(self) -> FloatArray:
        vols = np.array([b.volume for b in self.boxes])
        return np.sum([b.center * v for b, v in zip(self.boxes, vols)], axis=0) / vols.sum()

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        lo = np.min([b.aabb()[0] for b in self.boxes], axis=0)
        hi = np.max([b.aabb()[1] for b in self.boxes], axis=0)
        return lo, hi

    def pMo(self) -> FloatArray:
        """Pose of the component frame in the pack frame: the first box's centre and axes."""
        T = np.eye(4)
        T[:3, :3] = self.boxes[0].R
        T[:3, 3] = self.boxes[0].center
        return T

    def top_face_corners(self) -> FloatArray:
        """The four corners of the first box's face whose outward normal points most upwards (pack frame),
        ordered counter-clockwise seen from above."""
        b = self.boxes[0]
        k = int(np.argmax(np.abs(b.R[2])))  # box axis closest to vertical
        sgn = 1.0 if b.R[2, k] > 0 else -1.0
        i, j = [a for a in range(3) if a != k]
        c = b.center + sgn * 0.5 * b.size[k] * b.R[:, k]
        ei, ej = 0.5 * b.size[i] * b.R[:, i], 0.5 * b.size[j] * b.R[:, j]
        pts = np.array([c - ei - ej, c + ei - ej, c + ei + ej, c - ei + ej])
        ang = np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0])
        return pts[np.argsort(ang)]


@dataclass
class Stack:
    id: str
    modules: list[str]
    stacking_axis: FloatArray
    module_axes: dict[str, FloatArray]
    orientation: Literal["on_edge", "flat", "upright"]
    end_plate: str
    frame: str


@dataclass
class ModuleType:
    name: str
    size_m: FloatArray
    mass_kg: float
    cell_type: str
    series: int
    parallel: int
    nominal_voltage_v: float
    capacity_ah: float
    internal_resistance_ohm: float


@dataclass
class PackModel:
    """The expanded pack: components and fasteners by id, stacks, module and cell types."""

    name: str
    title: str
    frame: str
    mass_kg: float
    components: dict[str, Component]
    fasteners: dict[str, Fastener]
    stacks: dict[str, Stack]
    module_types: dict[str, ModuleType]
    cell_types: dict[str, CellTypeSpec]
    parameters: dict[str, float]
    electrical: dict[str, float]
    spec: PackSpec
    published_envelope_m: list[float] | None = None
    benchmark_targets: dict[str, list[str]] = field(default_factory=dict)

    # ---------------------------------------------------------------------------------------------- queries
    def modules(self) -> list[Component]:
        return [c for c in self.components.values() if c.type == "module"]

    def cells(self) -> list[Component]:
        return [c for c in self.components.values() if c.type == "cell"]

    def of_type(self, kind: str) -> list[Component]:
        return [c for c in self.components.values() if c.type == kind]

    def get(self, item_id: str) -> Component | Fastener:
        """A component or fastener by id; ``KeyError`` listing near matches otherwise."""
        if item_id in self.components:
            return self.components[item_id]
        if item_id in self.fasteners:
            return self.fasteners[item_id]
        raise KeyError(_unknown(item_id, list(self.components) + list(self.fasteners), "pack item"))

    def children(self, comp_id: str) -> list[str]:
        return [c.id for c in self.components.values() if c.parent == comp_id]

    def blockers(self, item_id: str) -> list[str]:
        """What must be removed directly before ``item_id`` can come off: its fasteners, the components listed in
        ``blocked_by`` and, for a fastener, whatever blocks access to it: a cover over the part it holds, and any
        removable part in the tool's way (:meth:`access_blockers`)."""
        if item_id in self.fasteners:
            f = self.fasteners[item_id]
            held = self.components[f.holds]
            covers = [b for b in held.blocked_by if self.components[b].type in ("upper_case", "cover", "bus_bar_cover",
                                                                                "terminal_cover")]
            return covers + [b for b in self.access_blockers(item_id) if b not in covers]
        c = self.components[item_id]
        return list(c.fasteners) + list(c.blocked_by)

    #: how far out along a fastener's axis the socket tool (and the flange behind it) needs free space (m), from
    #: ``ACCESS_START_M`` above the head top
    ACCESS_LENGTH_M = 0.35
    ACCESS_START_M = 0.004
    #: radius of the socket tool's body (a nutrunner's 30–35 mm housing)
    ACCESS_RADIUS_M = 0.03

    def access_blockers(self, fid: str) -> list[str]:
        """Removable components a socket coming down the fastener's axis would hit: any box crossed by the axis
        between ``ACCESS_START_M`` and ``ACCESS_LENGTH_M`` above the head top within the tool body's radius
        ``ACCESS_RADIUS_M`` of the axis. Parts that cannot be removed (lower case, stack frames, cells, module covers) and the part the
        fastener holds are not counted. Cached per fastener."""
        cache = self.__dict__.setdefault("_access_cache", {})
        if fid in cache:
            return cache[fid]
        f = self.fasteners[fid]
        if "_access_boxes" not in self.__dict__:
            skip = {"lower_case", "stack_frame", "cell", "module_cover"}
            owners, C, R, H = [], [], [], []
            for c in self.components.values():
                if c.type in skip:
                    continue
                for b in c.boxes:
                    owners.append(c.id)
                    C.append(b.center)
                    R.append(b.R)
                    H.append(0.5 * b.size)
            self.__dict__["_access_boxes"] = (owners, np.array(C), np.array(R), np.array(H))
        owners, C, R, H = self.__dict__["_access_boxes"]
        # the tool's volume, sampled: discs of radius ACCESS_RADIUS_M (centre, rings at r/2 and r) every 3 mm
        a = f.axis / np.linalg.norm(f.axis)
        u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(a, u)
        ang = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
        ring = np.vstack([np.zeros((1, 3))] + [rr * (np.outer(np.cos(ang), u) + np.outer(np.sin(ang), v))
                                               for rr in (0.5 * self.ACCESS_RADIUS_M, self.ACCESS_RADIUS_M)])
        s = np.arange(self.ACCESS_START_M, self.ACCESS_LENGTH_M, 0.003)
        pts = (f.head_pos[None, None, :] + s[:, None, None] * a[None, None, :] + ring[None, :, :]).reshape(-1, 3)
        # only boxes whose bounding sphere comes near the sampled volume
        p0, p1 = f.head_pos + s[0] * a, f.head_pos + s[-1] * a
        t = np.clip((C - p0) @ (p1 - p0) / float((p1 - p0) @ (p1 - p0)), 0.0, 1.0)
        near = np.linalg.norm(C - (p0 + t[:, None] * (p1 - p0)), axis=1) <= np.linalg.norm(H, axis=1) + \
            self.ACCESS_RADIUS_M + 1e-9
        idx = np.flatnonzero(near)
        local = np.einsum("bji,bpj->bpi", R[idx], pts[None, :, :] - C[idx, None, :])  # (b, P, 3) in box axes
        hit = np.all(np.abs(local) <= H[idx, None, :], axis=2).any(axis=1)
        out: list[str] = []
        for k in idx[hit]:
            o = owners[int(k)]
            if o != f.holds and o not in out:
                out.append(o)
        cache[fid] = out
        return out

    def prerequisites(self, item_id: str) -> list[str]:
        """Everything that must be removed before ``item_id``, in a valid removal order (depth-first, blockers
        first). Cycles raise :class:`PackError` (a pack that cannot be taken apart)."""
        self.get(item_id)
        order: list[str] = []
        state: dict[str, int] = {}

        def visit(x: str, path: list[str]) -> None:
            if state.get(x) == 2:
                return
            if state.get(x) == 1:
                raise PackError(f"circular blocking relation: {' → '.join(path + [x])}")
            state[x] = 1
            for b in self.blockers(x):
                visit(b, path + [x])
            state[x] = 2
            order.append(x)

        visit(item_id, [])
        return order[:-1]

    def removal_order(self) -> list[str]:
        """A complete removal order of every removable item (fasteners and components but the lower case and the
        stack frames' fixed parts)."""
        order: list[str] = []
        seen: set[str] = set()
        for item in list(self.fasteners) + [c.id for c in self.components.values() if c.type != "lower_case"]:
            for x in self.prerequisites(item) + [item]:
                if x not in seen:
                    seen.add(x)
                    order.append(x)
        return order

    def total_mass(self) -> float:
        """Mass of every part (kg); cells and module covers count inside their modules."""
        return sum(c.mass_kg for c in self.components.values() if c.type not in ("cell", "module_cover")) + sum(
            f.mass_kg for f in self.fasteners.values())

    @cached_property
    def aabb(self) -> tuple[FloatArray, FloatArray]:
        lo = np.min([c.aabb()[0] for c in self.components.values()], axis=0)
        hi = np.max([c.aabb()[1] for c in self.components.values()], axis=0)
        return lo, hi

    def summary(self) -> dict[str, Any]:
        kinds: dict[str, int] = {}
        for c in self.components.values():
            kinds[c.type] = kinds.get(c.type, 0) + 1
        fk: dict[str, int] = {}
        for f in self.fasteners.values():
            key = f"{f.kind} {f.thread or ''}".strip()
            fk[key] = fk.get(key, 0) + 1
        lo, hi = self.aabb
        return {"name": self.name, "title": self.title, "mass_kg": self.mass_kg, "components": kinds,
                "fasteners": fk, "stacks": {s.id: {"modules": len(s.modules), "orientation": s.orientation,
                                                   "stacking_axis": s.stacking_axis.tolist()}
                                            for s in self.stacks.values()},
                "extent_m": (hi - lo).tolist()}


def _unknown(name: str, valid: list[str], what: str) -> str:
    import difflib

    close = difflib.get_close_matches(name, valid, n=5, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return f"unknown {what} {name!r}{hint} ({len(valid)} valid ids; `visuomotor cell --pack P --list` prints them)"


# ==================================================================================================================
# expansion
# ==================================================================================================================
def _mass(boxes: list[Box], material: str, given: float | None) -> float:
    return float(given) if given is not None else DENSITY[material] * sum(b.volume for b in boxes)


def _default_grasp(kind: str, boxes: list[Box], mass: float) -> str:
    b = boxes[0]
    dims = np.sort(b.size)
    if kind in ("lower_case", "stack_frame", "cell", "module_cover"):
        return "none"
    if dims[1] >= 0.08 and dims[2] >= 0.08:  # a flat face large enough for cups
        return "suction"
    if dims[0] <= 0.07 and mass <= 2.0:
        return "gripper"
    return "none"


class _Expander:
    def __init__(self, spec: PackSpec) -> None:
        self.spec = spec
        self.components: dict[str, Component] = {}
        self.fasteners: dict[str, Fastener] = {}
        self.stacks: dict[str, Stack] = {}

    # ---- helpers
    def add_component(self, c: Component) -> None:
        if c.id in self.components or c.id in self.fasteners:
            raise PackError(f"duplicate id {c.id!r}")
        self.components[c.id] = c

    def add_fasteners(self, holds: str, group: FastenerDefaults, points: list[FloatArray], axis: FloatArray,
                      prefix: str = "b", start: int = 1) -> list[str]:
        ids = []
        for k, p in enumerate(points):
            fid = f"{holds}.{prefix}{start + k:02d}"
            if fid in self.fasteners or fid in self.components:
                raise PackError(f"duplicate fastener id {fid!r}")
            t = thread(group.thread) if group.thread else None
            engaged = group.engaged_length_m or (1.5 * t["diameter"] if t else 0.0)
            torque = group.tightening_torque_nm or (t["tightening_torque"] if t else 0.0)
            length = group.length_m or (engaged + 0.006 if t else 0.01)
            if group.mass_kg is not None:
                mass = group.mass_kg
            elif t:  # shank + hexagon head, steel
                d, af = t["diameter"], t["across_flats"]
                head = (3 * math.sqrt(3) / 2) * (af / math.sqrt(3)) ** 2 * t["head_height"]
                mass = DENSITY["steel"] * (math.pi * d**2 / 4 * length + head)
            else:
                mass = 0.005
            self.fasteners[fid] = Fastener(
                id=fid, kind=group.kind, thread=group.thread, holds=holds, seat_pos=np.asarray(p, dtype=float),
                axis=np.asarray(axis, dtype=float), engaged_length_m=float(engaged),
                tightening_torque_nm=float(torque), breakaway_torque_nm=float(torque * group.breakaway_factor),
                running_torque_nm=float(torque * group.running_fraction), length_m=float(length),
                mass_kg=float(mass), bin=group.bin)
            ids.append(fid)
        return ids

    # ---- explicit components
    def explicit(self, cs: ComponentSpec) -> None:
        boxes = [Box(np.array(b.pos_m), rotation_from_rpy_deg(b.rpy_deg), np.array(b.size_m)) for b in cs.boxes]
        mass = _mass(boxes, cs.material, cs.mass_kg)
        comp = Component(id=cs.id, type=cs.type, name=cs.name or cs.id.replace("_", " "), boxes=boxes, mass_kg=mass,
                         material=cs.material, parent=cs.parent, blocked_by=list(cs.blocked_by),
                         adhesion_n=cs.adhesion_n, grasp=cs.grasp or _default_grasp(cs.type, boxes, mass),
                         bin=cs.bin)
        self.add_component(comp)
        n = 1
        for g in cs.fasteners:
            pts = [np.asarray(p, dtype=float) for p in g.points()]
            prefix = {"nut": "n", "screw": "s", "clip": "k", "connector": "c"}.get(g.kind, "b")
            comp.fasteners += self.add_fasteners(cs.id, g, pts, np.asarray(_axis(g.axis, "axis")), prefix, n)
            n += len(pts)

    # ---- stacks
    def stack(self, s: StackSpec) -> None:
        mt = self.spec.module_types[s.module_type]
        ct = self.spec.cell_types[mt.cell_type]
        ax = {k: np.array(_axis(v, f"module_axes.{k}")) for k, v in s.module_axes.items()}
        R = np.column_stack([ax["length"], ax["width"], ax["thickness"]])  # module axes in the pack frame
        stack_dir = np.array(_axis(s.stacking_axis, "stacking_axis"))
        L, W, T = mt.size_m
        pitch = T + s.gap_m
        center = np.array(s.center_m)
        n = s.count
        vertical = abs(ax["thickness"][2]) > 0.9
        orientation = "flat" if vertical else ("on_edge" if abs(ax["width"][2]) > 0.9 else "upright")
        ext = np.abs(R) @ np.array([L, W, n * pitch - s.gap_m])  # block extents in the pack frame
        # end frame (fixed, at the start) and removable end plate (at the far end)
        ep = s.end_plate
        plate_size_local = np.array([L + 2 * ep.margin_m, W + 2 * ep.margin_m, ep.thickness_m])
        half_block = 0.5 * (n * pitch - s.gap_m)
        frame_center = center - (half_block + 0.5 * ep.thickness_m) * stack_dir
        plate_center = center + (half_block + 0.5 * ep.thickness_m) * stack_dir
        frame_id, plate_id = f"{s.id}.frame", f"{s.id}.end_plate"
        frame_boxes = [Box(frame_center, R, plate_size_local)]
        frame = Component(id=frame_id, type="stack_frame", name=f"{s.id} stack frame and fixed end plate",
                          boxes=frame_boxes, mass_kg=_mass(frame_boxes, ep.material, ep.mass_kg) * 1.5,
                          material=ep.material, parent=s.parent, grasp="none", stack=s.id,
                          blocked_by=list(s.frame_blocked_by))
        self.add_component(frame)
        plate_boxes = [Box(plate_center, R, plate_size_local)]
        plate = Component(id=plate_id, type="end_plate", name=f"{s.id} end plate", boxes=plate_boxes,
                          mass_kg=_mass(plate_boxes, ep.material, ep.mass_kg), material=ep.material,
                          parent=frame_id, stack=s.id, removal_axis=stack_dir.copy())
        plate.grasp = _default_grasp("end_plate", plate_boxes, plate.mass_kg)
        self.add_component(plate)
        # end-plate bolts at the plate corners, on its outer face, axis outwards along the stack
        i_l, i_w = ax["length"], ax["width"]
        off_l, off_w = 0.5 * plate_size_local[0] - ep.bolt_inset_m, 0.5 * plate_size_local[1] - ep.bolt_inset_m
        outer = plate_center + 0.5 * ep.thickness_m * stack_dir
        pts = [outer + a * off_l * i_l + b * off_w * i_w for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        plate.fasteners = self.add_fasteners(plate_id, ep.bolts, pts, stack_dir)
        # terminal face of the modules and the direction along it between the two terminals
        face_axis = {"+width": ax["width"], "-width": -ax["width"], "+length": ax["length"],
                     "-length": -ax["length"]}[mt.terminal_face]
        face_half = 0.5 * (W if "width" in mt.terminal_face else L)
        along = ax["length"] if "width" in mt.terminal_face else ax["width"]
        post = mt.terminal_height_m
        Rpost = np.column_stack([stack_dir, np.cross(face_axis, stack_dir), face_axis])
        # modules (with their two terminal posts), their covers and cells
        cell_R = R
        module_ids = []
        for k in range(n):
            mid = f"{s.id}.m{k + 1:02d}"
            mc = center + (-half_block + 0.5 * T + k * pitch) * stack_dir
            mboxes = [Box(mc, R, np.array([L, W, T]))]
            if post > 0:
                for sgn in (1.0, -1.0):
                    pc = mc + (face_half + 0.5 * post) * face_axis + sgn * 0.5 * mt.terminal_spacing_m * along
                    mboxes.append(Box(pc, Rpost, np.array([min(mt.terminal_size_m, T - 0.002), mt.terminal_size_m,
                                                           post])))
            blocked = [plate_id]
            if vertical and stack_dir[2] > 0 and k < n - 1:
                blocked.append(f"{s.id}.m{k + 2:02d}")  # the module above
            module = Component(id=mid, type="module", name=f"{s.id} module {k + 1}", boxes=mboxes,
                               mass_kg=mt.mass_kg, material="aluminium", parent=frame_id, blocked_by=blocked,
                               grasp="suction", bin="recycle", stack=s.id, index=k, module_type=s.module_type,
                               removal_axis=np.array([0.0, 0.0, 1.0]))
            self.add_component(module)
            module_ids.append(mid)
            # the module's cover: the face whose normal is the most upward of ±thickness
            up = ax["thickness"] if ax["thickness"][2] >= 0 else -ax["thickness"]
            cov_c = mc + (0.5 * T - 0.5 * mt.cover_thickness_m) * up
            cover = Component(id=f"{mid}.cover", type="module_cover", name=f"{mid} cover",
                              boxes=[Box(cov_c, R, np.array([L - 0.004, W - 0.004, mt.cover_thickness_m]))],
                              mass_kg=mt.cover_mass_kg, material="aluminium", parent=mid, grasp="suction",
                              stack=s.id, index=k)
            self.add_component(cover)
            nc = mt.series * mt.parallel
            inner = T - 2 * mt.cover_thickness_m
            for c in range(nc):
                cc = mc + (-0.5 * inner + (c + 0.5) * inner / nc) * ax["thickness"]
                size = np.minimum(np.array(ct.size_m), np.array([L - 0.006, W - 0.006, inner / nc * 0.95]))
                self.add_component(Component(
                    id=f"{mid}.c{c + 1}", type="cell", name=f"{mid} cell {c + 1}", boxes=[Box(cc, cell_R, size)],
                    mass_kg=ct.mass_kg, material="cell", parent=mid, blocked_by=[f"{mid}.cover"], grasp="suction",
                    stack=s.id, index=c))
        # bus bars on the terminal posts between neighbours, two terminal bolts each
        bb_ids: list[str] = []
        if s.bus_bars is not None and n > 1:
            bb = s.bus_bars
            for k in range(n - 1):
                side = 0.5 * mt.terminal_spacing_m * (1 if k % 2 == 0 else -1)
                p_a = (center + (-half_block + 0.5 * T + k * pitch) * stack_dir + (face_half + post) * face_axis
                       + side * along)
                p_b = p_a + pitch * stack_dir
                mid_p = 0.5 * (p_a + p_b) + 0.5 * bb.size_m[2] * face_axis
                Rb = np.column_stack([stack_dir, np.cross(face_axis, stack_dir), face_axis])
                bb_boxes = [Box(mid_p, Rb, np.array([pitch + bb.size_m[0] - 0.036, bb.size_m[1], bb.size_m[2]]))]
                bid = f"{s.id}.bb{k + 1:02d}"
                bar = Component(id=bid, type="bus_bar", name=f"{s.id} bus bar {k + 1}", boxes=bb_boxes,
                                mass_kg=_mass(bb_boxes, "copper", bb.mass_kg), material="copper", parent=frame_id,
                                grasp="gripper", bin="recycle", stack=s.id, index=k,
                                removal_axis=face_axis.copy())
                self.add_component(bar)
                top = [p + bb.size_m[2] * face_axis for p in (p_a, p_b)]
                bar.fasteners = self.add_fasteners(bid, bb.bolts, top, face_axis)
                bb_ids.append(bid)
                for m in (module_ids[k], module_ids[k + 1]):
                    self.components[m].blocked_by.append(bid)
        # bus-bar cover over the terminal face, terminal covers at the two stack terminals
        if s.bus_bar_cover is not None:
            cv = s.bus_bar_cover
            # the cover rests on the terminal bolts' heads (posts, bus bar 3 mm, M6 head 4 mm, 0.5 mm clearance)
            c_center = center + (face_half + post + 0.0075 + 0.5 * cv.thickness_m) * face_axis
            Rc = np.column_stack([stack_dir, np.cross(face_axis, stack_dir), face_axis])
            span = float(np.abs(stack_dir) @ ext)
            width = float(np.abs(along) @ np.abs(R) @ np.array([L, W, T]))
            cboxes = [Box(c_center, Rc, np.array([span, width * 0.9, cv.thickness_m]))]
            cid = f"{s.id}.bus_bar_cover"
            cover = Component(id=cid, type="bus_bar_cover", name=f"{s.id} bus-bar cover", boxes=cboxes,
                              mass_kg=_mass(cboxes, cv.material, cv.mass_kg), material=cv.material, parent=frame_id,
                              adhesion_n=cv.adhesion_n, stack=s.id, removal_axis=face_axis.copy(), bin=cv.bin)
            cover.grasp = _default_grasp("bus_bar_cover", cboxes, cover.mass_kg)
            self.add_component(cover)
            corners = [c_center + a * 0.45 * span * stack_dir + b * 0.4 * width * along
                       for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            cover.fasteners = self.add_fasteners(cid, FastenerDefaults(kind=cv.fastener, thread=None), corners,
                                                 face_axis, "k")
            for b in bb_ids:
                self.components[b].blocked_by.append(cid)
            if s.terminal_covers:
                for end, k in (("neg", 0), ("pos", n - 1)):
                    # a module's free terminal is on the side its bus bar does not use
                    j = 0 if k == 0 else n - 2
                    side = -(1 if j % 2 == 0 else -1) * 0.5 * mt.terminal_spacing_m
                    p = center + (-half_block + 0.5 * T + k * pitch) * stack_dir + (face_half + post) * face_axis
                    p = p + side * along
                    tb = [Box(p + 0.0035 * face_axis, Rc, np.array([0.03, 0.03, 0.006]))]  # a cap on the post
                    tid = f"{s.id}.terminal_cover_{end}"
                    tc = Component(id=tid, type="terminal_cover", name=f"{s.id} {end} terminal cover", boxes=tb,
                                   mass_kg=0.02, material="plastic", parent=module_ids[k], blocked_by=[cid],
                                   grasp="gripper", stack=s.id, removal_axis=face_axis.copy(), bin="waste")
                    self.add_component(tc)
                    self.components[module_ids[k]].blocked_by.append(tid)
        # stack mounting nuts on brackets at the footprint corners (the frame's base)
        if s.mounting is not None:
            lo = center - 0.5 * ext
            hi = center + 0.5 * ext
            mnt = s.mounting
            b = mnt.bracket_m
            z = min(lo[2], frame_boxes[0].aabb()[0][2], plate_boxes[0].aabb()[0][2])  # the stack's foot
            if mnt.count == 4:
                xy = [(lo[0] - b, lo[1] - b), (hi[0] + b, lo[1] - b), (hi[0] + b, hi[1] + b), (lo[0] - b, hi[1] + b)]
            else:
                xy = [(lo[0] - b, center[1]), (hi[0] + b, center[1])]
            bracket_top = z + 0.004
            pts = [np.array([x, y, bracket_top]) for x, y in xy]
            frame.fasteners = self.add_fasteners(frame_id, mnt, pts, np.array([0.0, 0.0, 1.0]), "n")
            frame.boxes += [Box(np.array([x, y, z + 0.002]), np.eye(3), np.array([0.04, 0.04, 0.004])) for x, y in xy]
        for m in module_ids:
            self.components[m].blocked_by = list(dict.fromkeys(self.components[m].blocked_by))
        self.stacks[s.id] = Stack(id=s.id, modules=module_ids, stacking_axis=stack_dir, module_axes=ax,
                                  orientation=orientation, end_plate=plate_id, frame=frame_id)

    # ---- pack-level relations
    def covers_inside(self, spec: PackSpec) -> None:
        for cs in spec.components:
            if cs.covers != "inside":
                continue
            lo, hi = self.components[cs.id].aabb()
            for c in self.components.values():
                if c.id == cs.id or c.type == "lower_case":
                    continue
                p = c.center
                if np.all(p[:2] >= lo[:2]) and np.all(p[:2] <= hi[:2]) and p[2] < hi[2] and cs.id not in c.blocked_by:
                    if c.parent != cs.id and not _is_blocked_by(self.components, cs.id, c.id):
                        c.blocked_by.append(cs.id)

    def check(self) -> None:
        ids = set(self.components) | set(self.fasteners)
        for c in self.components.values():
            if c.parent is not None and c.parent not in self.components:
                raise PackError(f"components.{c.id}.parent: unknown component {c.parent!r}")
            for b in c.blocked_by:
                if b not in ids:
                    raise PackError(f"components.{c.id}.blocked_by: unknown item {b!r}")
        for f in self.fasteners.values():
            if f.holds not in self.components:
                raise PackError(f"fastener {f.id}: holds unknown component {f.holds!r}")


def _is_blocked_by(components: dict[str, Component], a: str, b: str) -> bool:
    """Whether ``a`` is (transitively) blocked by ``b`` — adding ``b ← a`` would then close a cycle."""
    stack, seen = [a], set()
    while stack:
        x = stack.pop()
        if x == b:
            return True
        if x in seen or x not in components:
            continue
        seen.add(x)
        stack += components[x].blocked_by
    return False


def expand(spec: PackSpec) -> PackModel:
    """Expand a validated :class:`PackSpec` into a :class:`PackModel` (raises :class:`PackError`)."""
    ex = _Expander(spec)
    for cs in spec.components:
        ex.explicit(cs)
    for s in spec.stacks:
        if s.parent not in ex.components:
            raise PackError(f"stacks.{s.id}.parent: unknown component {s.parent!r}")
        ex.stack(s)
    ex.covers_inside(spec)
    ex.check()
    for cs in spec.components:
        if cs.type == "lower_case" and cs.mass_kg is None:  # the lower case takes the mass the other parts leave
            lower = ex.components[cs.id]
            rest = sum(c.mass_kg for c in ex.components.values() if c.type not in ("cell", "module_cover")
                       and c.id != cs.id) + sum(f.mass_kg for f in ex.fasteners.values())
            if rest >= spec.mass_kg:
                raise PackError(f"mass_kg: the listed parts weigh {rest:.1f} kg, not less than the pack's "
                                f"{spec.mass_kg:.1f} kg (nothing left for the lower case)")
            lower.mass_kg = spec.mass_kg - rest
    module_types = {}
    for name, mt in spec.module_types.items():
        ct = spec.cell_types[mt.cell_type]
        module_types[name] = ModuleType(
            name=name, size_m=np.array(mt.size_m), mass_kg=mt.mass_kg, cell_type=mt.cell_type, series=mt.series,
            parallel=mt.parallel, nominal_voltage_v=mt.nominal_voltage_v,
            capacity_ah=mt.capacity_ah or ct.capacity_ah * mt.parallel,
            internal_resistance_ohm=mt.internal_resistance_ohm)
    model = PackModel(name=spec.name, title=spec.title, frame=spec.frame, mass_kg=spec.mass_kg,
                      components=ex.components, fasteners=ex.fasteners, stacks=ex.stacks, module_types=module_types,
                      cell_types=dict(spec.cell_types), parameters=dict(spec.parameters),
                      electrical=spec.electrical.model_dump(), spec=spec,
                      published_envelope_m=spec.published_envelope_m,
                      benchmark_targets={k: list(v) for k, v in spec.benchmark_targets.items()})
    _check_physics(model)
    _check_targets(model)
    return model


def _check_targets(pack: PackModel) -> None:
    """Every benchmark target resolves to an item of the kind its skill acts on."""
    for skill, ids in pack.benchmark_targets.items():
        allowed = BENCHMARK_TARGET_TYPES[skill]
        for i, tid in enumerate(ids):
            where = f"benchmark_targets.{skill}[{i}]"
            if skill == "unbolt":
                f = pack.fasteners.get(tid)
                if f is None:
                    raise PackError(f"{where}: {_unknown(tid, list(pack.fasteners), 'fastener')}")
                if f.kind not in allowed:
                    raise PackError(f"{where}: {tid!r} is a {f.kind}, unbolt needs a threaded fastener "
                                    f"({', '.join(allowed)})")
                continue
            c = pack.components.get(tid)
            if c is None:
                raise PackError(f"{where}: {_unknown(tid, list(pack.components), 'component')}")
            if c.type not in allowed:
                raise PackError(f"{where}: {tid!r} is a {c.type}, {skill} needs one of {', '.join(allowed)}")


def _obb_overlap(a: Box, b: Box, tol: float) -> bool:
    """Whether two boxes interpenetrate by more than ``tol`` (m) — separating-axis test on the 15 axes."""
    return bool(_sat(np.ascontiguousarray(a.R), np.ascontiguousarray(b.R), 0.5 * a.size, 0.5 * b.size,
                     b.center - a.center, float(tol)))


@jit
def _sat(Ra: FloatArray, Rb: FloatArray, ha: FloatArray, hb: FloatArray, d: FloatArray, tol: float) -> bool:
    for k in range(15):
        if k < 3:
            u = Ra[:, k].copy()
        elif k < 6:
            u = Rb[:, k - 3].copy()
        else:
            i, j = (k - 6) // 3, (k - 6) % 3
            u = np.cross(Ra[:, i].copy(), Rb[:, j].copy())
        n = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
        if n < 1e-9:
            continue
        u = u / n
        ra = np.sum(ha * np.abs(Ra.T @ u))
        rb = np.sum(hb * np.abs(Rb.T @ u))
        if abs(d @ u) > ra + rb - tol:
            return False
    return True


def overlapping_parts(pack: PackModel, tol: float = 5e-4) -> list[tuple[str, str]]:
    """Pairs of components whose boxes interpenetrate by more than ``tol`` although neither contains the other
    (a part's parent chain, e.g. cells and cover inside their module, is allowed to overlap it)."""

    def ancestors(cid: str) -> set[str]:
        out, c = set(), pack.components[cid].parent
        while c is not None and c in pack.components and c not in out:
            out.add(c)
            c = pack.components[c].parent
        return out

    comps = [c for c in pack.components.values() if c.type not in ("lower_case",)]
    lo = np.array([c.aabb()[0] for c in comps])
    hi = np.array([c.aabb()[1] for c in comps])
    anc = {c.id: ancestors(c.id) for c in comps}
    bad = []
    for i, a in enumerate(comps):
        cand = np.flatnonzero(np.all(lo[i + 1:] < hi[i] - tol, axis=1) & np.all(hi[i + 1:] > lo[i] + tol, axis=1))
        for j in cand + i + 1:
            b = comps[j]
            if b.id in anc[a.id] or a.id in anc[b.id]:
                continue
            if any(_obb_overlap(x, y, tol) for x in a.boxes for y in b.boxes):
                bad.append((a.id, b.id))
    return bad


def _check_physics(pack: PackModel) -> None:
    """Mass and geometry invariants of an expanded pack."""
    for m in pack.modules():
        parts = [pack.components[c] for c in pack.children(m.id)]
        inside = sum(p.mass_kg for p in parts)
        if inside > m.mass_kg + 1e-9:
            raise PackError(f"module {m.id}: its cells and cover ({inside:.3f} kg) outweigh the module "
                            f"({m.mass_kg:.3f} kg); check module_types and cell_types masses")
    listed = sum(c.mass_kg for c in pack.components.values() if c.type not in ("cell", "lower_case", "module_cover"))
    listed += sum(f.mass_kg for f in pack.fasteners.values())
    lower = [c for c in pack.components.values() if c.type == "lower_case"]
    lower_mass = sum(c.mass_kg for c in lower)
    if listed + lower_mass > pack.mass_kg * 1.0001:
        raise PackError(f"mass_kg: the listed parts weigh {listed + lower_mass:.1f} kg, more than the pack's "
                        f"{pack.mass_kg:.1f} kg")
    clash = overlapping_parts(pack)
    if clash:
        listed_pairs = ", ".join(f"{a} ↔ {b}" for a, b in clash[:6])
        raise PackError(f"components overlap (boxes interpenetrate by more than 0.5 mm): {listed_pairs}"
                        + (f" and {len(clash) - 6} more" if len(clash) > 6 else ""))
    lo, hi = lower[0].aabb()
    hi = hi.copy()
    hi[2] = np.inf  # parts stand on the floor; the height is bounded by the upper case, not the floor
    for c in pack.components.values():
        clo, chi = c.aabb()
        if np.any(clo < lo - 0.05) or np.any(chi > hi + 0.05):
            raise PackError(f"component {c.id} ({clo.round(3).tolist()} … {chi.round(3).tolist()} m) lies outside "
                            f"the lower case footprint ({lo.round(3).tolist()} … {hi[:2].round(3).tolist()} m)")


# ==================================================================================================================
# loading
# ==================================================================================================================
def _errors(exc: ValidationError) -> str:
    msgs = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        msgs.append(f"{loc or '(pack)'}: {err['msg']}")
    return "; ".join(msgs)


def pack_from_dict(data: dict[str, Any], overrides: dict[str, Any] | None = None) -> PackModel:
    """Validate and expand a pack description (a mapping as read from YAML/JSON).

    ``overrides`` replaces values by dotted path before validation, e.g. ``{"module_types.aesc_gen1.mass_kg":
    3.7}`` — how a user varies an uncertain parameter without editing the file.
    """
    if not isinstance(data, dict):
        raise PackError(f"a pack file must be a mapping of keys to values, got {type(data).__name__}")
    data = copy.deepcopy(data)
    overrides = dict(overrides or {})
    params = dict(data.get("parameters") or {})
    for k in [k for k in overrides if k.startswith("parameters.")]:
        name = k.split(".", 1)[1]
        if name not in params:
            raise PackError(f"override {k!r}: the pack has no parameter {name!r}; parameters: {', '.join(params)}")
        params[name] = overrides.pop(k)
    data["parameters"] = params
    data = _substitute(data, params)
    for path, value in overrides.items():
        _set_path(data, path, value)
    try:
        spec = PackSpec.model_validate(data)
    except ValidationError as exc:
        raise PackError("invalid pack: " + _errors(exc)) from None
    try:
        return expand(spec)
    except ValueError as exc:
        if isinstance(exc, PackError):
            raise
        raise PackError(f"invalid pack: {exc}") from None


def _substitute(node: Any, params: dict[str, Any]) -> Any:
    """Replace every string ``"${name}"`` by ``parameters[name]`` (a number), recursively."""
    if isinstance(node, dict):
        return {k: _substitute(v, params) for k, v in node.items()}
    if isinstance(node, list):
        return [_substitute(v, params) for v in node]
    if isinstance(node, str) and node.startswith("${") and node.endswith("}"):
        name = node[2:-1]
        if name not in params:
            raise PackError(f"unknown parameter {name!r} in {node!r}; parameters: {', '.join(params) or 'none'}")
        return params[name]
    return node


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    node: Any = data
    for k in keys[:-1]:
        if isinstance(node, list):
            node = node[int(k)]
        elif isinstance(node, dict) and k in node:
            node = node[k]
        else:
            raise PackError(f"override {path!r}: no key {k!r}")
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value


def available_packs() -> list[str]:
    """Names of the packs shipped with visuomotor."""
    return sorted(p.stem for p in PACK_DIR.glob("*.yaml"))


def load_pack(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> PackModel:
    """A shipped pack by name (``"leaf2011"``, ``"generic_prismatic"``) or a pack file path (YAML/JSON).

    Expanded packs are cached per (file, modification time, overrides): a benchmark's hundreds of trials share
    one. Treat the returned model as read-only."""
    p = Path(name_or_path)
    if not p.suffix and str(name_or_path) in available_packs():
        p = PACK_DIR / f"{name_or_path}.yaml"
    if p.is_file():
        key = (str(p.resolve()), p.stat().st_mtime_ns, json.dumps(overrides or {}, sort_keys=True, default=str))
        if key not in _CACHE:
            _CACHE[key] = _load_pack(name_or_path, overrides)
        return _CACHE[key]
    return _load_pack(name_or_path, overrides)


_CACHE: dict[tuple[str, int, str], PackModel] = {}


def _load_pack(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> PackModel:
    p = Path(name_or_path)
    if not p.suffix:
        if str(name_or_path) not in available_packs():
            raise PackError(f"unknown pack {str(name_or_path)!r}; shipped packs: {', '.join(available_packs())} "
                            "(or give a path to a .yaml/.json pack file)")
        p = PACK_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        raise PackError(f"pack file not found: {p}")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise PackError(f"cannot parse pack file {p}: {exc}") from None
    return pack_from_dict(data, overrides)
