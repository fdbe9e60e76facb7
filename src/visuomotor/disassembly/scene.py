r"""The disassembly cell as a MuJoCo model, generated from a pack, a set-up and the pack's current state.

Everything is written by this module from data (no asset files): the pack's components as boxes, hexagon heads
as generated convex meshes, the arms from their kinematic tables with link inertias and torque motors
(:mod:`visuomotor.sim.mjarm`), the tools, bins with load cells, the test bed, fixtures and cameras.

**Static and dynamic parts.** A pack has hundreds of parts; simulating each as a free body would cost far more
than the skill that touches one of them. Parts listed in ``active`` (a skill's target and what it moves) become
dynamic bodies; everything else is fixed geometry of the pack body (it still collides and renders). Removed
parts are absent; relocated parts (a module put on a fixture) are dynamic bodies at their new pose.

**Fasteners.** An active threaded fastener is two bodies. In its thread it is a body of the pack (the *carrier*,
with the fastener's geometry and mass) on a slide and a hinge joint along its axis, coupled by the thread
(equality ``slide = p/(2π)·turn``, ``p`` the pitch); a joint *lock* holds the thread until the applied torque exceeds
the breakaway torque (:mod:`visuomotor.disassembly.threads`; the runtime switches the lock and the hinge's
``frictionloss`` to implement the tight/loose states). Out of its thread it is a free body, parked invisibly on
the carrier (weld ``park``) until the release, when the two swap: the carrier's geometry disappears and the free
body's appears, moving on with the carrier's velocity.

**Tools** (in the flange frame, tool axis = flange z, tool-centre point (TCP) at ``length_m``):

* gripper — two fingers on coupled slide joints, one motor whose force is the grasp force ``F`` (the sum of the
  jaw forces) and friction pads;
* suction — cups on the tool; a part the cups are sealed on is held by a weld ``vacuum`` that the runtime breaks
  as soon as its constraint force exceeds the holding force ``η Δp π d²/4`` summed over the sealed cups (MuJoCo's
  adhesion actuator acts through margin contacts, which in MuJoCo 4 push the part away before it is touched);
* nutrunner — a spindle on a hinge about −z (a positive spindle angle turns a facing fastener in its loosening
  sense) with a speed-controlled motor; the socket mouth collides with fastener heads;
  a *seat* geom inside the socket (collision channel 16) takes over once the socket has dropped onto a head; the
  equalities ``spin`` (socket ↔ fastener hinge) and ``seat`` (socket ↔ head centre) couple them while engaged;
* cutter — the blade's tip, a capsule whose contact is soft (``solref`` 20 ms) and nearly frictionless (its
  friction wins by ``priority``: a spinning disc drags little); a point contact on a stiff face otherwise
  chatters between contact and no contact from one step to the next, and the force loop sees the chatter.

Compliant elements are soft where the real ones are: the suction cups (rubber bellows, 30 ms), the seated socket
(its clearance and the tool housing, 20 ms); the gripper fingers close at ``closing_speed_m_s`` (the finger
damping), not at the speed a bare force motor would reach.

Flat-on-flat contacts between convex shapes (a socket mouth on a head) need several contact points to sit still,
hence MuJoCo's ``multiccd``. Contacts are stiffer than MuJoCo's default (``solref`` time constant 5 ms instead of 20 ms): a 6 g bolt dropped
into a bin hits at 2–3 m/s and would otherwise sink a few centimetres into the bin floor before stopping.

Collision channels (``contype``/``conaffinity`` bits): 1 environment (pack, platform, bins, fixtures), 2 arm links,
4 free parts, 8 tools, 16 socket seat ↔ engaged head. Links do not collide with each other or with their own tool.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from visuomotor.disassembly.pack import Box, Component, Fastener, PackModel
from visuomotor.disassembly.setups import ArmSpec, SetupSpec
from visuomotor.disassembly.tools import CutterSpec, NutrunnerSpec, ParallelGripperSpec, SuctionSpec
from visuomotor.robots import get_robot
from visuomotor.robots.dynamics import link_inertias
from visuomotor.robots.serial import SerialChain
from visuomotor.sim.mjarm import ARMATURE, JOINT_DAMPING, actuators_mjcf
from visuomotor.sim.mujoco_scene import MJ_FROM_CV, _pos, _quat, chain_mjcf

FloatArray = NDArray[np.float64]

ENV, ARM, PART, TOOL, SEAT = 1, 2, 4, 8, 16
COLLIDE = {"env": (ENV, ARM | PART | TOOL), "arm": (ARM, ENV | PART), "part": (PART, ENV | ARM | PART | TOOL),
           "tool": (TOOL, ENV | PART), "seat": (SEAT, SEAT), "none": (0, 0)}
TIMESTEP = 0.002
#: armature (kg) of a threaded fastener's axial joint: the thread's axial rigidity. MuJoCo's constraint stiffness
#: scales with the effective mass it acts on; a 6 g bolt alone would let a 5 N push sink it into its thread.
THREAD_AXIAL_INERTIA = 2.0
#: the thread's equality constraint with direct stiffness/damping (MuJoCo's negative ``solref``): with the default
#: time-constant form an axial push of 13 N on a turning fastener left it 2.7 mm behind its thread; with this one,
#: 0.1 mm (checked in ``tests/test_disassembly_cell.py``)
THREAD_SOLREF = "-1e7 -3000"

COLORS = {
    "lower_case": "0.35 0.37 0.40 1", "upper_case": "0.55 0.58 0.62 0.35", "service_plug": "0.9 0.5 0.1 1",
    "controller": "0.1 0.45 0.2 1", "junction_box": "0.2 0.2 0.25 1", "cover": "0.25 0.25 0.3 1",
    "bus_bar": "0.85 0.5 0.2 1", "bus_bar_cover": "0.15 0.15 0.18 1", "terminal_cover": "0.8 0.1 0.1 1",
    "end_plate": "0.6 0.62 0.66 1", "stack_frame": "0.45 0.47 0.5 1", "module": "0.72 0.74 0.78 1",
    "module_cover": "0.78 0.8 0.84 1", "cell": "0.3 0.3 0.35 1", "member": "0.4 0.4 0.42 1",
    "bracket": "0.4 0.4 0.45 1", "harness": "0.9 0.8 0.1 1", "heater": "0.5 0.3 0.3 1",
}
FASTENER_COLOR = "0.12 0.12 0.13 1"


def _c(kind: str) -> str:
    ct, ca = COLLIDE[kind]
    return f'contype="{ct}" conaffinity="{ca}"'


def hex_vertices(across_flats: float, height: float) -> FloatArray:
    """Vertices of a hexagonal prism (corners on +x at phase 0), base at z = −height, top at z = 0."""
    r = across_flats / math.sqrt(3.0)  # circumradius
    ang = np.deg2rad(np.arange(6) * 60.0)
    ring = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    return np.vstack([np.column_stack([ring, np.full(6, -height)]), np.column_stack([ring, np.zeros(6)])])


def hex_corners_top(across_flats: float) -> FloatArray:
    """The six corners of the top face of a hexagon head in its own frame (z = 0), counter-clockwise from +x."""
    return hex_vertices(across_flats, 1.0)[6:]


@dataclass
class CellState:
    """Which parts are gone and which moved: the pack's state at the start of a run."""

    removed: set[str] = field(default_factory=set)
    relocated: dict[str, FloatArray] = field(default_factory=dict)  # component id → pose in the cell, wMo

    def copy(self) -> "CellState":
        return CellState(set(self.removed), {k: v.copy() for k, v in self.relocated.items()})


