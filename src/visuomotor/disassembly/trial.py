r"""One reproducible run of a skill in the cell: set up the pack's state, inject the faults, run, judge, record.

:func:`run_trial` is what ``visuomotor cell`` and ``visuomotor bench cell`` call:

1. the pack (with parameter overrides) and the set-up; each seed displaces the pack on its platform by a few
   millimetres and a fraction of a degree, as a real pack never lands exactly where it was taught;
2. the initial state: every prerequisite of the target removed (what the planner would have done before), parts
   for module-level skills relocated onto their fixture (a seeded pose on it);
3. the faults drawn from their probabilities and injected **into the world**, never into the skill: a seized
   thread, a camera mounted off its calibrated pose, glue on the part, a leaking cup, a weakening grasp, a wrong
   registration in the overview perception;
4. the skill's :class:`~visuomotor.disassembly.outcome.Outcome`, the referee's
   :class:`~visuomotor.disassembly.referee.Verdict` and, on request, an overview-camera GIF.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.disassembly.cell import Cell
from visuomotor.disassembly.faults import APPLICABLE, FAULTS, ActiveFaults, sample_faults
from visuomotor.disassembly.outcome import Outcome, SkillError
from visuomotor.disassembly.pack import PackModel, load_pack
from visuomotor.disassembly.perception import SimulatedPerception
from visuomotor.disassembly.referee import Verdict, judge
from visuomotor.disassembly.scene import CellState
from visuomotor.disassembly.setups import PoseSpec, SetupSpec, available_setups, load_setup
from visuomotor.disassembly.skills import SKILLS

#: the set-up each skill runs in unless told otherwise
DEFAULT_SETUP = {"unbolt": "setup1", "remove_part": "setup1", "sort": "setup1", "cut": "setup3"}
#: fixture a module-level skill's part starts on
FIXTURE = {"sort": "staging", "cut": "cutting"}


class TrialConfig(BaseModel):
    """One trial (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    pack: str = "leaf2011"
    setup: str | None = None
    skill: str
    target: str | None = None
    faults: dict[str, float] = Field(default_factory=dict)  # fault → probability
    seed: int = Field(0, ge=0, le=2**31 - 1)
    skill_config: dict[str, Any] = Field(default_factory=dict)
    pack_params: dict[str, Any] = Field(default_factory=dict)  # {"parameters.module_mass_kg": 3.7, ...}
    pack_jitter_m: float = Field(0.004, ge=0, le=0.1)
    pack_jitter_deg: float = Field(0.5, ge=0, le=10)
    fixture_jitter_m: float = Field(0.015, ge=0, le=0.2)
    fixture_jitter_deg: float = Field(8.0, ge=0, le=90)
    video: bool = False
    video_camera: str | None = None  # default: the set-up's first overview camera
    video_fps: float = Field(10.0, gt=0, le=60)
    video_size: tuple[int, int] = (480, 360)


@dataclass
class TrialResult:
    config: TrialConfig
    outcome: Outcome
    verdict: Verdict
    faults: ActiveFaults
    frames: list[Any] = field(default_factory=list)
    render_ms: float | None = None
    real_time_factor: float | None = None
    build_s: float = 0.0

    def summary(self) -> dict[str, Any]:
        s = self.outcome.summary()
        s.update({
            "verdict_success": self.verdict.success, "verdict_reason": self.verdict.reason,
            "verdict": self.verdict.details, "faults": self.faults.as_dict(), "seed": self.config.seed,
            "setup": self.config.setup or DEFAULT_SETUP.get(self.config.skill), "pack": self.config.pack, "physics_real_time_factor": self.real_time_factor,
            "render_ms_per_frame": self.render_ms, "build_s": self.build_s,
            "silent_failure": bool(self.outcome.success and not self.verdict.success),
        })
        return s


# ------------------------------------------------------------------------------------------------------------
# targets and initial states
# ------------------------------------------------------------------------------------------------------------
def target_pool(pack: PackModel, skill: str, fault: str | None = None) -> list[str]:
    """The benchmark's targets of a skill, in a fixed order (the first one is the default target): the pack
    description's ``benchmark_targets`` for the skill; with ``fault``, only those the fault can act on
    (:func:`fault_applies`: a leaking cup needs a part taken by suction)."""
    if skill not in SKILLS:
        raise SkillError(f"unknown skill {skill!r}; valid skills: {', '.join(sorted(SKILLS))}")
    pool = list((pack.benchmark_targets or {}).get(skill, []))
    if not pool:
        raise SkillError(f"pack {pack.name} names no benchmark targets for {skill!r} (benchmark_targets.{skill}); "
                         "give --target")
    if fault is not None:
        pool = [t for t in pool if fault_applies(pack, skill, fault, t)]
        if not pool:
            raise SkillError(f"no benchmark target of {skill!r} in pack {pack.name} that {fault!r} acts on")
    return pool


def fault_applies(pack: PackModel, skill: str, fault: str, target: str) -> bool:
    """Whether ``fault`` can act on ``skill`` at ``target``: it must be one the skill can meet
    (:data:`~visuomotor.disassembly.faults.APPLICABLE`), and a fault of one grasp kind needs a target taken that way
    (``suction_leak``: by suction — a module for ``sort``; ``grasp_loss``: by the gripper)."""
    if fault not in APPLICABLE.get(skill, ()):
        return False
    if skill == "remove_part" and target in pack.components:
        grasp = pack.components[target].grasp
        if fault == "suction_leak":
            return grasp == "suction"
        if fault == "grasp_loss":
            return grasp == "gripper"
    return True


def _jittered(T: np.ndarray, rng: np.random.Generator, pos_m: float, yaw_deg: float) -> np.ndarray:
    a = math.radians(float(rng.uniform(-yaw_deg, yaw_deg)))
    c, s = math.cos(a), math.sin(a)
    out = T.copy()
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T[:3, :3]
    out[:2, 3] += rng.uniform(-pos_m, pos_m, 2)
    return out


def _lying_on(pack: PackModel, cid: str, wMfix: np.ndarray, face_up: str | None = None) -> np.ndarray:
    """Pose of a component lying on a fixture's top face, its largest face down (the component frame is the first
    box's, whose smallest dimension becomes vertical); with ``face_up`` (a child component, e.g. the module's
    cover) the side that child is on faces up."""
    c = pack.components[cid]
    b = c.boxes[0]
    k = int(np.argmin(b.size))
    up_o = np.eye(3)[k]
    if face_up is not None:
        child = pack.components[face_up]
        d = (np.linalg.inv(c.pMo()) @ np.append(child.boxes[0].center, 1.0))[:3]
        if d[k] < 0:
            up_o = -up_o
    # the rotation taking the component's axis `up_o` to the world vertical (about the axis ⟂ to both)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(up_o, z)
    if np.linalg.norm(axis) < 1e-9:
        R = np.eye(3) if up_o @ z > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        from visuomotor.spatial import rotation_from_thetau

        R = rotation_from_thetau(axis / np.linalg.norm(axis) * math.acos(float(np.clip(up_o @ z, -1, 1))))
    T = np.eye(4)
    T[:3, :3] = wMfix[:3, :3] @ R
    T[:3, 3] = wMfix[:3, 3] + np.array([0.0, 0.0, 0.5 * b.size[k] + 0.0005])
    return T


def initial_state(pack: PackModel, setup: SetupSpec, skill: str, target: str, rng: np.random.Generator,
                  cfg: TrialConfig) -> tuple[CellState, list[str]]:
    """The pack state a skill starts from, and the items to simulate as dynamic bodies."""
    removed = set(pack.prerequisites(target))
    state = CellState(removed=removed)
    active = [target]
    if skill in FIXTURE:
        part = pack.components[target].parent if skill == "cut" else target
        assert part is not None
        fixture = setup.fixtures.get(FIXTURE[skill])
        if fixture is None:
            raise SkillError(f"set-up {setup.name} has no {FIXTURE[skill]!r} fixture for {skill}")
        state.removed |= set(pack.prerequisites(part))
        wMfix = _jittered(fixture.pose.matrix(), rng, cfg.fixture_jitter_m, cfg.fixture_jitter_deg)
        state.relocated[part] = _lying_on(pack, part, wMfix, face_up=target if part != target else None)
        active = [part]
    return state, active


# ------------------------------------------------------------------------------------------------------------
# faults into the world
# ------------------------------------------------------------------------------------------------------------
def inject(cell: Cell, faults: ActiveFaults, skill: str, target: str) -> None:
    """Apply the drawn faults to the simulated world (not to the skill)."""
    if "seized_bolt" in faults and target in cell.threads:
        th = cell.threads[target]
        tool_max = max((a.tool.spec.max_torque_nm() for a in cell.arms.values() if a.tool_kind == "nutrunner"),
                       default=th.breakaway_torque)
        th.breakaway_torque = faults.get("seized_bolt", "factor") * tool_max
    if "misaligned_bolt" in faults:
        off = faults.get("misaligned_bolt", "offset_m")
        a = faults.get("misaligned_bolt", "direction_rad")
        for arm in cell.arms.values():
            if arm.tool_kind == "nutrunner" and arm.camera is not None:
                cam = cell.model.camera(arm.camera).id
                # the camera sits off its calibrated place sideways (in the flange frame, ⟂ to the tool axis):
                # visual alignment then puts the socket off the fastener's axis by the same amount
                cell.model.cam_pos[cam] += off * np.array([math.cos(a), math.sin(a), 0.0])
    if "stuck_part" in faults and target in cell.held:
        hp = cell.held[target]
        hp.adhesion_n += faults.get("stuck_part", "force_n")
        cell.data.eq_active[hp.eq] = 1
    if "suction_leak" in faults:
        for arm in cell.arms.values():
            if arm.tool_kind == "suction":
                arm.tool.vacuum_fraction = faults.get("suction_leak", "fraction")
                arm.tool.leak_rate = faults.get("suction_leak", "decay_per_s")
    if "grasp_loss" in faults:
        for arm in cell.arms.values():
            if arm.tool_kind == "gripper":
                arm.tool.fault_fraction = faults.get("grasp_loss", "fraction")


# ------------------------------------------------------------------------------------------------------------
# the trial
# ------------------------------------------------------------------------------------------------------------
def resolve(cfg: TrialConfig) -> tuple[PackModel, SetupSpec, str]:
    """Pack, set-up and target of a trial, validated (``SkillError``/``PackError`` list the valid choices)."""
    if cfg.skill not in SKILLS:
        raise SkillError(f"unknown skill {cfg.skill!r}; valid skills: {', '.join(sorted(SKILLS))}")
    for name in cfg.faults:
        if name not in FAULTS:
            raise SkillError(f"unknown fault {name!r}; valid faults: {', '.join(FAULTS)}")
    pack = load_pack(cfg.pack, cfg.pack_params)
    setup_name = cfg.setup or DEFAULT_SETUP.get(cfg.skill)
    if setup_name is None:
        raise SkillError(f"skill {cfg.skill!r} has no default set-up; name one (valid: "
                         f"{', '.join(available_setups())})")
    setup = load_setup(setup_name)
    target = cfg.target or target_pool(pack, cfg.skill)[0]
    try:
        pack.get(target)
    except KeyError as exc:
        raise SkillError(str(exc.args[0])) from None
    # the skill's own check of the target's kind, before any simulation is built (it needs only the pack)
    SKILLS.make(cfg.skill, cfg.skill_config).check_target(SimpleNamespace(pack=pack), target)
    return pack, setup, target


def run_trial(cfg: TrialConfig) -> TrialResult:
    """Run one trial (see the module docstring)."""
    pack, setup, target = resolve(cfg)
    rng = np.random.default_rng(cfg.seed)
    wMp = _jittered(setup.wMp(), rng, cfg.pack_jitter_m, cfg.pack_jitter_deg)
    setup = setup.model_copy(update={"pack_pose": PoseSpec(pos_m=wMp[:3, 3].tolist(),
                                                           rpy_deg=_rpy_deg(wMp[:3, :3]))})
    state, active = initial_state(pack, setup, cfg.skill, target, rng, cfg)
    skill = SKILLS.make(cfg.skill, cfg.skill_config)
    t0 = time.perf_counter()
    cell = Cell(pack, setup, state, active, seed=cfg.seed, force_limit_n=skill.config.force_limit_n,
                video_size=cfg.video_size)
    build_s = time.perf_counter() - t0
    faults = sample_faults({k: v for k, v in cfg.faults.items() if k in APPLICABLE.get(cfg.skill, ())}, rng)
    inject(cell, faults, cfg.skill, target)
    from visuomotor.disassembly.electrical import module_states

    cell.module_states = module_states(pack, cfg.seed)
    perception = SimulatedPerception(np.random.default_rng(cfg.seed + 1), faults)
    recorder = _Video(cell, cfg) if cfg.video else None
    outcome = skill.run(cell, target, perception, faults, seed=cfg.seed)
    verdict = judge(cell, outcome)
    res = TrialResult(cfg, outcome, verdict, faults, build_s=build_s,
                      real_time_factor=cell.real_time_factor())
    if recorder is not None:
        recorder.close()
        res.frames, res.render_ms = recorder.frames, recorder.mean_ms()
    return res


def _rpy_deg(R: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_euler("xyz", degrees=True).tolist()


class _Video:
    """Renders an overview camera at ``video_fps`` of simulated time through a cell step hook."""

    def __init__(self, cell: Cell, cfg: TrialConfig) -> None:
        import mujoco

        from visuomotor.sim.mujoco_scene import _import_mujoco  # noqa: F401  (clear error without OpenGL)

        self.cell = cell
        cams = cell.setup.cameras
        self.camera = cfg.video_camera or (f"cam:{cams[0].id}" if cams else None)
        if self.camera is None:
            raise SkillError(f"set-up {cell.setup.name} has no overview camera for the video")
        if not self.camera.startswith("cam:") and "/" not in self.camera:
            self.camera = f"cam:{self.camera}"
        w, h = cfg.video_size
        try:
            self.renderer = mujoco.Renderer(cell.model, h, w)
        except Exception as exc:  # noqa: BLE001 - MuJoCo raises various errors without a GL context
            raise RuntimeError(f"offscreen rendering failed ({exc}); set MUJOCO_GL=egl or osmesa") from None
        self.every = max(1, int(round(1.0 / (cfg.video_fps * cell.dt))))
        self.frames: list[Any] = []
        self.ms: list[float] = []
        cell.step_hooks.append(self)

    def __call__(self, cell: Cell) -> None:
        if cell.steps % self.every:
            return
        t0 = time.perf_counter()
        self.renderer.update_scene(cell.data, camera=self.camera)
        self.frames.append(self.renderer.render().copy())
        self.ms.append(1e3 * (time.perf_counter() - t0))

    def close(self) -> None:
        if self in self.cell.step_hooks:
            self.cell.step_hooks.remove(self)
        self.renderer.close()

    def mean_ms(self) -> float | None:
        return float(np.mean(self.ms)) if self.ms else None


def write_gif(path: str | Path, frames: list[Any], fps: float) -> Path:
    """Frames as an animated GIF, written atomically."""
    from PIL import Image

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp.gif")
    images = [Image.fromarray(f) for f in frames]
    images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=True)
    tmp.replace(p)
    return p


# ------------------------------------------------------------------------------------------------------------
# one task in a given pack state (what a planner executes)
# ------------------------------------------------------------------------------------------------------------
def jittered_setup(setup: SetupSpec, rng: np.random.Generator, pos_m: float = 0.004,
                   yaw_deg: float = 0.5) -> SetupSpec:
    """The set-up with its pack displaced as a delivered pack is (a few mm, a fraction of a degree)."""
    wMp = _jittered(setup.wMp(), rng, pos_m, yaw_deg)
    return setup.model_copy(update={"pack_pose": PoseSpec(pos_m=wMp[:3, 3].tolist(), rpy_deg=_rpy_deg(wMp[:3, :3]))})


def staged_pose(pack: PackModel, setup: SetupSpec, cid: str, rng: np.random.Generator,
                fixture: str = "staging", pos_m: float = 0.015, yaw_deg: float = 8.0) -> np.ndarray:
    """Where a part laid on one of the set-up's fixtures by hand lies (its largest face down, a seeded offset)."""
    spec = setup.fixtures.get(fixture)
    if spec is None:
        raise SkillError(f"set-up {setup.name} has no {fixture!r} fixture")
    return _lying_on(pack, cid, _jittered(spec.pose.matrix(), rng, pos_m, yaw_deg))


def run_task(pack: PackModel, setup: SetupSpec, state: CellState, skill_name: str, target: str, seed: int,
             faults: ActiveFaults | None = None, module_states: dict[str, Any] | None = None,
             arm_id: str | None = None, skill_config: dict[str, Any] | None = None) -> tuple[Outcome, Verdict, Cell]:
    """Run one skill on ``target`` in the cell built from ``state`` (nothing else is removed or moved): the
    planner's executor. ``setup`` carries the pack pose of the whole run; faults go into the world."""
    faults = faults or ActiveFaults()
    skill = SKILLS.make(skill_name, skill_config or {})
    part = target
    cell = Cell(pack, setup, state, [part], seed=seed, force_limit_n=skill.config.force_limit_n)
    inject(cell, faults, skill_name, target)
    if module_states is not None:
        cell.module_states = module_states
    else:
        from visuomotor.disassembly.electrical import module_states as _ms

        cell.module_states = _ms(pack, seed)
    perception = SimulatedPerception(np.random.default_rng(seed + 1), faults)
    outcome = skill.run(cell, target, perception, faults, seed=seed, arm_id=arm_id)
    return outcome, judge(cell, outcome), cell
