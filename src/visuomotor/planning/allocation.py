r"""Which arm can do which task: tool capability and reach.

An arm is a candidate for a task when its tool is one the task needs (a socket for a threaded fastener whose
across-flats size is in the tool's range, the suction cups or the gripper a part's ``grasp`` names, the cutter)
and the task's approach point — 5 cm out along the fastener axis or above the part — lies within its sampled
reachable workspace (tool-centre points of 2000 seeded configurations within the joint limits; a point counts as
reachable within ``REACH_TOL_M`` of one). Reach is a lenient pre-filter: the skill's inverse kinematics has the last
word, and a task that turns out unreachable fails with ``unreachable`` and goes to the operator. M tasks, and
tasks no arm can do, go to the operator ("operator" is always an executor).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from visuomotor.disassembly.pack import PackModel
from visuomotor.disassembly.scene import arm_chain
from visuomotor.disassembly.setups import SetupSpec
from visuomotor.disassembly.tools import NutrunnerSpec
from visuomotor.planning.plan import Plan, Task

OPERATOR = "operator"
REACH_TOL_M = 0.2
N_REACH_SAMPLES = 2000


@dataclass
class ArmInfo:
    id: str
    tool: str  # tool kind
    points_w: np.ndarray  # sampled reachable TCP positions (world)
    socket_range_m: tuple[float, float] | None = None


@lru_cache(maxsize=16)
def _reach_points(setup_json: str, arm_id: str) -> np.ndarray:
    setup = SetupSpec.model_validate_json(setup_json)
    arm = setup.arm(arm_id)
    chain = arm_chain(arm)
    fMt = np.eye(4)
    fMt[2, 3] = float(arm.tool_spec().length_m)  # the TCP on the flange axis (as the scene builds it)
    rng = np.random.default_rng(0)
    q = rng.uniform(chain.q_min, chain.q_max, size=(N_REACH_SAMPLES, chain.n))
    pts = np.empty((N_REACH_SAMPLES, 3))
    for k in range(N_REACH_SAMPLES):
        pts[k] = (chain.fk(q[k]) @ fMt)[:3, 3]
    return pts


def arm_infos(setup: SetupSpec) -> dict[str, ArmInfo]:
    js = setup.model_dump_json()
    out = {}
    for a in setup.arms:
        spec = a.tool_spec()
        rng = spec.socket_range_m if isinstance(spec, NutrunnerSpec) else None
        out[a.id] = ArmInfo(a.id, spec.kind, _reach_points(js, a.id), rng)
    return out


def approach_point_w(pack: PackModel, task: Task, wMp: np.ndarray, setup: SetupSpec | None = None) -> np.ndarray:
    """Where the tool starts working on the task (world): 5 cm out from the fastener or above the part; for a
    task whose part the operator first lays on the staging fixture, above the fixture."""
    if task.assist == "stage" and setup is not None and "staging" in setup.fixtures:
        return setup.fixtures["staging"].pose.matrix()[:3, 3] + np.array([0.0, 0.0, 0.1])
    p = np.asarray(task.position_p, dtype=float)
    if task.target_kind == "fastener":
        p = p + 0.05 * np.asarray(pack.fasteners[task.target].axis, dtype=float)
    else:
        p = p + np.array([0.0, 0.0, 0.05])
    return wMp[:3, :3] @ p + wMp[:3, 3]


def capable_arms(pack: PackModel, task: Task, arms: dict[str, ArmInfo], wMp: np.ndarray,
                 setup: SetupSpec | None = None) -> list[str]:
    """The arms that can do ``task`` automatically (empty for M tasks)."""
    if not task.automatic or not task.tools:
        return []
    p = approach_point_w(pack, task, wMp, setup)
    out = []
    for a in arms.values():
        if a.tool not in task.tools:
            continue
        if a.socket_range_m is not None and task.target_kind == "fastener":
            af = pack.fasteners[task.target].across_flats_m
            if not (a.socket_range_m[0] <= af <= a.socket_range_m[1]):
                continue
        if np.min(np.linalg.norm(a.points_w - p, axis=1)) > REACH_TOL_M:
            continue
        out.append(a.id)
    return out


def candidates(plan: Plan, pack: PackModel, setup: SetupSpec, wMp: np.ndarray | None = None) -> dict[str, list[str]]:
    """Executors per task, best first: the capable arms, then the operator (always last)."""
    arms = arm_infos(setup)
    wMp = setup.wMp() if wMp is None else wMp
    return {tid: capable_arms(pack, t, arms, wMp, setup) + [OPERATOR] for tid, t in plan.tasks.items()}