@dataclass
class SceneInfo:
    """Names and constants of a generated scene that the runtime needs."""

    xml: str
    active_components: list[str]
    active_fasteners: list[str]
    arms: dict[str, ArmSpec]
    robots: dict[str, SerialChain]
    fMt: dict[str, FloatArray]  # TCP in the flange frame per arm
    tool_mass: dict[str, float]
    wMp: FloatArray
    bins: list[str]


def _box_geom(name: str, b: Box, rgba: str, kind: str, T: FloatArray | None = None, extra: str = "") -> str:
    """A box geom; ``T`` (4×4) maps the pack frame to the geom's body frame (default: identity)."""
    c, R = b.center, b.R
    if T is not None:
        c = T[:3, :3] @ c + T[:3, 3]
        R = T[:3, :3] @ R
    return (f'<geom name="{name}" type="box" size="{_pos(0.5 * b.size)}" pos="{_pos(c)}" quat="{_quat(R)}" '
            f'rgba="{rgba}" {_c(kind)} {extra}/>')


def _mesh_name(f: Fastener) -> str:
    return f"hex_{f.kind}_{f.thread}"


def _fastener_geoms(f: Fastener, kind: str, T: FloatArray | None, prefix: str, massless: bool = False,
                    fixed: bool = False) -> list[str]:
    """Head (hex mesh) and shank (cylinder) geoms of a fastener; ``T`` maps the fastener frame into the body
    frame the geoms are written in (default: the fastener frame itself). ``massless`` for a fastener drawn on a
    moving part whose mass already includes it. ``fixed``: a fastener no skill acts on in this scene — one geom,
    the hexagon mesh, for collision and drawing (its shank is hidden in the part anyway); a third of the geoms,
    which is what the renderer's time goes to."""
    pMf = np.eye(4) if T is None else T
    R, t = pMf[:3, :3], pMf[:3, 3]
    k = 0.0 if massless else 1.0
    out = []
    if f.threaded and fixed:
        out.append(f'<geom name="{prefix}:head" type="mesh" mesh="{_mesh_name(f)}" pos="{_pos(t)}" quat="{_quat(R)}" '
                   f'rgba="{FASTENER_COLOR}" {_c(kind)} mass="{k * f.mass_kg:.6g}" friction="0.6"/>')
    elif f.threaded:
        # collision: a box over the hexagon's flats (flat-on-flat box contacts give MuJoCo several contact points, so
        # a socket sits on the head without chattering); visual: the hexagon mesh
        h, af = f.head_height_m, f.across_flats_m
        out.append(f'<geom name="{prefix}:head" type="box" size="{af / 2:.5g} {af / 2:.5g} {h / 2:.5g}" '
                   f'pos="{_pos(t - 0.5 * h * R[:, 2])}" quat="{_quat(R)}" rgba="0 0 0 0" {_c(kind)} '
                   f'mass="{0.6 * k * f.mass_kg:.6g}" friction="0.6"/>')
        out.append(f'<geom name="{prefix}:hex" type="mesh" mesh="{_mesh_name(f)}" pos="{_pos(t)}" quat="{_quat(R)}" '
                   f'rgba="{FASTENER_COLOR}" contype="0" conaffinity="0" mass="0"/>')
        d = 0.5 * float(f.across_flats_m) * 0.6
        shank_c = t - R[:, 2] * (f.head_height_m + 0.5 * f.length_m)
        out.append(f'<geom name="{prefix}:shank" type="cylinder" size="{d:.5g} {0.5 * f.length_m:.5g}" '
                   f'pos="{_pos(shank_c)}" quat="{_quat(R)}" rgba="0.5 0.5 0.52 1" contype="0" conaffinity="0" '
                   f'mass="{0.4 * k * f.mass_kg:.6g}"/>')
    else:  # clip or connector: a small block
        out.append(f'<geom name="{prefix}:head" type="box" size="0.006 0.006 0.003" pos="{_pos(t - 0.003 * R[:, 2])}" '
                   f'quat="{_quat(R)}" rgba="0.9 0.9 0.2 1" {_c(kind)} mass="{k * f.mass_kg:.6g}"/>')
    return out


