r"""Cell set-ups as data: where the pack, the arms with their tools and cameras, the bins, the test bed, the
fixtures and the operator's overview cameras are (thesis §5.4).

A set-up file (``setups/*.yaml``) gives poses in the **cell frame** ``w`` (origin on the floor, z up) as
``pos_m`` + ``rpy_deg``. Each arm names a robot model (``panda``, ``iiwa``, ``ur10e``), a tool from
:data:`~visuomotor.disassembly.tools.TOOLS` (or an inline tool spec), an optional eye-in-hand camera (its pose in
the tool-centre-point frame) and a home configuration. Shipped: ``setup1`` (iiwa + Schunk gripper, UR10e + VG10
suction, UR10e + impact wrench around the pack) and ``setup3`` (two Pandas with impact wrench and EPick, iiwa with
the cutter).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from visuomotor.disassembly.electrical import BINS, SortingPolicy, TestBed
from visuomotor.disassembly.pack import PackError, rotation_from_rpy_deg
from visuomotor.disassembly.tools import (
    TOOLS,
    CameraSpec,
    CutterSpec,
    NutrunnerSpec,
    ParallelGripperSpec,
    SuctionSpec,
    ToolSpec,
)

FloatArray = NDArray[np.float64]
SETUP_DIR = Path(__file__).parent / "setups"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PoseSpec(_Strict):
    pos_m: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)
    rpy_deg: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], min_length=3, max_length=3)

    @field_validator("pos_m", "rpy_deg")
    @classmethod
    def _finite(cls, v: list[float]) -> list[float]:
        if not all(np.isfinite(v)) or max(abs(x) for x in v) > 1e3:
            raise ValueError(f"must be 3 finite numbers within ±1000, got {v}")
        return [float(x) for x in v]

    def matrix(self) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = rotation_from_rpy_deg(self.rpy_deg)
        T[:3, 3] = self.pos_m
        return T


def look_at(pos: FloatArray, target: FloatArray, up: FloatArray) -> FloatArray:
    """Pose (4×4) of a camera at ``pos`` whose optical axis z points at ``target`` and whose image y axis
    points away from ``up`` (so ``up`` is up in the image)."""
    pos, target, up = (np.asarray(v, dtype=float) for v in (pos, target, up))
    z = target - pos
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("a camera cannot look at its own position")
    z /= np.linalg.norm(z)
    y = -up + (up @ z) * z
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("the camera's up direction must not be parallel to its optical axis")
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    T[:3, 3] = pos
    return T


class EyeInHandSpec(CameraSpec):
    """A camera on the tool, at ``pos_m`` in the TCP frame, looking at ``look_at_m`` (TCP frame), with ``up_m``
    up in the image."""

    pos_m: list[float] = Field(min_length=3, max_length=3)
    look_at_m: list[float] = Field(min_length=3, max_length=3)
    up_m: list[float] = Field(default_factory=lambda: [1.0, 0.0, 0.0], min_length=3, max_length=3)

    def tMc(self) -> FloatArray:
        """Pose of the camera's optical frame in the TCP frame."""
        return look_at(np.array(self.pos_m), np.array(self.look_at_m), np.array(self.up_m))


class ArmSpec(_Strict):
    id: str
    robot: Literal["panda", "iiwa", "ur10e"]
    base: PoseSpec
    tool: str | ParallelGripperSpec | SuctionSpec | NutrunnerSpec | CutterSpec
    camera: EyeInHandSpec | None = None
    q_home: list[float] | None = None  # where the arm parks (rad; default: the robot model's home)
    # the posture it works in over the pack (rad; default q_home): the null-space reference of its Cartesian
    # impedance, and where a teleoperation session hands the arm to the operator. An arm parked away from the pack
    # needs one: a null space pulling towards the park pose twists the arm while it works at the pack.
    q_work: list[float] | None = None

    @model_validator(mode="after")
    def _postures(self) -> "ArmSpec":
        n = {"panda": 7, "iiwa": 7, "ur10e": 6}[self.robot]
        for name in ("q_home", "q_work"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"arm {self.id}: {name} needs {n} joint angles for a {self.robot}, got {len(v)}")
        return self

    @field_validator("tool")
    @classmethod
    def _tool(cls, v: Any) -> Any:
        if isinstance(v, str) and v not in TOOLS:
            raise ValueError(f"unknown tool {v!r}; known tools: {', '.join(TOOLS)} (or an inline tool spec)")
        return v

    def tool_spec(self) -> ToolSpec:
        return TOOLS[self.tool] if isinstance(self.tool, str) else self.tool


