"""Teleoperation: devices, the two mappings' maths, the force guard, a session in the cell, a simulated-operator
task end to end with its recording."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.spatial import rotation_from_thetau, thetau_from_rotation
from visuomotor.teleop.devices import (
    DeviceError,
    DeviceState,
    GamepadDevice,
    HapticDevice,
    KeyboardDevice,
    SpaceMouseDevice,
    make_device,
)
from visuomotor.teleop.mappings import (
    CartesianDeltaMapper,
    JointMirrorMapper,
    MappingError,
    cap_spring_force,
    make_mapping,
)

vec3 = st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3).map(np.array)
rotvec = st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3).map(np.array)


def _pose(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_from_thetau(r)
    T[:3, 3] = p
    return T


# ---------------------------------------------------------------------------------------------- Cartesian mapping
@settings(max_examples=60, deadline=None)
@given(dp=vec3, dr=rotvec, r_sm=rotvec, k_p=st.floats(0.5, 5.0), k_r=st.floats(0.2, 2.0), p0=vec3, r0=rotvec)
def test_cartesian_delta_maps_displacement_and_rotation(dp, dr, r_sm, k_p, k_r, p0, r0) -> None:
    R_sm = rotation_from_thetau(r_sm)
    m = CartesianDeltaMapper(R_sm=R_sm, pos_scale=k_p, rot_scale=k_r)
    A = _pose(p0, r0)  # master pose when the clutch closes
    S = _pose(np.array([0.5, 0.1, 0.4]), np.array([np.pi, 0.0, 0.0]))  # slave reference then
    held = {"clutch": True}
    assert np.allclose(m.reference(DeviceState("pose", 0.0, pose=A, buttons=held), S, 0.01), S)  # no jump
    B = A.copy()
    B[:3, 3] += dp
    B[:3, :3] = rotation_from_thetau(dr) @ A[:3, :3]
    T = m.reference(DeviceState("pose", 0.01, pose=B, buttons=held), S, 0.01)
    assert np.allclose(T[:3, 3] - S[:3, 3], k_p * R_sm @ dp, atol=1e-12)
    # the slave turns about the master's axis seen in slave axes, by k_r times the angle
    assert np.allclose(thetau_from_rotation(T[:3, :3] @ S[:3, :3].T), k_r * R_sm @ dr, atol=1e-9)
    # master_delta_for inverts the translation part
    assert np.allclose(m.master_delta_for(k_p * R_sm @ dp), dp)


def test_clutch_release_freezes_and_reclutch_does_not_jump() -> None:
    m = CartesianDeltaMapper(pos_scale=2.0)
    S = np.eye(4)
    A = np.eye(4)
    T1 = m.reference(DeviceState("pose", 0, pose=A, buttons={"clutch": True}), S, 0.01)
    B = A.copy()
    B[:3, 3] = [0.01, 0.0, 0.0]
    T1 = m.reference(DeviceState("pose", 0, pose=B, buttons={"clutch": True}), T1, 0.01)
    assert np.isclose(T1[0, 3], 0.02)
    # released: the stylus goes back, the slave stays
    T2 = m.reference(DeviceState("pose", 0, pose=A, buttons={"clutch": False}), T1, 0.01)
    assert np.allclose(T2, T1)
    # clutched again at the centre: no jump, then moving again adds to where the slave is
    T3 = m.reference(DeviceState("pose", 0, pose=A, buttons={"clutch": True}), T2, 0.01)
    assert np.allclose(T3, T1)
    T4 = m.reference(DeviceState("pose", 0, pose=B, buttons={"clutch": True}), T3, 0.01)
    assert np.isclose(T4[0, 3], 0.04)


def test_twist_devices_integrate_in_slave_axes() -> None:
    R = rotation_from_thetau([0, 0, np.pi / 2])
    m = CartesianDeltaMapper(R_sm=R, pos_scale=1.0)
    v = np.array([0.1, 0, 0, 0, 0, 0.2])
    T = m.reference(DeviceState("twist", 0, twist=v, buttons={"clutch": True}), np.eye(4), 0.5)
    assert np.allclose(T[:3, 3], [0.0, 0.05, 0.0], atol=1e-12)
    assert np.allclose(thetau_from_rotation(T[:3, :3]), [0, 0, 0.1])
    T0 = m.reference(DeviceState("twist", 0, twist=v, buttons={"clutch": False}), np.eye(4), 0.5)
    assert np.allclose(T0, np.eye(4))


@pytest.mark.parametrize("preset,gain", [("thesis", 0.1), ("as_coded", 5e-4)])
def test_force_feedback_scaling_and_clip(preset: str, gain: float) -> None:
    R = rotation_from_thetau([0.3, -0.2, 0.9])
    m = CartesianDeltaMapper(R_sm=R, force_gain=preset)
    f = np.array([2.0, -1.0, 10.0])  # small: under the clip
    assert np.allclose(m.feedback(f), gain * R.T @ f)
    big = np.array([0.0, 0.0, 300.0])
    fb = m.feedback(big)
    assert np.linalg.norm(fb) <= 3.3 + 1e-12
    if preset == "thesis":
        assert np.isclose(np.linalg.norm(fb), 3.3)  # 30 N at the hand clipped to the Omni's 3.3 N
        assert np.allclose(fb / np.linalg.norm(fb), R.T @ big / 300.0)


def test_mapping_validation() -> None:
    with pytest.raises(MappingError, match="rotation"):
        CartesianDeltaMapper(R_sm=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(MappingError, match="pos_scale"):
        CartesianDeltaMapper(pos_scale=0.0)
    with pytest.raises(MappingError, match="force preset"):
        CartesianDeltaMapper(force_gain="strong")
    with pytest.raises(MappingError, match="unknown mapping"):
        make_mapping("puppet")
    with pytest.raises(MappingError, match="joint device"):
        CartesianDeltaMapper().reference(DeviceState("joint", 0, q=np.zeros(7)), np.eye(4), 0.01)
    with pytest.raises(MappingError, match="needs 6 positive"):
        JointMirrorMapper(p_gains=np.ones(6))


# ------------------------------------------------------------------------------------------------ joint mirror
def test_joint_mirror_rate_limit_blend_and_deadman() -> None:
    m = JointMirrorMapper()
    q_f = np.zeros(7)
    far = np.full(7, 1.0)
    q_ref, qd = m.reference(DeviceState("joint", 0, q=far, buttons={"clutch": True}), q_f, 0.01)
    assert np.allclose(q_ref, m.dq_max_free * 0.01)  # free-space speed limits
    assert np.allclose(qd, m.dq_max_free)
    m2 = JointMirrorMapper()
    q_ref2, _ = m2.reference(DeviceState("joint", 0, q=far, buttons={"clutch": True}), q_f, 0.01, force_n=20.0)
    assert np.allclose(q_ref2, m2.dq_max_contact * 0.01)  # in contact: the lower limits
    held, qd0 = m.reference(DeviceState("joint", 0, q=far, buttons={"clutch": False}), q_f, 0.01)
    assert np.allclose(held, q_ref) and np.allclose(qd0, 0.0)  # dead-man released: the reference stays
    assert m.blend(0.0) == 0.0 and m.blend(100.0) == 1.0
    assert np.allclose(m.leader_damping(100.0), m.leader_d_contact)
    assert np.allclose(m.feedback(np.arange(7.0)), np.arange(7.0))  # 1:1


def test_cap_spring_force_caps_the_static_tcp_force() -> None:
    from visuomotor.robots import panda

    r = panda()
    q = np.array(r.q_home, dtype=float)
    J = r.jacobian(q)
    K = np.full(7, 600.0)
    q_ref = q + 0.05
    capped = cap_spring_force(J, K, q, q_ref, 20.0)
    f = np.linalg.lstsq(J[:3].T, K * (capped - q), rcond=None)[0]
    assert np.isclose(np.linalg.norm(f), 20.0)
    assert np.allclose((capped - q) / np.linalg.norm(capped - q), (q_ref - q) / np.linalg.norm(q_ref - q))
    small = q + 1e-5
    assert np.allclose(cap_spring_force(J, K, q, small, 20.0), small)


# ---------------------------------------------------------------------------------------------------- devices
def test_keyboard_gamepad_spacemouse_and_haptic() -> None:
    kb = KeyboardDevice(speed_m_s=0.05)
    kb.key_down("ArrowUp")
    kb.key_down("PageDown")
    s = kb.read(0.0)
    assert np.allclose(s.twist, [0.05, 0, -0.05, 0, 0, 0]) and s.pressed("clutch")
    kb.key_up("ArrowUp")
    kb.key_down(" ")
    kb.key_up(" ")
    assert kb.read(0.1).pressed("tool")
    kb.key_down("Enter")
    assert kb.read(0.2).pressed("done") and not kb.read(0.3).pressed("done")  # a one-shot event
    with pytest.raises(DeviceError, match="unmapped key"):
        kb.key_down("F13")
    gp = GamepadDevice(dead_zone=0.1)
    gp.update([0.05, -1.0, 0.0, 0.0], [False] * 17)
    assert np.allclose(gp.read(0).twist[:3], [gp.speed_m_s, 0.0, 0.0])  # left stick up = +x, x in dead zone
    with pytest.raises(DeviceError, match="axes"):
        gp.update([0.0, 2.0, 0.0, 0.0], [])
    sm = SpaceMouseDevice()
    sm.from_axes(np.array([1.0, 0, 0, 0, 0, -0.5]), (True, False))
    r = sm.read(0)
    assert np.allclose(r.twist, [sm.speed_m_s, 0, 0, 0, 0, -0.5 * sm.ang_speed_rad_s]) and r.pressed("tool")
    import importlib.util

    if importlib.util.find_spec("pyspacemouse") is None:
        with pytest.raises(DeviceError, match="pyspacemouse"):
            SpaceMouseDevice().open()
    h = HapticDevice()
    h.hand_pose = np.eye(4)
    h.hand_pose[:3, 3] = [1.0, 0.0, -1.0]  # far outside: the stylus stops at its walls
    assert np.allclose(h.read(0).pose[:3, 3], [0.08, 0.0, -0.035])
    assert np.isclose(np.linalg.norm(h.render_force(np.array([0.0, 0.0, 10.0]))), 3.3)
    with pytest.raises(DeviceError, match="finite"):
        h.render_force(np.array([np.nan, 0, 0]))
    with pytest.raises(DeviceError, match="unknown device"):
        make_device("joystick9000")


def test_leader_arm_moves_along_the_hand_force() -> None:
    from visuomotor.robots import panda
    from visuomotor.teleop.devices import LeaderArm

    lead = LeaderArm(chain=panda())
    p0 = lead.tcp()[0][:3, 3].copy()
    for _ in range(50):
        lead.guide(np.array([10.0, 0, 0, 0, 0, 0]), 0.002)
    d = lead.tcp()[0][:3, 3] - p0
    # a damped joint-space admittance: the hand does positive work and the TCP moves mostly along its force
    assert d[0] > 1e-3 and d[0] / np.linalg.norm(d) > 0.9
    with pytest.raises(DeviceError, match="kinematic chain"):
        LeaderArm()


# ----------------------------------------------------------------------------------------------- in the cell
def test_joint_mirror_follower_converges_to_the_leader() -> None:
    from visuomotor.teleop.session import SessionConfig, TeleopSession
    from visuomotor.teleop.tasks import TeleopTaskConfig, _arm_for, build_cell, make_master

    cfg = TeleopTaskConfig(task="unbolt", mapping="joint_mirror")
    cell, _, _ = build_cell(cfg)
    arm = _arm_for(cell, ("nutrunner",))
    dev, mp = make_master(cfg, cell, arm)
    s = TeleopSession(cell, arm.id, dev, mp, SessionConfig(record=False))
    dev.q = arm.mj.q + np.array([0.05, -0.05, 0.05, 0.05, -0.05, 0.05])
    err0 = np.abs(arm.mj.q - dev.q).max()
    for _ in range(150):
        s.tick()
    assert err0 > 0.04 and np.abs(arm.mj.q - dev.q).max() < 2e-3
    assert s.peak_force_n < 40.0


def test_simulated_operator_unbolts_through_the_haptic_mapping(tmp_path) -> None:
    """The whole chain: stylus → eq. 5.2 → slave impedance → socket engages, the bolt comes out and lands in
    the fasteners bin (the referee's verdict), force guard held, the episode recorded and read back."""
    from visuomotor.teleop.recording import load_lerobot, load_robomimic, save_lerobot, save_robomimic
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    r = run_teleop_task(TeleopTaskConfig(task="unbolt", mapping="cartesian", seed=0))
    assert r.success, r.summary()
    assert r.peak_force_n < 40.0
    assert r.clutches > 0 and r.submovements > 2  # it re-centred the stylus and corrected its aim
    assert r.phase_time_s["fine"] > 0 and r.phase_time_s["action"] > 0 and r.phase_time_s["place"] > 0
    ep = r.episode
    assert ep is not None and len(ep) > 100
    assert set(np.unique(ep.arrays["phase"])) >= {0, 1, 2, 3}
    assert ep.arrays["buttons"][:, 1].any()  # the tool button was pressed
    a = load_robomimic(save_robomimic(tmp_path / "demo.hdf5", [ep]))[0]
    b = load_lerobot(save_lerobot(tmp_path / "lerobot", [ep]))[0]
    assert a == ep and b == ep


def test_bad_task_and_mapping_names() -> None:
    from visuomotor.teleop.tasks import TeleopError, TeleopTaskConfig, run_teleop_task

    with pytest.raises(TeleopError, match="unknown teleoperation task"):
        run_teleop_task(TeleopTaskConfig(task="juggle"))
    with pytest.raises(TeleopError, match="unknown mapping"):
        run_teleop_task(TeleopTaskConfig(mapping="telepathy"))
    with pytest.raises(TeleopError, match="threaded fastener"):
        run_teleop_task(TeleopTaskConfig(task="unbolt", target="front_lh.m01"))
    with pytest.raises(TeleopError, match="remove_fastener needs a threaded fastener"):
        run_teleop_task(TeleopTaskConfig(task="remove_fastener", target="front_lh.m01"))
    with pytest.raises(TeleopError, match="cut needs a cover"):
        run_teleop_task(TeleopTaskConfig(task="cut", target="front_lh.m01"))
    with pytest.raises(TeleopError, match="standing_m must be below"):
        run_teleop_task(TeleopTaskConfig(task="remove_fastener", standing_m=0.02))


def test_cli_teleop_bad_input_exits_2(tmp_path, capsys) -> None:
    from visuomotor.cli import main

    assert main(["teleop", "--task", "juggle", "--out", str(tmp_path)]) == 2
    assert "unknown teleoperation task" in capsys.readouterr().err
    assert main(["teleop", "--mapping", "telepathy", "--out", str(tmp_path)]) == 2


def test_simulated_operator_sorts_a_module_through_the_leader_arm() -> None:
    """Joint mirroring end to end: the leader guided by the simulated hand, the follower at the physics rate, the
    cups sealed (the vacuum gauge), the module carried at the carrying height and released in its bin."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    r = run_teleop_task(TeleopTaskConfig(task="sort", mapping="joint_mirror", seed=0, record=False))
    assert r.success, r.summary()
    assert r.peak_force_n < 40.0 and r.clutches == 0  # a leader arm has no clutch cycles


def test_teleop_bench_aggregation_and_report(tmp_path) -> None:
    from visuomotor.bench.teleop import aggregate, smd, targets, trials
    from visuomotor.bench.teleop_report import write_report

    def rec(task, mapping, seed, target, ok, t, reason=None, peak=10.0):
        return {"id": f"{task}|{mapping}|{seed}|{target}", "task": task, "mapping": mapping, "seed": seed,
                "target": target, "status": "ok",
                "summary": {"success": ok, "reason": reason, "time_s": t, "peak_force_n": peak, "clutches": 1,
                            "phase_time_s": {"coarse": t / 4, "fine": t / 2, "action": t / 8, "place": t / 8},
                            "record_wall_s": 0.01, "tick_wall_s": 1.0}}

    recs = []
    for s in range(3):
        recs += [rec("cover removal", "cartesian", s, "front_rh.bus_bar_cover", True, 100.0 + 10 * s)]
        recs += [rec("cover removal", "joint_mirror", s, "front_rh.bus_bar_cover", s != 2, 60.0 + 5 * s,
                     None if s != 2 else "force_limit", 50.0 if s == 2 else 8.0)]
    tr = trials(recs, quick=True)
    assert len(tr) == 6 and sum(t["success"] for t in tr) == 5
    rows = aggregate(tr)
    jm = next(r for r in rows if r["task"] == "cover removal" and r["mapping"] == "joint_mirror")
    assert jm["success"]["k"] == 2 and jm["failure_causes"] == {"force_limit": 1} and jm["trials_over_40n"] == 1
    assert np.isclose(jm["phase_share"]["fine"], 0.5)
    assert np.isclose(jm["smd_cartesian_vs_joint"], smd([100.0, 110.0, 120.0], [60.0, 65.0]))
    tg = {t["target"][:20]: t for t in targets(rows, tr)}
    assert tg["a zero-latency simul"]["passed"] is False  # a failed trial, and tasks without trials
    assert tg["force guard: no slav"]["passed"] is False
    assert tg["recording adds ≤ 5 %"]["passed"] is True
    res = {"quick": True, "seeds": 3, "workers": 1, "wall_s": 1.0, "crashed_items": 0, "rows": rows, "trials": tr,
           "targets": targets(rows, tr)}
    write_report(tmp_path, res)
    html = (tmp_path / "report.html").read_text()
    assert "simulated operator" in html and "MISS" in html and (tmp_path / "figures" / "table54.png").is_file()
    assert smd([1.0], [2.0, 3.0]) is None


def test_cli_bench_teleop_bad_seeds_exit_2(tmp_path) -> None:
    from visuomotor.cli import main

    assert main(["bench", "teleop", "--seeds", "0", "--out", str(tmp_path)]) == 2


def test_simulated_operator_unbolts_through_the_leader_arm() -> None:
    """Joint mirroring on the contact-rich task: the socket seats, the bolt comes out, the hand eases off, the
    bolt lands in the fasteners bin — faster than through the stylus (no clutching), as in the thesis."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    jm = run_teleop_task(TeleopTaskConfig(task="unbolt", mapping="joint_mirror", seed=0, record=False))
    assert jm.success, jm.summary()
    assert jm.peak_force_n < 40.0 and jm.phase_time_s["action"] > 0


def test_an_unthreaded_fastener_stands_in_its_hole_until_pulled_out() -> None:
    """What an unbolting without a magnet leaves: the fastener out of its thread, standing proud of its seat; the
    hole's friction holds its weight; a pull draws it out, and once out by the engaged length it is released."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, build_cell

    cell, target, _ = build_cell(TeleopTaskConfig(task="remove_fastener", standing_m=0.005))
    th = cell.threads[target]
    assert th.state == "unthreaded" and np.isclose(th.travel(cell.data), 0.005)
    with pytest.raises(ValueError, match="standing_m must be in"):
        th.unthread(cell, th.engaged_length + 0.001)
    cell.settle(0.5)
    assert th.state == "unthreaded" and abs(th.travel(cell.data) - 0.005) < 0.001  # it does not drop back
    axis = cell.data.xmat[th.body].reshape(3, 3)[:, 2]
    cell.data.xfrc_applied[th.body, :3] = 2.0 * axis  # 2 N out of the hole
    for _ in range(500):
        cell.step(1)
        if th.state == "released":
            break
    cell.data.xfrc_applied[th.body, :3] = 0.0
    assert th.state == "released"


def test_simulated_operator_removes_a_loose_bolt_with_the_gripper() -> None:
    """Thesis "removing fasteners": fingers across the head's flats, pulled out, carried to the fasteners bin and
    dropped there (the referee's verdict), under the 40 N guard."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    r = run_teleop_task(TeleopTaskConfig(task="remove_fastener", mapping="cartesian", seed=1, record=False))
    assert r.success, r.summary()
    assert r.peak_force_n < 40.0 and r.phase_time_s["place"] > 0


def test_simulated_operator_cuts_along_the_marked_path() -> None:
    """The cutter pressed into its force band and led along the line; the referee judges the blade's logged
    contacts. Through the author's coded feedback gain (5e-4 per component) the operator feels almost nothing of the
    cutting force and leaves parts of the path uncut (the thesis' "shallow, incomplete cutting")."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, run_teleop_task

    r = run_teleop_task(TeleopTaskConfig(task="cut", mapping="cartesian", seed=1, record=False))
    assert r.success, r.summary()
    assert r.peak_force_n < 40.0 and r.phase_time_s["action"] > 10.0  # ~0.25 m at the cutter's 20 mm/s
    bad = run_teleop_task(TeleopTaskConfig(task="cut", mapping="cartesian", seed=1, record=False,
                                           force_preset="as_coded"))
    assert not bad.success and bad.reason == "cut_incomplete", bad.summary()


def _arm_at(base_xy: tuple[float, float]) -> Any:
    from types import SimpleNamespace

    base = np.eye(4)
    base[:2, 3] = base_xy
    return SimpleNamespace(mj=SimpleNamespace(robot=SimpleNamespace(base=base)))


def _at(x: float, y: float, z: float = 0.5) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def test_steer_around_base_swings_round_the_side_with_the_least_net_turn() -> None:
    """A reach straight through the base axis gets waypoints on an arc at least ``min_r`` out; of the two sides,
    the one after which the base has turned least over the whole task (the wrist does not wind up); a reach that
    stays clear of the axis is left alone."""
    from visuomotor.teleop.operator import Button, Reach
    from visuomotor.teleop.tasks import steer_around_base

    arm = _arm_at((0.2, -0.1))
    b = np.array([0.2, -0.1])
    # start east of the base, then west (through the axis), then south: round the north side the base turns
    # +180° then +90° (net 270°); round the south side -180° then +90° (net -90°): the south side wins
    stages = [Reach(_at(0.2 - 0.8, -0.1 + 0.01), 0.01, 0.1), Button(True, 0.5), Reach(_at(0.2, -0.1 - 0.8), 0.01, 0.1)]
    out = steer_around_base(stages, arm, _at(0.2 + 0.8, -0.1))
    wps = [s for s in out if isinstance(s, Reach) and not any(s is t for t in stages)]
    assert len(wps) >= 3
    pts = [_at(1.0, -0.1)[:2, 3]] + [s.goal[:2, 3] for s in out if isinstance(s, Reach)]
    for s in wps:
        r = float(np.linalg.norm(s.goal[:2, 3] - b))
        assert r >= 0.4 - 1e-9 and s.goal[1, 3] < -0.1  # out on the arc, round the south side
    for p, q in zip(pts[:-1], pts[1:]):  # no leg of the new path passes near the axis
        a, d = p - b, q - p
        u = float(np.clip(-a @ d / (d @ d), 0, 1))
        assert float(np.linalg.norm(a + u * d)) > 0.35
    assert [s for s in out if any(s is t for t in stages)] == stages  # the task's own stages kept, in order
    # clear of the axis: unchanged
    clear = [Reach(_at(0.2, -0.1 + 0.8), 0.01, 0.1)]
    kept = steer_around_base(clear, arm, _at(1.0, -0.1))
    assert len(kept) == 1 and kept[0] is clear[0]


def test_hand_over_brings_a_parked_arm_to_its_working_posture() -> None:
    """Set-up 1's iiwa parks turned away from the pack; before a teleoperated task the cell moves it (along a
    collision-checked path) to its working posture, and not again once there."""
    from visuomotor.teleop.tasks import TeleopTaskConfig, _arm_for, build_cell, hand_over

    cell, _, _ = build_cell(TeleopTaskConfig(task="remove_fastener", mapping="cartesian", seed=0, record=False))
    arm = _arm_for(cell, ("gripper",))
    assert arm.q_work is not None and abs(arm.mj.q[0] - arm.q_work[0]) > 2.0
    dt, failed = hand_over(cell, arm)
    assert failed is None and dt > 1.0
    assert np.abs(arm.mj.q - arm.q_work).max() < 0.05
    assert hand_over(cell, arm) == (0.0, None)


def test_bellows_seal_cups_that_a_slightly_tilted_tool_holds_off_the_face() -> None:
    """Rigid cup geoms on a tool tilted by 1.5°: the low cups touch the module, the high ones stand ~1.5 mm off.
    With the bellows' 2 mm stroke all cups seal; without it only the touching ones do."""
    import mujoco

    from visuomotor.disassembly.motion import ik_tcp
    from visuomotor.teleop.tasks import TeleopTaskConfig, _arm_for, _part_pose, _top_point, build_cell

    cell, target, _ = build_cell(TeleopTaskConfig(task="sort", mapping="cartesian", seed=0, record=False))
    arm = _arm_for(cell, ("suction",))
    c = cell.pack.components[target]
    top = _top_point(cell, c, _part_pose(cell, target))
    wMt = np.eye(4)
    wMt[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ rotation_from_thetau(np.array([np.radians(1.5), 0.0, 0.0]))
    wMt[:3, 3] = top + np.array([0.0, 0.0, 0.0006])  # cups ±35 mm off the tilt axis: −0.3 mm and +1.5 mm
    q = ik_tcp(arm, wMt)
    assert q is not None
    arm.mj.set_q(q)
    mujoco.mj_forward(cell.model, cell.data)
    tool = arm.tool
    tool.update_seals(cell)
    assert sum(tool.sealed) == 4 and {cell.model.body(b).name for b in tool.seal_body} == {target}
    tool.spec = tool.spec.model_copy(update={"bellows_stroke_m": 0.0})
    tool.update_seals(cell)
    assert 1 <= sum(tool.sealed) <= 2