# ---------------------------------------------------------------------------------------------------------
# tools
# ---------------------------------------------------------------------------------------------------------
def _tool_xml(arm: ArmSpec) -> tuple[str, str, str, FloatArray, float]:
    """(flange children, actuators, sensors-less extras, fMt, tool mass) of an arm's tool."""
    a = arm.id
    spec = arm.tool_spec()
    L = float(spec.length_m)
    fMt = np.eye(4)
    fMt[2, 3] = L
    ft = f'<site name="{a}/ft" pos="0 0 0" size="0.005"/>'
    tcp = f'<site name="{a}/tcp" pos="0 0 {L:.6g}" size="0.004" rgba="1 0 0 1"/>'
    cam = ""
    if arm.camera is not None:
        tMc = arm.camera.tMc()
        fMc = fMt @ tMc
        c = arm.camera
        cam = (f'<camera name="{a}/eye" pos="{_pos(fMc[:3, 3])}" quat="{_quat(fMc[:3, :3] @ MJ_FROM_CV)}" '
               f'resolution="{c.width} {c.height}" sensorsize="{c.width * 1e-5:.6g} {c.height * 1e-5:.6g}" '
               f'focalpixel="{c.px:.6g} {c.py:.6g}" principalpixel="{-(c.u0 + 0.5 - c.width / 2):.6g} '
               f'{-(c.v0 + 0.5 - c.height / 2):.6g}"/>'
               f'<geom type="box" size="0.045 0.0125 0.0125" pos="{_pos(fMc[:3, 3] - 0.02 * fMc[:3, 2])}" '
               f'quat="{_quat(fMc[:3, :3])}" rgba="0.15 0.15 0.15 1" contype="0" conaffinity="0" mass="0.07"/>')
    acts = ""
    mass = float(spec.mass_kg)
    if isinstance(spec, ParallelGripperSpec):
        h = L - spec.finger_length_m
        fl = spec.finger_length_m
        w = spec.max_opening_m / 2
        body = (f'<geom type="box" size="0.03 0.045 {h / 2:.5g}" pos="0 0 {h / 2:.5g}" rgba="0.25 0.25 0.3 1" '
                f'{_c("tool")} mass="{0.8 * mass:.5g}"/>')
        for side, sgn in (("l", 1), ("r", -1)):  # pads' inner faces at ±max_opening/2 when open
            body += (f'<body name="{a}/finger_{side}" pos="{sgn * (w + 0.005):.5g} 0 {h + fl / 2:.5g}">'
                     f'<joint name="{a}/finger_{side}" type="slide" axis="{-sgn} 0 0" range="0 {w:.5g}" '
                     f'damping="{spec.grasp_force_n / (2 * spec.closing_speed_m_s):.5g}" armature="0.05"/>'
                     f'<geom name="{a}/pad_{side}" type="box" size="0.005 0.008 {fl / 2:.5g}" rgba="0.2 0.2 0.2 1" '
                     f'{_c("tool")} mass="{0.1 * mass:.5g}" friction="{spec.finger_friction:.3g} 0.03 0.003" '
                     f'condim="6"/></body>')
        acts = (f'<motor name="{a}/grip" joint="{a}/finger_l" ctrlrange="{-spec.grasp_force_n:.5g} '
                f'{spec.grasp_force_n:.5g}" ctrllimited="true" gear="1"/>')
        eq = f'<joint name="{a}/finger_sync" joint1="{a}/finger_l" joint2="{a}/finger_r" polycoef="0 1 0 0 0"/>'
        return ft + tcp + cam + body, acts, eq, fMt, mass
    if isinstance(spec, SuctionSpec):
        body = (f'<geom type="cylinder" size="0.04 {(L - 0.015) / 2:.5g}" pos="0 0 {(L - 0.015) / 2:.5g}" '
                f'rgba="0.2 0.3 0.6 1" {_c("tool")} mass="{0.85 * mass:.5g}"/>')
        n = spec.n_cups
        if n == 1:
            offs = [(0.0, 0.0)]
        elif n == 2:
            offs = [(spec.cup_spacing_m / 2, 0.0), (-spec.cup_spacing_m / 2, 0.0)]
        else:
            k = math.ceil(math.sqrt(n))
            grid = [((i - (k - 1) / 2) * spec.cup_spacing_m, (j - (k - 1) / 2) * spec.cup_spacing_m)
                    for i in range(k) for j in range(k)]
            offs = grid[:n]
        r = spec.cup_diameter_m / 2
        plate = max(max(abs(x), abs(y)) for x, y in offs) + r + 0.005
        body += (f'<geom type="box" size="{plate:.5g} {plate:.5g} 0.004" pos="0 0 {L - 0.015:.5g}" '
                 f'rgba="0.3 0.3 0.35 1" {_c("tool")} mass="{0.05 * mass:.5g}"/>')
        for i, (x, y) in enumerate(offs):
            body += (f'<geom name="{a}/cup{i}" type="cylinder" size="{r:.5g} 0.005" pos="{x:.5g} {y:.5g} '
                     f'{L - 0.005:.5g}" rgba="0.1 0.1 0.1 1" {_c("tool")} mass="{0.1 * mass / n:.5g}" '
                     'friction="1.2 0.02 0.001" condim="4" solref="0.03 1"/>')  # rubber bellows: soft contact
        return ft + tcp + cam + body, acts, "", fMt, mass
    if isinstance(spec, NutrunnerSpec):
        hb = L - 0.03
        body = (f'<geom type="cylinder" size="0.032 {hb / 2:.5g}" pos="0 0 {hb / 2:.5g}" rgba="0.7 0.45 0.1 1" '
                f'{_c("tool")} mass="{0.85 * mass:.5g}"/>')
        r_sock = 0.5 * spec.socket_range_m[1] + 0.004
        body += (f'<body name="{a}/spindle" pos="0 0 {hb:.5g}">'
                 f'<joint name="{a}/spindle" type="hinge" axis="0 0 -1" armature="0.0008" damping="0.002"/>'
                 f'<geom name="{a}/socket_body" type="cylinder" size="{r_sock:.5g} 0.013" pos="0 0 0.013" '
                 f'rgba="0.6 0.6 0.65 1" contype="0" conaffinity="0" mass="{0.1 * mass:.5g}"/>'
                 f'<geom name="{a}/socket_face" type="cylinder" size="{r_sock:.5g} 0.002" pos="0 0 0.028" '
                 f'rgba="0.4 0.4 0.45 0" {_c("tool")} mass="0.01" friction="0.6" solref="0.035 1"/>'
                 f'<geom name="{a}/socket_seat" type="box" size="{0.5 * spec.socket_range_m[0]:.5g} '
                 f'{0.5 * spec.socket_range_m[0]:.5g} 0.001" pos="0 0 0.025" rgba="0.3 0.3 0.3 0" {_c("seat")} '
                 'mass="0.001" solref="0.035 1"/>'
                 f'<site name="{a}/socket" pos="0 0 0.03" size="0.003"/>'
                 f'</body>')
        acts = (f'<motor name="{a}/spindle_motor" joint="{a}/spindle" ctrlrange="{-spec.motor_torque_nm:.5g} '
                f'{spec.motor_torque_nm:.5g}" ctrllimited="true"/>')
        return ft + tcp + cam + body, acts, "", fMt, mass
    if isinstance(spec, CutterSpec):
        body = (f'<geom type="cylinder" size="0.03 {(L - 0.04) / 2:.5g}" pos="0 0 {(L - 0.04) / 2:.5g}" '
                f'rgba="0.3 0.5 0.3 1" {_c("tool")} mass="{0.8 * mass:.5g}"/>'
                f'<geom name="{a}/blade" type="capsule" fromto="0 0 {L - 0.04:.5g} 0 0 {L - 0.003:.5g}" size="0.003" '
                f'rgba="0.85 0.85 0.9 1" {_c("tool")} mass="{0.2 * mass:.5g}" friction="0.2 0.005 0.0001" '
                'priority="1" solref="0.02 1"/>')  # a spinning disc drags little: its friction wins (priority)
        return ft + tcp + cam + body, "", "", fMt, mass
    raise TypeError(f"unsupported tool {type(spec).__name__}")


