r"""Teleoperated disassembly tasks in the simulated cell (thesis §5.5.4) and the runner that scores them.

Each task turns a target of the pack model into the simulated operator's stages (coarse → fine → action →
place) for the arm of the set-up carrying the right tool; the simulator's referee decides success with the same
criteria as the automatic skills (the part or fastener really lies in its bin), and the session adds the
teleoperation failure criteria of §5.5.4 (force over 40 N, the first attempt counts).

* ``unbolt`` — socket over the head, press and run the tool until the fastener is out and held by the magnetic
  socket, carry it to the fasteners bin, drop it (tool: the socket wrench);
* ``remove_part`` — a gripper or suction grasp of a cover/bus bar/plate, lift, carry, release in its bin;
* ``sort`` — a module from the staging fixture into its bin with the suction gripper;
* ``remove_fastener`` — the thesis' "removing fasteners": a fastener that an unbolting left standing loose in its
  hole (out of its thread, ``standing_m`` proud of the seat) is grasped by the head with the two-finger gripper,
  pulled out, carried to the fasteners bin and dropped there;
* ``cut`` — a module cover on the cutting fixture cut along its marked path with the motorised cutter (set-up 3):
  the operator presses the running blade on the surface and follows the line; the referee judges the blade's
  logged contacts (complete, within ±2.5 mm).

The operator's goal poses come from the pack model (where the target is), seen through the operator's perception
model; the arm is the set-up's first arm with the needed tool (the cell benchmark's set-up 1 by default: UR10e and
iiwa slaves — the thesis used Pandas; the mappings take any arm).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.disassembly.motion import tool_pose_facing
from visuomotor.disassembly.outcome import Outcome
from visuomotor.disassembly.pack import load_pack
from visuomotor.disassembly.referee import judge
from visuomotor.disassembly.setups import load_setup
from visuomotor.disassembly.skills.common import over_pose
from visuomotor.teleop.devices import HapticDevice, LeaderArm
from visuomotor.teleop.mappings import CartesianDeltaMapper, JointMirrorMapper
from visuomotor.teleop.operator import Button, OperatorModel, Press, Reach, SimulatedOperator, StageFailed, Trace
from visuomotor.teleop.session import SessionConfig, TeleopSession

TASKS: dict[str, str] = {"unbolt": "nutrunner", "remove_part": "gripper|suction", "sort": "suction",
                         "remove_fastener": "gripper", "cut": "cutter"}
#: the referee's skill for a task (a removed fastener is judged as an unbolted one: out of its hole, in its bin)
JUDGED_AS = {"remove_fastener": "unbolt"}
MAPPING_NAMES = ("cartesian", "joint_mirror")


class TeleopError(ValueError):
    """A bad task, mapping, target or parameter."""


class TeleopTaskConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    task: str = "unbolt"
    mapping: str = "cartesian"
    pack: str = "leaf2011"
    setup: str | None = None  # default: the task's benchmark set-up (set-up 3 for cut, set-up 1 otherwise)
    target: str | None = None
    seed: int = 0
    pos_scale: float = Field(3.0, gt=0, le=20)  # Cartesian mapping: slave m per stylus m
    rot_scale: float = Field(1.0, ge=0, le=5)
    force_preset: str = "thesis"
    bin_category: str | None = None  # sort: the bin the test decided (default: the part's bin)
    standing_m: float = Field(0.006, gt=0, le=0.05)  # remove_fastener: how far the loose fastener stands proud
    time_budget_s: float = Field(600.0, gt=0, le=7200)
    record: bool = True
    operator: OperatorModel = Field(default_factory=OperatorModel)


@dataclass
class TeleopResult:
    config: TeleopTaskConfig
    success: bool
    reason: str | None
    message: str
    time_s: float
    phase_time_s: dict[str, float]
    peak_force_n: float
    clutches: int
    submovements: int
    wall_s: float
    episode: Any = None
    details: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {"task": self.config.task, "mapping": self.config.mapping, "target": self.config.target,
                "seed": self.config.seed, "success": self.success, "reason": self.reason, "message": self.message,
                "time_s": self.time_s, "phase_time_s": self.phase_time_s, "peak_force_n": self.peak_force_n,
                "clutches": self.clutches, "submovements": self.submovements, "wall_s": self.wall_s,
                **self.details}


def _check(cfg: TeleopTaskConfig) -> None:
    if cfg.task not in TASKS:
        raise TeleopError(f"unknown teleoperation task {cfg.task!r}; tasks: {', '.join(TASKS)}")
    if cfg.mapping not in MAPPING_NAMES:
        raise TeleopError(f"unknown mapping {cfg.mapping!r}; mappings: {', '.join(MAPPING_NAMES)}")


def default_target(pack: Any, task: str) -> str:
    from visuomotor.disassembly.trial import target_pool

    return target_pool(pack, JUDGED_AS.get(task, task))[0]


def default_setup(task: str) -> str:
    from visuomotor.disassembly.trial import DEFAULT_SETUP

    return DEFAULT_SETUP.get(JUDGED_AS.get(task, task), "setup1")


def _arm_for(cell: Any, kinds: tuple[str, ...]) -> Any:
    for k in kinds:
        for a in cell.arms.values():
            if a.tool_kind == k:
                return a
    raise TeleopError(f"set-up {cell.setup.name} has no arm with a {' or '.join(kinds)}")


def build_cell(cfg: TeleopTaskConfig, video_size: tuple[int, int] = (480, 360), state: Any = None,
               pack_model: Any = None, setup_spec: Any = None) -> tuple[Any, str, str]:
    """The cell for a task, the target and the skill the referee judges it as. By default the target's
    prerequisites are removed (a sorted module lies on the staging fixture); a disassembly run passes its own
    ``state`` (:class:`~visuomotor.disassembly.scene.CellState`), pack model and (jittered) set-up."""
    from visuomotor.disassembly.cell import Cell
    from visuomotor.disassembly.trial import TrialConfig, initial_state

    pack = pack_model if pack_model is not None else load_pack(cfg.pack)
    setup = setup_spec if setup_spec is not None else load_setup(cfg.setup or default_setup(cfg.task))
    target = cfg.target or default_target(pack, cfg.task)
    try:
        pack.get(target)
    except KeyError as exc:
        raise TeleopError(str(exc.args[0])) from None
    skill = JUDGED_AS.get(cfg.task, cfg.task)
    if skill == "unbolt" and (target not in pack.fasteners or not pack.fasteners[target].threaded):
        raise TeleopError(f"{cfg.task} needs a threaded fastener; {target!r} is not one")
    if skill == "cut":
        from visuomotor.disassembly.skills.cut import CUTTABLE

        if target not in pack.components or pack.components[target].type not in CUTTABLE:
            raise TeleopError(f"cut needs a cover ({', '.join(CUTTABLE)}); {target!r} is not one")
    if skill in ("remove_part", "sort") and target not in pack.components:
        raise TeleopError(f"{skill} needs a component; {target!r} is not one")
    if skill in ("remove_part", "sort") and pack.components[target].grasp not in ("suction", "gripper"):
        raise TeleopError(f"{target} has no robot grasp (grasp: {pack.components[target].grasp}): it comes out by hand")
    if state is None:
        rng = np.random.default_rng(cfg.seed)
        state, active = initial_state(pack, setup, skill, target, rng, TrialConfig(skill=skill))
    else:
        active = [target]
    cell = Cell(pack, setup, state, active, seed=cfg.seed, force_limit_n=40.0, video_size=video_size)
    from visuomotor.disassembly.electrical import module_states

    cell.module_states = module_states(pack, cfg.seed)
    if cfg.task == "remove_fastener":
        th = cell.threads[target]
        if cfg.standing_m >= th.engaged_length:
            raise TeleopError(f"standing_m must be below {target}'s engaged length {th.engaged_length:g} m, "
                              f"got {cfg.standing_m}")
        th.unthread(cell, cfg.standing_m)
    return cell, target, skill


def _part_pose(cell: Any, target: str) -> np.ndarray:
    from visuomotor.disassembly.perception import true_pose

    return true_pose(cell, target)


def stages_for(cell: Any, arm: Any, task: str, target: str, bin_category: str | None = None) -> list[Any]:
    """The operator's stages for ``task`` on ``target`` (goals in the world from the simulated scene)."""
    setup, pack = cell.setup, cell.pack
    if task == "unbolt":
        th = cell.threads[target]
        wMo = np.eye(4)
        wMo[:3, :3] = cell.data.xmat[th.body].reshape(3, 3)
        wMo[:3, 3] = cell.data.xpos[th.body]
        tool = arm.tool
        z = tool_pose_facing(wMo, 0.0)[:3, 2]
        bin_spec = _nearest_bin(setup, pack.fasteners[target].bin, arm)
        over_bin = over_pose(bin_spec.pose.matrix()[:3, 3], bin_spec.size_m[2] + 0.25)
        return [
            Reach(tool_pose_facing(wMo, 0.06), 0.01, 0.08, "coarse"),
            Reach(tool_pose_facing(wMo, 0.004), 0.0012, 0.03, "fine"),
            Press(z, 8.0, lambda: tool.carrying is not None, tool=True, phase="action", max_s=60.0,
                  goal=tool_pose_facing(wMo, 0.0)),
            Button(False, 0.3, "place"),
            # first straight out along the tool's own axis (turning with the shank in the hole would jam it)
            Reach(lambda T: _along_axis(T, -0.03), 0.006, 0.05, "place"),
            Reach(tool_pose_facing(wMo, 0.10), 0.02, 0.15, "place"),
            *_carry(setup, tool_pose_facing(wMo, 0.10), over_bin, 0.05, False),
            Button(True, 0.6, "place", until=lambda: tool.carrying is None),
            Button(False, 0.5, "place"),
        ]
    if task == "remove_fastener":
        return _fastener_stages(cell, arm, target)
    if task == "cut":
        return _cut_stages(cell, arm, target)
    c = pack.components[target]
    wMo = _part_pose(cell, target)
    top = _top_point(cell, c, wMo)
    bin_spec = _nearest_bin(setup, bin_category or c.bin, arm)
    over_bin = over_pose(bin_spec.pose.matrix()[:3, 3], bin_spec.size_m[2] + 0.15 + _height(c))
    yaw = _yaw_along(c, wMo, arm.tool_kind)
    if arm.tool_kind == "suction":
        z = np.array([0.0, 0.0, -1.0])
        tool = arm.tool

        def sealed_well() -> bool:  # the vacuum gauge: at least half the cups sealed (holding ≥ 2× a module)
            return tool.held is not None and tool.vacuum_kpa(cell.t) >= 0.5 * tool.spec.vacuum_kpa

        return [
            Reach(over_pose(top, 0.08, yaw), 0.01, 0.08, "coarse"),
            # cups need the face square to them: the operator aligns the orientation finely before touching
            Reach(over_pose(top, 0.006, yaw), 0.003, 0.015, "fine"),
            Press(z, 10.0, sealed_well, tool=True, tool_after_s=0.5, phase="action", max_s=30.0,
                  goal=over_pose(top, 0.0, yaw), retry_s=1.0),
            Reach(over_pose(top, 0.15, yaw), 0.02, 0.1, "place", tool=True),
            *_carry(setup, over_pose(top, 0.15, yaw), over_bin, _height(c), True),
            Button(False, 1.0, "place"),
        ]
    # gripper: fingers across the narrow side, below the top face
    b = c.boxes[0]
    depth = min(float(min(b.size)) + 0.0015, 0.02)
    return [
        Reach(over_pose(top, 0.08, yaw), 0.01, 0.08, "coarse"),
        Reach(over_pose(top, -depth, yaw), 0.002, 0.04, "fine"),
        Button(True, 1.0, "action"),
        Reach(over_pose(top, 0.15, yaw), 0.02, 0.1, "place", tool=True),
        Reach(over_bin, 0.04, 0.3, "place", tool=True),
        Button(False, 1.0, "place"),
    ]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def steer_around_base(stages: list[Any], arm: Any, wMt_start: np.ndarray, min_r_m: float = 0.25,
                      max_step_rad: float = math.pi / 4) -> list[Any]:
    """Insert waypoints before each reach whose straight path would take the TCP closer than ``min_r_m`` to the
    arm's base axis (its vertical through joint 1, seen from above): a person swings the tool around the robot
    instead of driving it through its shoulder. Near that axis an arm must fold its elbow and turn its base fast
    (the shoulder singularity), and a Cartesian mapping drags it into configurations whose links hit the stand.

    The waypoints follow an arc of radius ``max(min_r, r_start, r_goal)`` (steps of at most ``max_step_rad``), at
    the higher of the two heights, with the goal's orientation, round the side that leaves the base the smallest
    net turn over the whole task: with the tool's heading held, the last joint turns with the base joint, so the
    other side can wind a wrist against its limit (a UR's ±2π) by the time the part reaches its bin."""
    base = arm.mj.robot.base[:2, 3]
    # the bearings (about the base axis) of the TCP's way points: the start, then every absolute reach goal
    pts: list[np.ndarray] = [np.asarray(wMt_start, dtype=float)[:3, 3]]
    for st in stages:
        if isinstance(st, Reach) and not callable(st.goal):
            pts.append(st.goal[:3, 3])
    turns = [_wrap(math.atan2(*(b[:2] - base)[::-1]) - math.atan2(*(a[:2] - base)[::-1]))
             for a, b in zip(pts[:-1], pts[1:])]
    out: list[Any] = []
    k = 0  # index of the segment that ends at the next absolute reach goal
    net = 0.0
    for st in stages:
        if not isinstance(st, Reach) or callable(st.goal):
            out.append(st)  # a relative reach moves along the tool axis: no turn about the base
            continue
        p0, p1 = pts[k], pts[k + 1]
        a, b = p0[:2] - base, p1[:2] - base
        ab = b - a
        u = float(np.clip(-a @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
        turn = turns[k]
        if float(np.linalg.norm(a + u * ab)) < min_r_m:
            rest = sum(turns[k + 1:])
            other = turn - math.copysign(2 * math.pi, turn) if abs(turn) > 1e-9 else 2 * math.pi
            turn = min((turn, other), key=lambda t: abs(net + t + rest))
            r = max(min_r_m, float(np.linalg.norm(a)), float(np.linalg.norm(b)))
            n = max(2, math.ceil(abs(turn) / max_step_rad))
            ang0 = math.atan2(a[1], a[0])
            for i in range(1, n):
                wp = st.goal.copy()
                wp[:2, 3] = base + r * np.array([math.cos(ang0 + turn * i / n), math.sin(ang0 + turn * i / n)])
                wp[2, 3] = max(p0[2], p1[2])
                out.append(Reach(wp, max(st.tol_m, 0.03), max(st.tol_rad, 0.2), st.phase, st.tool, st.max_s))
        net += turn
        out.append(st)
        k += 1
    return out


def _fastener_stages(cell: Any, arm: Any, target: str) -> list[Any]:
    """Gripper over the head, fingers across two flats at the head's height, close, pull straight out along the
    fastener's axis, carry to the fasteners bin, open."""
    f = cell.pack.fasteners[target]
    th = cell.threads[target]
    wMo = np.eye(4)  # the fastener's frame: origin at the top of the head, z out of the hole
    wMo[:3, :3] = cell.data.xmat[th.body].reshape(3, 3)
    wMo[:3, 3] = cell.data.xpos[th.body]
    # the fingertips a little below the head (in the gap the fastener stands proud by): the pads cover the head's
    # flats over their full height
    standing = th.travel(cell.data)
    grasp = tool_pose_facing(wMo, -(f.head_height_m + 0.4 * standing), yaw=np.pi / 2)
    bin_spec = _nearest_bin(cell.setup, f.bin, arm)
    over_bin = over_pose(bin_spec.pose.matrix()[:3, 3], bin_spec.size_m[2] + 0.15)
    above = tool_pose_facing(wMo, 0.06, yaw=np.pi / 2)
    return [
        Reach(above, 0.01, 0.08, "coarse"),
        Reach(tool_pose_facing(wMo, 0.01, yaw=np.pi / 2), 0.002, 0.04, "fine"),
        Reach(grasp, 0.0015, 0.04, "fine"),
        Button(True, 1.2, "action"),
        Reach(lambda T: _along_axis(T, -0.03), 0.006, 0.05, "place", tool=True),
        # a fastener hangs 2 cm under the fingers: carried across 15 cm above the head (the set-up's
        # carrying height, meant for parts, is beyond the gripper arm's reach over the pack)
        *_carry(cell.setup, above, over_bin, 0.0, True, height_m=float(wMo[2, 3]) + 0.15),
        Button(False, 0.8, "place"),
    ]


def _cut_stages(cell: Any, arm: Any, target: str) -> list[Any]:
    """Blade over the start of the marked path, down to just above the surface, the cut (press, then follow the
    line at the cutter's feed speed in its force band's middle), lift off."""
    from visuomotor.disassembly.skills.cut import CutConfig, cut_path

    c = cell.pack.components[target]
    wMo = _part_pose(cell, target)
    p0, p1 = (wMo[:3, :3] @ cut_path(c, CutConfig(), wMo[:3, :3]).T).T + wMo[:3, 3]
    spec = arm.tool.spec
    yaw = float(np.arctan2(p1[1] - p0[1], p1[0] - p0[0]))
    return [
        Reach(over_pose(p0, 0.03, yaw), 0.005, 0.05, "coarse"),
        Reach(over_pose(p0, 0.003, yaw), 0.001, 0.02, "fine"),
        Trace(p0, p1, 0.5 * sum(spec.force_band_n), spec.speed_m_s, phase="action"),
        Button(False, 0.3, "action"),
        Reach(lambda T: _along_axis(T, -0.05), 0.01, 0.1, "action"),
    ]


def cut_path_o(cell: Any, target: str) -> list[list[float]]:
    """The marked path of a cut task in the cover's frame (what the referee judges against)."""
    from visuomotor.disassembly.skills.cut import CutConfig, cut_path

    wMo = _part_pose(cell, target)
    return cut_path(cell.pack.components[target], CutConfig(), wMo[:3, :3]).tolist()


def _carry(setup: Any, start: np.ndarray, goal: np.ndarray, hanging_m: float, tool: bool,
           height_m: float | None = None) -> list[Any]:
    """The way a person carries something across the cell: straight up to the carrying height (the set-up's, or
    ``height_m``; plus what hangs under the tool), across at that height, down to ``goal``."""
    z = max((setup.safe_height_m if height_m is None else height_m) + hanging_m, start[2, 3], goal[2, 3])
    up, across = start.copy(), goal.copy()
    up[2, 3], across[2, 3] = z, z
    return [Reach(up, 0.03, 0.2, "place", tool=tool), Reach(across, 0.04, 0.3, "place", tool=tool),
            Reach(goal, 0.04, 0.3, "place", tool=tool)]


def _along_axis(wMt: np.ndarray, d_m: float) -> np.ndarray:
    """The TCP pose moved by ``d_m`` along its own z axis (negative: back out), orientation kept."""
    T = wMt.copy()
    T[:3, 3] += d_m * wMt[:3, 2]
    return T


def _nearest_bin(setup: Any, category: str, arm: Any) -> Any:
    """The bin of ``category`` nearest to the arm's base (the one its operator carries to)."""
    bins = setup.bins_of(category)
    if not bins:
        raise TeleopError(f"set-up {setup.name} has no {category} bin")
    base = arm.mj.robot.base[:2, 3]
    return min(bins, key=lambda b: float(np.linalg.norm(np.array(b.pose.pos_m[:2]) - base)))


def _height(c: Any) -> float:
    return float(min(c.boxes[0].size))


def _top_point(cell: Any, c: Any, wMo: np.ndarray) -> np.ndarray:
    from visuomotor.disassembly.skills.looking import top_face_o

    return wMo[:3, :3] @ top_face_o(c, wMo[:3, :3])[0] + wMo[:3, 3]


def _yaw_along(c: Any, wMo: np.ndarray, kind: str) -> float:
    b = c.boxes[0]
    R = wMo[:3, :3]
    vert = int(np.argmax([abs(R[2, i]) for i in range(3)]))
    horiz = [i for i in range(3) if i != vert]
    long_i = max(horiz, key=lambda i: b.size[i])
    x = R[:, long_i]
    yaw = float(np.arctan2(x[1], x[0]))
    if kind == "gripper":
        yaw += np.pi / 2
    return float((yaw + np.pi / 2) % np.pi - np.pi / 2)


def hand_over(cell: Any, arm: Any, tol_rad: float = 0.05) -> tuple[float, str | None]:
    """Bring ``arm`` to its working posture (the set-up's ``q_work``) before the operator takes it: an automatic
    joint move along a collision-checked path, as a cell does before it hands an arm over (a parked arm, e.g.
    set-up 1's iiwa turned away from the pack, is no place to start teleoperating from). Returns the move's
    duration (simulated s; not part of the operator's time) and ``None``, or the reason the move failed."""
    from visuomotor.disassembly.motion import nearest_turn
    from visuomotor.disassembly.skills.common import clear_path_move

    robot = arm.mj.robot
    q_work = robot.q_home if arm.q_work is None else arm.q_work
    q_goal = nearest_turn(q_work, arm.mj.q, robot.q_min, robot.q_max)
    if float(np.abs(q_goal - arm.mj.q).max()) <= tol_rad:
        return 0.0, None
    t0 = cell.t
    r, _ = clear_path_move(cell, arm, q_goal)
    return cell.t - t0, None if r else f"the hand-over move to the working posture failed ({r.reason}: {r.guard})"


def make_master(cfg: TeleopTaskConfig, cell: Any, arm: Any) -> tuple[Any, Any]:
    """Device and mapping of ``cfg.mapping`` for ``arm``: a Phantom-Omni-like stylus with the Cartesian delta
    mapping (master axes = the slave base's axes), or an identical leader arm with joint mirroring."""
    if cfg.mapping == "cartesian":
        return HapticDevice(), CartesianDeltaMapper(pos_scale=cfg.pos_scale, rot_scale=cfg.rot_scale,
                                                    force_gain=cfg.force_preset)
    chain = arm.mj.robot
    mp = JointMirrorMapper.for_robot(chain)
    return LeaderArm(chain=chain, q=arm.mj.q.copy(), damping=mp.leader_d_free.copy(), dq_max=mp.dq_max_free.copy()), mp


def run_teleop_task(cfg: TeleopTaskConfig, state: Any = None, pack_model: Any = None,
                    setup_spec: Any = None) -> TeleopResult:
    """One teleoperated task by the simulated operator, scored by the referee and the §5.5.4 criteria (in the
    state a disassembly run passes, or the target's default state)."""
    _check(cfg)
    w0 = time.perf_counter()
    cell, target, skill = build_cell(cfg, state=state, pack_model=pack_model, setup_spec=setup_spec)
    cfg = cfg.model_copy(update={"target": target})
    if cfg.task in ("unbolt", "remove_fastener", "sort", "cut"):
        kinds: tuple[str, ...] = ({"unbolt": "nutrunner", "remove_fastener": "gripper", "sort": "suction",
                                   "cut": "cutter"}[cfg.task],)
    else:
        g = cell.pack.components[target].grasp
        kinds = (g,) if g in ("suction", "gripper") else ("gripper", "suction")
    arm = _arm_for(cell, kinds)
    handover_s, handover_fail = hand_over(cell, arm)
    device, mapping = make_master(cfg, cell, arm)
    session = TeleopSession(cell, arm.id, device, mapping, SessionConfig(record=cfg.record),
                            part=target if skill != "cut" else None)
    op = SimulatedOperator(cfg.operator, seed=cfg.seed)
    cell.monitor.peak_force_n = {k: 0.0 for k in cell.monitor.peak_force_n}
    t0 = cell.t
    reason, message = None, ""
    try:
        if handover_fail is not None:
            raise StageFailed("handover", handover_fail)
        stages = steer_around_base(stages_for(cell, arm, cfg.task, target, cfg.bin_category), arm, session.tcp())
        op.run(session, stages, cfg.time_budget_s)
        arm.hold()
        arm.mj.payload_mass = 0.0
        cell.settle(1.0)
    except StageFailed as exc:
        reason, message = exc.reason, exc.message
    out = Outcome(skill=skill, target=target, arm=arm.id, success=reason is None)
    if skill == "sort":
        out.measurements["decision"] = cfg.bin_category or cell.pack.components[target].bin
    if skill == "cut":
        out.measurements["cut_path_o"] = cut_path_o(cell, target)
    verdict = judge(cell, out)
    if reason is None and not verdict.success:
        reason, message = verdict.reason or "failed", "the referee: " + str(verdict.details)
    if reason is None and session.failure is not None:
        reason, message = session.failure, session.failure_message
    success = reason is None
    ep = session.episode(task=cfg.task, mapping=cfg.mapping, robot=arm.mj.robot.name, arm_id=arm.id,
                         fps=1.0 / session.dt, success=success, reason=reason, seed=cfg.seed,
                         meta={"target": target, "pack": cfg.pack, "setup": cell.setup.name,
                               "operator": "simulated"}) \
        if cfg.record else None
    return TeleopResult(cfg, success, reason, message, cell.t - t0, dict(op.phase_time_s), session.peak_force_n,
                        op.clutches, op.submovements, time.perf_counter() - w0, ep,
                        {"arm": arm.id, "handover_s": handover_s, "real_time_factor": cell.real_time_factor(),
                         "ticks": session.ticks,
                         "tick_wall_s": session.tick_wall_s, "record_wall_s": session.record_wall_s,
                         "recording_share": session.record_wall_s / session.tick_wall_s if session.tick_wall_s else None})