class BinSpec(_Strict):
    """An open box on the floor for one ``category`` of parts: inner size ``size_m`` (x, y, height), walls
    ``wall_m`` thick. A set-up may have several bins of a category (one within reach of each arm)."""

    id: str
    category: Literal["reuse", "second_life", "recycle", "waste"]
    pose: PoseSpec
    size_m: list[float] = Field(default_factory=lambda: [0.35, 0.35, 0.25], min_length=3, max_length=3)
    wall_m: float = Field(0.01, gt=0, le=0.1)


class FixtureSpec(_Strict):
    """A flat support (table top) whose top-face centre is at ``pose``; parts relocated there lie on it."""

    pose: PoseSpec
    size_m: list[float] = Field(default_factory=lambda: [0.4, 0.3, 0.02], min_length=3, max_length=3)
    height_m: float = Field(0.0, ge=0, le=2)  # a pedestal from the floor up to the support


class OverviewCameraSpec(CameraSpec):
    """A fixed camera of the operator's views (thesis §5.5), at ``pos_m`` looking at ``look_at_m`` (cell frame)."""

    id: str
    pos_m: list[float] = Field(min_length=3, max_length=3)
    look_at_m: list[float] = Field(min_length=3, max_length=3)

    def wMc(self) -> FloatArray:
        return look_at(np.array(self.pos_m), np.array(self.look_at_m), np.array([0.0, 0.0, 1.0]))


class SetupSpec(_Strict):
    name: str
    title: str = ""
    description: str = ""
    pack_pose: PoseSpec
    platform_size_m: list[float] = Field(default_factory=lambda: [1.7, 1.3, 0.2], min_length=3, max_length=3)
    safe_height_m: float = Field(0.9, gt=0, le=5)  # parts are carried at least this high between places
    arms: list[ArmSpec] = Field(min_length=1)
    bins: list[BinSpec] = Field(min_length=1)
    test_bed: FixtureSpec | None = None
    fixtures: dict[str, FixtureSpec] = Field(default_factory=dict)
    cameras: list[OverviewCameraSpec] = Field(default_factory=list)
    test: TestBed = Field(default_factory=TestBed)
    sorting: SortingPolicy = Field(default_factory=SortingPolicy)

    @model_validator(mode="after")
    def _unique(self) -> "SetupSpec":
        ids = [a.id for a in self.arms]
        if len(set(ids)) != len(ids):
            raise ValueError(f"arm ids must be unique, got {ids}")
        bins = [b.id for b in self.bins]
        if len(set(bins)) != len(bins):
            raise ValueError(f"bin ids must be unique, got {bins}")
        return self

    # ------------------------------------------------------------------------------------------ queries
    def wMp(self) -> FloatArray:
        """Pose of the pack frame in the cell."""
        return self.pack_pose.matrix()

    def arm(self, arm_id: str) -> ArmSpec:
        for a in self.arms:
            if a.id == arm_id:
                return a
        raise KeyError(f"setup {self.name} has no arm {arm_id!r}; arms: {', '.join(a.id for a in self.arms)}")

    def arms_with(self, kind: str) -> list[ArmSpec]:
        return [a for a in self.arms if a.tool_spec().kind == kind]

    def bin(self, bin_id: str) -> BinSpec:
        for b in self.bins:
            if b.id == bin_id:
                return b
        raise KeyError(f"setup {self.name} has no bin {bin_id!r}; bins: {', '.join(b.id for b in self.bins)}")

    def bins_of(self, category: str) -> list[BinSpec]:
        """The bins of a category (``reuse``, ``second_life``, ``recycle``, ``waste``)."""
        return [b for b in self.bins if b.category == category]


def available_setups() -> list[str]:
    return sorted(p.stem for p in SETUP_DIR.glob("*.yaml"))


def load_setup(name_or_path: str | Path) -> SetupSpec:
    """A shipped set-up by name (``setup1``, ``setup3``) or a set-up file path."""
    p = Path(name_or_path)
    if not p.suffix:
        if str(name_or_path) not in available_setups():
            raise PackError(f"unknown setup {str(name_or_path)!r}; shipped setups: {', '.join(available_setups())}")
        p = SETUP_DIR / f"{name_or_path}.yaml"
    if not p.is_file():
        raise PackError(f"setup file not found: {p}")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
        return SetupSpec.model_validate(data)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise PackError(f"cannot parse setup file {p}: {exc}") from None
    except ValidationError as exc:
        msgs = [f"{'.'.join(str(x) for x in e['loc'])}: {e['msg']}" for e in exc.errors()]
        raise PackError(f"invalid setup {p.name}: " + "; ".join(msgs)) from None


__all__ = ["BINS", "ArmSpec", "BinSpec", "FixtureSpec", "SetupSpec", "available_setups", "load_setup"]