# ---------------------------------------------------------------------------------------------------------
# the scene
# ---------------------------------------------------------------------------------------------------------
def arm_chain(arm: ArmSpec) -> SerialChain:
    """The arm's kinematic chain mounted at its base pose (home configuration from the set-up if given)."""
    from dataclasses import replace

    robot = get_robot(arm.robot).with_base(arm.base.matrix())
    if arm.q_home is not None:
        robot = replace(robot, q_home=np.asarray(arm.q_home, dtype=float))
    return robot


def build_scene(pack: PackModel, setup: SetupSpec, state: CellState | None = None,
                active: list[str] | tuple[str, ...] = (), pretty: bool = False,
                video_size: tuple[int, int] = (640, 480)) -> SceneInfo:
    """MJCF of the cell (see the module docstring). ``active`` names pack items that become dynamic."""
    state = state or CellState()
    for a in active:
        pack.get(a)  # KeyError with a hint for an unknown id
    wMp = setup.wMp()
    act_comp = [a for a in active if a in pack.components and a not in state.removed]
    act_fast = [a for a in active if a in pack.fasteners and a not in state.removed]
    act_comp += [c for c in state.relocated if c not in act_comp]
    meshes: dict[str, str] = {}
    static: list[str] = []
    dynamic: list[str] = []
    equality: list[str] = []
    excludes: list[str] = []
    # ---- pack: static geometry ------------------------------------------------------------------------------
    hidden_types = {"cell"}
    for c in pack.components.values():
        if c.id in state.removed or c.id in act_comp:
            continue
        if c.type in hidden_types and f"{c.parent}.cover" not in state.removed:
            continue  # cells are inside their module until its cover is off
        if c.type == "module_cover" and (c.parent in act_comp or c.parent in state.removed):
            continue  # travels with its module (drawn as part of it)
        for k, b in enumerate(c.boxes):
            static.append(_box_geom(f"{c.id}#{k}", b, COLORS.get(c.type, "0.6 0.6 0.6 1"), "env"))
    for f in pack.fasteners.values():
        if f.id in state.removed or f.id in act_fast or f.holds in state.removed:
            continue
        if f.holds in act_comp:
            continue  # it is fastened to a moving part: drawn on it below
        if f.threaded:
            meshes[_mesh_name(f)] = _mesh_xml(f)
        static += _fastener_geoms(f, "env", f.pMf(), f.id, fixed=True)
    # ---- pack: dynamic components ---------------------------------------------------------------------------
    for cid in act_comp:
        c = pack.components[cid]
        pMo = c.pMo()
        wMo = state.relocated.get(cid, wMp @ pMo)
        oMp = np.linalg.inv(pMo)
        geoms = [_box_geom(f"{cid}#{k}", _shrunk(b), COLORS.get(c.type, "0.6 0.6 0.6 1"), "part", oMp,
                           f'mass="{c.mass_kg * b.volume / sum(x.volume for x in c.boxes):.6g}" friction="0.9"')
                 for k, b in enumerate(c.boxes)]
        for f_id in c.fasteners:
            f = pack.fasteners[f_id]
            if f_id in state.removed or f_id in act_fast:
                continue
            if f.threaded:
                meshes[_mesh_name(f)] = _mesh_xml(f)
            geoms += _fastener_geoms(f, "part", oMp @ f.pMf(), f_id, massless=True, fixed=True)
        dynamic.append(f'<body name="{cid}" pos="{_pos(wMo[:3, 3])}" quat="{_quat(wMo[:3, :3])}">'
                       f'<freejoint name="{cid}:free"/>{"".join(geoms)}</body>')
        for arm in setup.arms:  # what the vacuum holds, while it holds (the runtime checks the holding force)
            if isinstance(arm.tool_spec(), SuctionSpec):
                equality.append(f'<weld name="{cid}:vacuum:{arm.id}" body1="{arm.id}/flange" body2="{cid}" '
                                'active="false" solref="0.004 1"/>')
        if cid not in state.relocated:  # held in place while fastened or glued; the runtime activates it
            equality.append(f'<weld name="{cid}:held" body1="{cid}" body2="pack" active="false" '
                            'solref="0.004 1"/>')
    # ---- pack: dynamic fasteners (threaded joints) ------------------------------------------------------------
    for fid in act_fast:
        f = pack.fasteners[fid]
        if not f.threaded:
            raise ValueError(f"{fid} is a {f.kind}: only threaded fasteners can be simulated as threaded joints")
        meshes[_mesh_name(f)] = _mesh_xml(f)
        pMf = f.pMf()
        wMf = wMp @ pMf
        # the fastener in its thread: a body of the pack on a slide and a hinge (its real geometry and mass)
        static.append(f'<body name="{fid}:carrier" pos="{_pos(pMf[:3, 3])}" quat="{_quat(pMf[:3, :3])}">'
                      f'<joint name="{fid}:slide" type="slide" axis="0 0 1" armature="{THREAD_AXIAL_INERTIA}" '
                      f'damping="0.5" range="-0.002 {f.engaged_length_m + 0.01:.5g}"/>'
                      f'<joint name="{fid}:turn" type="hinge" axis="0 0 1" armature="0.0002" damping="0.001"/>'
                      f'{"".join(_fastener_geoms(f, "part", None, fid))}</body>')
        # the same fastener once out of its thread: a free body, parked (invisible, not colliding) on the carrier
        free = [g.replace(f'name="{fid}:', f'name="{fid}:free_') for g in _fastener_geoms(f, "none", None, fid)]
        free = [g.replace('rgba="', 'rgba="0 0 0 0" data-rgba="') for g in free]
        free = [re.sub(r' data-rgba="[^"]*"', "", g) for g in free]
        dynamic.append(f'<body name="{fid}" pos="{_pos(wMf[:3, 3])}" quat="{_quat(wMf[:3, :3])}">'
                       f'<freejoint name="{fid}:free"/>{"".join(free)}</body>')
        k = f.pitch_m / (2 * math.pi)
        equality += [
            f'<joint name="{fid}:thread" joint1="{fid}:slide" joint2="{fid}:turn" polycoef="0 {k:.9g} 0 0 0" '
            f'solref="{THREAD_SOLREF}"/>',
            f'<joint name="{fid}:lock" joint1="{fid}:turn" polycoef="0 0 0 0 0" solref="0.004 1"/>',
            f'<weld name="{fid}:park" body1="{fid}" body2="{fid}:carrier" solref="0.004 1"/>',
        ]
        excludes.append(f'<exclude body1="pack" body2="{fid}"/>')
        for arm in setup.arms:
            if isinstance(arm.tool_spec(), NutrunnerSpec):
                a = arm.id
                equality += [
                    f'<joint name="{fid}:spin:{a}" joint1="{fid}:turn" joint2="{a}/spindle" polycoef="0 1 0 0 0" '
                    'active="false" solref="0.004 1"/>',
                    # the seated socket on the head: compliant (the socket's clearance, the tool housing), so a
                    # socket that drops over the head while moving stops without an impulse spike
                    f'<connect name="{fid}:seat:{a}" body1="{a}/flange" body2="{fid}:carrier" anchor="0 0 0" '
                    'active="false" solref="0.02 1"/>',
                    f'<connect name="{fid}:seat2:{a}" body1="{a}/flange" body2="{fid}:carrier" anchor="0 0 0" '
                    'active="false" solref="0.02 1"/>',
                    f'<weld name="{fid}:magnet:{a}" body1="{a}/spindle" body2="{fid}" active="false" '
                    'solref="0.004 1"/>',
                ]
    # ---- cell furniture ---------------------------------------------------------------------------------------
    furniture = [f'<geom name="floor" type="plane" size="6 6 0.1" pos="0 0 0" rgba="0.62 0.62 0.6 1" {_c("env")}/>']
    px, py, pz = setup.platform_size_m
    furniture.append(f'<geom name="platform" type="box" size="{px / 2:.4g} {py / 2:.4g} {pz / 2:.4g}" '
                     f'pos="{_pos(wMp[:3, 3] - np.array([0, 0, pz / 2]))}" rgba="0.3 0.32 0.35 1" {_c("env")}/>')
    for arm in setup.arms:  # a pedestal under every base that stands above the floor or the platform
        pb = arm.base.matrix()[:3, 3]
        on_platform = abs(pb[0] - wMp[0, 3]) <= px / 2 and abs(pb[1] - wMp[1, 3]) <= py / 2
        bottom = wMp[2, 3] if on_platform else 0.0
        h = pb[2] - 0.002 - bottom
        if h > 0.01:
            furniture.append(f'<geom name="pedestal:{arm.id}" type="cylinder" size="0.11 {h / 2:.4g}" '
                             f'pos="{pb[0]:.4g} {pb[1]:.4g} {bottom + h / 2:.4g}" rgba="0.25 0.25 0.28 1" '
                             f'{_c("env")}/>')
    sensors: list[str] = []
    bins = []
    for b in setup.bins:
        T = b.pose.matrix()
        sx, sy, sz = b.size_m
        w = b.wall_m
        col = {"reuse": "0.2 0.6 0.25 1", "second_life": "0.2 0.4 0.8 1", "recycle": "0.85 0.6 0.1 1",
               "waste": "0.35 0.35 0.35 1"}[b.category]
        walls = [((sx / 2 + w / 2, 0, sz / 2), (w / 2, sy / 2 + w, sz / 2)),
                 ((-sx / 2 - w / 2, 0, sz / 2), (w / 2, sy / 2 + w, sz / 2)),
                 ((0, sy / 2 + w / 2, sz / 2), (sx / 2, w / 2, sz / 2)),
                 ((0, -sy / 2 - w / 2, sz / 2), (sx / 2, w / 2, sz / 2))]
        wall_xml = "".join(f'<geom type="box" size="{_pos(np.array(s))}" pos="{_pos(np.array(p))}" rgba="{col}" '
                           f'{_c("env")}/>' for p, s in walls)
        fl = 0.03  # a thick floor: a falling fastener must not tunnel through it in one step
        furniture.append(f'<body name="bin:{b.id}" pos="{_pos(T[:3, 3])}" quat="{_quat(T[:3, :3])}">{wall_xml}'
                         f'<body name="bin:{b.id}:floor" pos="0 0 {fl / 2:.4g}"><site name="bin:{b.id}:scale"/>'
                         f'<geom name="bin:{b.id}:floor" type="box" size="{sx / 2:.4g} {sy / 2:.4g} {fl / 2:.4g}" '
                         f'rgba="{col}" {_c("env")} mass="1"/></body></body>')
        sensors.append(f'<force name="bin:{b.id}:scale" site="bin:{b.id}:scale"/>')
        bins.append(b.id)
    for name, fx in list(setup.fixtures.items()) + ([("test_bed", setup.test_bed)] if setup.test_bed else []):
        T = fx.pose.matrix()
        sx, sy, sz = fx.size_m
        col = "0.8 0.75 0.3 1" if name == "test_bed" else "0.55 0.5 0.45 1"
        ped = ""
        if fx.height_m > 0:
            ped = (f'<geom type="box" size="{0.35 * sx:.4g} {0.35 * sy:.4g} {fx.height_m / 2:.4g}" '
                   f'pos="0 0 {-sz - fx.height_m / 2:.4g}" rgba="0.3 0.3 0.3 1" {_c("env")}/>')
        furniture.append(f'<body name="fixture:{name}" pos="{_pos(T[:3, 3])}" quat="{_quat(T[:3, :3])}">'
                         f'<site name="fixture:{name}:scale" pos="0 0 0"/>'
                         f'<geom name="fixture:{name}" type="box" size="{sx / 2:.4g} {sy / 2:.4g} {sz / 2:.4g}" '
                         f'pos="0 0 {-sz / 2:.4g}" rgba="{col}" {_c("env")} mass="1"/>{ped}</body>')
        sensors.append(f'<force name="fixture:{name}:scale" site="fixture:{name}:scale"/>')
    cams = []
    for c in setup.cameras:
        T = c.wMc()
        cams.append(f'<camera name="cam:{c.id}" pos="{_pos(T[:3, 3])}" quat="{_quat(T[:3, :3] @ MJ_FROM_CV)}" '
                    f'resolution="{c.width} {c.height}" sensorsize="{c.width * 1e-5:.6g} {c.height * 1e-5:.6g}" '
                    f'focalpixel="{c.px:.6g} {c.py:.6g}" principalpixel="0 0"/>')
    # ---- arms ---------------------------------------------------------------------------------------------------
    arm_xml, actuators = [], []
    robots, fMts, tool_mass = {}, {}, {}
    for arm in setup.arms:
        robot = arm_chain(arm)
        tool, acts, eq, fMt, mass = _tool_xml(arm)
        arm_xml.append(chain_mjcf(robot, f"{arm.id}/", robot.base, tool, inertias=link_inertias(arm.robot, robot),
                                  armature=ARMATURE[arm.robot], damping=JOINT_DAMPING[arm.robot],
                                  contype=COLLIDE["arm"][0], conaffinity=COLLIDE["arm"][1],
                                  link_radius=0.05 if arm.robot != "panda" else 0.04))
        actuators.append(actuators_mjcf(robot, f"{arm.id}/") + acts)
        if eq:
            equality.append(eq)
        sensors.append(f'<force name="{arm.id}/force" site="{arm.id}/ft"/><torque name="{arm.id}/torque" '
                       f'site="{arm.id}/ft"/>')
        robots[arm.id], fMts[arm.id], tool_mass[arm.id] = robot, fMt, mass
    quality = "" if pretty else '<quality shadowsize="0" offsamples="0"/>'
    W, H = video_size
    mesh_xml = "".join(meshes.values())
    xml = f"""<mujoco model="visuomotor_cell_{pack.name}_{setup.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="10" noslip_iterations="0">
    <flag multiccd="enable"/></option>
  <size memory="64M"/>
  <default><geom solref="0.005 1"/></default>
  <visual>{quality}<global offwidth="{max(W, 640)}" offheight="{max(H, 480)}"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5"/></visual>
  <asset>{mesh_xml}</asset>
  <worldbody>
    <light pos="0.3 0 3" dir="0 0 -1" diffuse="0.5 0.5 0.5"/>
    {"".join(furniture)}
    {"".join(cams)}
    <body name="pack" pos="{_pos(wMp[:3, 3])}" quat="{_quat(wMp[:3, :3])}">{"".join(static)}</body>
    {"".join(dynamic)}
    {"".join(arm_xml)}
  </worldbody>
  <contact>{"".join(excludes)}</contact>
  <equality>{"".join(equality)}</equality>
  <actuator>{"".join(actuators)}</actuator>
  <sensor>{"".join(sensors)}</sensor>
</mujoco>"""
    return SceneInfo(xml=xml, active_components=act_comp, active_fasteners=act_fast,
                     arms={a.id: a for a in setup.arms}, robots=robots, fMt=fMts, tool_mass=tool_mass, wMp=wMp,
                     bins=bins)


def _shrunk(b: Box, by: float = 0.0006) -> Box:
    """A box 0.3 mm smaller on every side: a dynamic part starts clear of its static neighbours."""
    return Box(b.center, b.R, np.maximum(b.size - by, 0.5 * b.size))


def _mesh_xml(f: Fastener) -> str:
    V = hex_vertices(f.across_flats_m, f.head_height_m)
    return f'<mesh name="{_mesh_name(f)}" vertex="{" ".join(f"{v:.6g}" for v in V.ravel())}"/>'


def component_keypoints(c: Component, wRo: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Model points the eye-in-hand camera tracks on a component: the four corners of its top face, in the
    top face's own frame ``k`` (origin at the face centre, z = the face's outward normal, so the points are planar
    at z = 0 as pose estimation wants them), and the pose ``oMk`` of that frame in the component frame
    (:meth:`Component.pMo`). "Top" is the face whose normal points most upwards with the component oriented as
    ``wRo`` (its rotation in the cell; default: as it sits in the pack)."""
    b = c.boxes[0]
    R = b.R if wRo is None else np.asarray(wRo)  # component-frame axes = first box's axes
    kz = int(np.argmax(np.abs(R[2])))  # box axis closest to vertical
    sgn = 1.0 if R[2, kz] > 0 else -1.0
    i, j = [a for a in range(3) if a != kz]
    oMk = np.eye(4)
    x, y, z = np.eye(3)[i], np.eye(3)[j], sgn * np.eye(3)[kz]
    if np.dot(np.cross(x, y), z) < 0:
        y = -y
    oMk[:3, :3] = np.column_stack([x, y, z])
    oMk[:3, 3] = 0.5 * b.size[kz] * z
    hi, hj = 0.5 * b.size[i], 0.5 * b.size[j]
    P = np.array([[-hi, -hj, 0.0], [hi, -hj, 0.0], [hi, hj, 0.0], [-hi, hj, 0.0]])
    return P, oMk


def fastener_keypoints(f: Fastener) -> tuple[FloatArray, FloatArray]:
    """The six top corners of a hexagon head in the fastener frame (:meth:`Fastener.pMf`, already planar)."""
    return hex_corners_top(f.across_flats_m), np.eye(4)
