"""Unit models of the disassembly cell: threads, tools, the test bed and sorting policy, and set-up files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from visuomotor.disassembly.electrical import Measurement, ModuleState, SortingPolicy, TestBed, cell_ocv
from visuomotor.disassembly.pack import PackError
from visuomotor.disassembly.setups import SETUP_DIR, available_setups, load_setup, look_at
from visuomotor.disassembly.threads import ISO_METRIC, ThreadedJoint, thread, travel, turns_to_release
from visuomotor.disassembly.tools import (
    G,
    TOOLS,
    CutterSpec,
    NutrunnerSpec,
    ParallelGripperSpec,
    SuctionSpec,
    friction_grip_capacity,
    suction_holding_force,
)

SIZES = sorted(ISO_METRIC, key=lambda s: ISO_METRIC[s]["diameter"])


# ==================================================================================================================
# threads
# ==================================================================================================================
def test_iso_table_is_monotonic() -> None:
    d = [ISO_METRIC[s]["diameter"] for s in SIZES]
    assert SIZES == ["M4", "M5", "M6", "M8", "M10", "M12"]
    for key in ("pitch", "across_flats", "head_height", "nut_height", "tightening_torque"):
        v = [ISO_METRIC[s][key] for s in SIZES]
        assert all(b > a for a, b in zip(v, v[1:])), key
    assert all(ISO_METRIC[s]["across_flats"] > ISO_METRIC[s]["diameter"] for s in SIZES)
    assert d == sorted(d)
    # a few values of ISO 261 / ISO 4017
    assert thread("M6")["pitch"] == pytest.approx(0.001)
    assert thread("M8")["pitch"] == pytest.approx(0.00125)
    assert thread("M10")["across_flats"] == pytest.approx(0.016)


def test_unknown_thread_lists_sizes() -> None:
    with pytest.raises(ValueError, match=r"unknown thread 'M7'.*M4, M5, M6, M8, M10, M12"):
        thread("M7")


@given(size=st.sampled_from(SIZES), turns=st.floats(0.0, 50.0))
def test_turns_times_pitch_is_travel(size: str, turns: float) -> None:
    p = thread(size)["pitch"]
    assert travel(2 * math.pi * turns, p) == pytest.approx(turns * p, rel=1e-12, abs=1e-15)


@given(size=st.sampled_from(SIZES), engaged=st.floats(0.0, 0.1))
def test_turns_to_release_inverts_travel(size: str, engaged: float) -> None:
    p = thread(size)["pitch"]
    n = turns_to_release(engaged, p)
    assert n * p == pytest.approx(engaged, rel=1e-12, abs=1e-15)
    assert travel(2 * math.pi * n, p) == pytest.approx(engaged, rel=1e-12, abs=1e-15)


def test_turns_to_release_values_and_errors() -> None:
    assert turns_to_release(0.008, thread("M6")["pitch"]) == pytest.approx(8.0)
    assert turns_to_release(0.016, thread("M8")["pitch"]) == pytest.approx(12.8)
    with pytest.raises(ValueError, match="pitch > 0"):
        turns_to_release(0.01, 0.0)
    with pytest.raises(ValueError, match="engaged length"):
        turns_to_release(-0.01, 0.001)


def _joint(size: str = "M6", engaged: float = 0.006, tb: float = 13.0, tr: float = 1.0, **kw: Any) -> ThreadedJoint:
    return ThreadedJoint(pitch=thread(size)["pitch"], engaged_length=engaged, breakaway_torque=tb, running_torque=tr,
                         **kw)


def test_joint_holds_below_breakaway() -> None:
    j = _joint()
    for _ in range(200):
        assert j.step(12.9, 1e-3) == 0.0
    assert j.state == "tight" and j.angle == 0.0 and j.travel == 0.0


def test_joint_breakaway_then_running_torque() -> None:
    j = _joint()
    I = 1e-2  # kg·m²: a socket and spindle
    w = j.step(13.5, 1e-3, I)  # beyond the breakaway torque: it starts to turn
    assert w > 0 and j.state == "loose" and j.moving
    # once loose, a torque far below the breakaway (but above the running torque) keeps it turning
    for _ in range(50):
        w = j.step(2.0, 1e-3, I)
    assert w > 0 and j.angle > 0 and j.state == "loose"
    # the net torque accelerates it: ω = (T − T_r) / I · t
    assert w == pytest.approx((13.5 - 1.0) / I * 1e-3 + 50 * (2.0 - 1.0) / I * 1e-3)
    # below the running torque friction stops it within a few steps, and it sticks
    for _ in range(2000):
        if j.step(0.5, 1e-3, I) == 0.0:
            break
    assert not j.moving
    a = j.angle
    # a restart needs the static torque (stiction × running), not the breakaway torque
    assert j.static_torque == pytest.approx(1.3 * 1.0)
    assert j.step(1.2, 1e-3, I) == 0.0 and j.angle == a
    assert j.step(1.5, 1e-3, I) > 0 and j.angle > a


def test_joint_releases_after_the_engaged_length() -> None:
    j = _joint(engaged=0.003)  # 3 turns of an M6
    n = 0
    while j.state != "released" and n < 200_000:
        j.step(14.0 if n == 0 else 1.5, 1e-4, inertia=1e-3)
        n += 1
    assert j.state == "released" and not j.moving
    assert j.travel >= j.engaged_length
    assert j.angle / (2 * math.pi) == pytest.approx(turns_to_release(0.003, 0.001), abs=0.05)
    assert j.step(100.0, 1e-3) == 0.0 and j.static_torque == 0.0
    # the history records the loosening angle, increasing
    angles = [a for a, _ in j.history]
    assert all(b >= a for a, b in zip(angles, angles[1:]))


@given(size=st.sampled_from(SIZES), tb=st.floats(1.0, 100.0), frac=st.floats(0.05, 0.5),
       applied=st.floats(0.0, 1.0))
def test_joint_never_moves_from_tight_below_breakaway(size: str, tb: float, frac: float, applied: float) -> None:
    j = _joint(size, 0.01, tb, frac * tb)
    for _ in range(20):
        j.step(applied * tb, 1e-3)
    assert j.state == "tight" and j.angle == 0.0


@given(size=st.sampled_from(SIZES), over=st.floats(1.01, 3.0))
def test_joint_travel_is_pitch_times_turns(size: str, over: float) -> None:
    j = _joint(size, 0.05, 10.0, 1.0)
    for _ in range(100):
        j.step(over * 10.0, 1e-3)
    assert j.angle > 0
    assert j.travel == pytest.approx(thread(size)["pitch"] * j.angle / (2 * math.pi))


def test_joint_validation() -> None:
    with pytest.raises(ValueError, match="running_torque"):
        _joint(tb=1.0, tr=2.0)
    with pytest.raises(ValueError, match="pitch must be finite and > 0"):
        ThreadedJoint(pitch=0.0, engaged_length=0.01, breakaway_torque=1.0, running_torque=0.1)
    with pytest.raises(ValueError, match="stiction_factor"):
        _joint(stiction_factor=0.5)


# ==================================================================================================================
# tools
# ==================================================================================================================
@given(vac=st.floats(1.0, 95.0), d=st.floats(0.01, 0.1), n=st.integers(1, 16), eta=st.floats(0.3, 1.0))
def test_suction_force_is_vacuum_times_cup_area(vac: float, d: float, n: int, eta: float) -> None:
    s = SuctionSpec(vacuum_kpa=vac, cup_diameter_m=d, n_cups=n, seal_efficiency=eta)
    area = n * math.pi * d**2 / 4
    assert s.cup_area_m2() == pytest.approx(area)
    assert s.holding_force_n() == pytest.approx(eta * vac * 1e3 * area)
    # proportional to the vacuum, to the number of cups and to the cup area
    assert s.holding_force_n(vac / 2) == pytest.approx(0.5 * s.holding_force_n())
    s2 = s.model_copy(update={"n_cups": 2 * n})
    assert s2.holding_force_n() == pytest.approx(2 * s.holding_force_n())
    s3 = s.model_copy(update={"cup_diameter_m": 2 * d})
    assert s3.holding_force_n() == pytest.approx(4 * s.holding_force_n())
    assert s.max_payload_kg() == pytest.approx(s.holding_force_n() / (s.safety_factor * G))


def test_vg10_and_epick_numbers() -> None:
    vg10, epick = TOOLS["vg10"], TOOLS["epick"]
    assert isinstance(vg10, SuctionSpec) and isinstance(epick, SuctionSpec)
    # 40 kPa on four 40 mm cups at 90 % seal: 181 N, 9.2 kg with a safety factor of 2
    assert vg10.holding_force_n() == pytest.approx(0.9 * 40e3 * 4 * math.pi * 0.02**2, rel=1e-9)
    assert vg10.holding_force_n() == pytest.approx(180.96, abs=0.01)
    assert vg10.max_payload_kg() == pytest.approx(9.22, abs=0.01)
    assert epick.max_payload_kg() < vg10.max_payload_kg()
    # a leak to a quarter of the vacuum drops a 3.8 kg Leaf module below the sizing rule
    assert vg10.max_payload_kg(10.0) < 3.8 < vg10.max_payload_kg()
    assert suction_holding_force(0.0, 0.04, 4) == 0.0


@pytest.mark.parametrize("args", [(-1.0, 0.04, 1, 1.0), (1e4, 0.0, 1, 1.0), (1e4, 0.04, 0, 1.0), (1e4, 0.04, 1, 1.5)])
def test_suction_force_rejects_bad_input(args: tuple[float, float, int, float]) -> None:
    with pytest.raises(ValueError, match="need vacuum"):
        suction_holding_force(*args)


@given(force=st.floats(0.0, 500.0), mu=st.floats(0.0, 2.0))
def test_friction_grip_capacity(force: float, mu: float) -> None:
    assert friction_grip_capacity(force, mu) == pytest.approx(mu * force)
    assert friction_grip_capacity(2 * force, mu) == pytest.approx(2 * friction_grip_capacity(force, mu))


def test_gripper_capacity() -> None:
    schunk, franka = TOOLS["schunk_gripper"], TOOLS["franka_hand"]
    assert isinstance(schunk, ParallelGripperSpec) and isinstance(franka, ParallelGripperSpec)
    assert schunk.capacity_n() == pytest.approx(0.8 * 40.0)
    assert franka.capacity_n() == pytest.approx(0.8 * 50.0)
    # the Schunk holds a 60 g bus bar with a large margin, not a 3.8 kg module
    assert schunk.capacity_n() > 10 * 0.06 * G
    assert schunk.capacity_n() < 3.8 * G
    assert ParallelGripperSpec(grasp_force_n=100, finger_friction=0.5).capacity_n() == pytest.approx(50.0)
    with pytest.raises(ValueError, match="grasp force"):
        friction_grip_capacity(-1.0, 0.5)
    with pytest.raises(ValidationError):
        ParallelGripperSpec(grasp_force_n=0.0)


def test_nutrunner_socket_range_and_torque() -> None:
    w = TOOLS["impact_wrench"]
    assert isinstance(w, NutrunnerSpec)
    assert all(w.fits(ISO_METRIC[s]["across_flats"]) for s in ("M4", "M6", "M8", "M10", "M12"))
    assert not w.fits(0.006) and not w.fits(0.024)
    assert w.max_torque_nm() == w.impact_torque_nm
    c = NutrunnerSpec(mode="continuous", motor_torque_nm=12.0)
    assert c.max_torque_nm() == 12.0
    # a continuous 12 N·m tool cannot break away a tightened M8 (25 N·m × 1.3), the impact wrench can
    breakaway = 1.3 * ISO_METRIC["M8"]["tightening_torque"]
    assert c.max_torque_nm() < breakaway < w.max_torque_nm()
    with pytest.raises(ValidationError, match="socket_range_m"):
        NutrunnerSpec(socket_range_m=(0.02, 0.01))
    with pytest.raises(ValidationError, match="force_band_n"):
        CutterSpec(force_band_n=(8.0, 4.0))


# ==================================================================================================================
# test bed and sorting policy
# ==================================================================================================================
def _m(ocv: float = 7.6, r: float = 0.003, soh: float = 0.85) -> Measurement:
    return Measurement(ocv_v=ocv, resistance_ohm=r, soh=soh, duration_s=3.0)


@pytest.mark.parametrize(("m", "expected"), [
    (_m(soh=0.92), "reuse"),
    (_m(soh=0.80), "reuse"),  # the threshold itself is reusable
    (_m(soh=0.7999), "second_life"),
    (_m(soh=0.65), "second_life"),
    (_m(soh=0.60), "second_life"),
    (_m(soh=0.55), "recycle"),
    (_m(ocv=5.9, soh=0.95), "recycle"),  # below 2 × 3.0 V: deeply discharged or shorted
    (_m(ocv=6.01, soh=0.95), "reuse"),
    (_m(r=0.0053, soh=0.95), "recycle"),  # beyond 2 × the new module's 2.6 mΩ
    (_m(r=0.0051, soh=0.95), "reuse"),
])
def test_sorting_policy(m: Measurement, expected: str) -> None:
    assert SortingPolicy().decide(m, series=2, r_new_ohm=0.0026) == expected


def test_sorting_policy_scales_with_series_and_thresholds() -> None:
    m = _m(ocv=7.6, soh=0.85)
    assert SortingPolicy().decide(m, series=2, r_new_ohm=0.0026) == "reuse"
    assert SortingPolicy().decide(m, series=3, r_new_ohm=0.0026) == "recycle"  # 7.6 V < 3 × 3.0 V
    assert SortingPolicy(reuse_soh=0.9).decide(m, 2, 0.0026) == "second_life"
    assert SortingPolicy(second_life_soh=0.9, reuse_soh=0.95).decide(m, 2, 0.0026) == "recycle"
    assert SortingPolicy(max_resistance_factor=1.0).decide(m, 2, 0.0026) == "recycle"


def test_test_bed_measures_with_its_noise() -> None:
    state = ModuleState(soc=0.4, ocv_v=2 * float(cell_ocv(0.4)), soh=0.81, capacity_ah=52.7, resistance_ohm=0.004,
                        defect=None)
    exact = TestBed(ocv_noise_v=0.0, resistance_noise=0.0, soh_noise=0.0, duration_s=5.0)
    m = exact.measure(state, np.random.default_rng(0))
    assert (m.ocv_v, m.resistance_ohm, m.soh, m.duration_s) == (state.ocv_v, state.resistance_ohm, state.soh, 5.0)
    bed = TestBed()
    a = bed.measure(state, np.random.default_rng(3))
    assert a == bed.measure(state, np.random.default_rng(3))  # seeded
    ms = [bed.measure(state, np.random.default_rng(k)) for k in range(400)]
    soh = np.array([x.soh for x in ms])
    r = np.array([x.resistance_ohm for x in ms])
    assert soh.std() == pytest.approx(bed.soh_noise, rel=0.2) and soh.mean() == pytest.approx(0.81, abs=0.005)
    assert (r / 0.004 - 1).std() == pytest.approx(bed.resistance_noise, rel=0.2)
    # a module on the reuse threshold is sorted either way by the measurement noise; a clear one is not
    policy = SortingPolicy()
    near = {policy.decide(x, 2, 0.0026) for x in ms}
    assert near == {"reuse", "second_life"}
    clear = ModuleState(soc=0.4, ocv_v=state.ocv_v, soh=0.95, capacity_ah=61.0, resistance_ohm=0.003, defect=None)
    assert {policy.decide(bed.measure(clear, np.random.default_rng(k)), 2, 0.0026) for k in range(50)} == {"reuse"}


def test_ocv_curve() -> None:
    assert cell_ocv(0.0) == pytest.approx(3.0) and cell_ocv(1.0) == pytest.approx(4.18)
    soc = np.linspace(0, 1, 101)
    assert np.all(np.diff(cell_ocv(soc)) > 0)


# ==================================================================================================================
# set-up files
# ==================================================================================================================
def _setup_raw(name: str = "setup1") -> dict[str, Any]:
    return yaml.safe_load((SETUP_DIR / f"{name}.yaml").read_text())


def _write(tmp_path: Path, data: dict[str, Any]) -> Path:
    p = tmp_path / "setup_bad.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


@pytest.mark.parametrize("name", ["setup1", "setup3"])
def test_shipped_setups_load(name: str) -> None:
    assert name in available_setups()
    s = load_setup(name)
    np.testing.assert_allclose(s.wMp()[:3, 3], s.pack_pose.pos_m)
    assert len({a.id for a in s.arms}) == len(s.arms) >= 3
    for a in s.arms:
        assert a.tool_spec().kind in ("gripper", "suction", "nutrunner", "cutter")
        if a.camera is not None:
            T = a.camera.tMc()
            np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    assert {b.category for b in s.bins} >= {"recycle", "waste"}


def test_setup1_has_the_three_tools() -> None:
    s = load_setup("setup1")
    assert [a.tool_spec().kind for a in s.arms_with("nutrunner")] == ["nutrunner"]
    assert s.arms_with("suction") and s.arms_with("gripper")
    with pytest.raises(KeyError, match="no arm 'ghost'"):
        s.arm("ghost")
    with pytest.raises(KeyError, match="no bin 'ghost'"):
        s.bin("ghost")


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d["arms"][0].update(tool="hammer"), r"arms\.0\.tool.*unknown tool 'hammer'"),
    (lambda d: d["arms"][1].update(robot="ur5"), r"arms\.1\.robot"),
    (lambda d: d.pop("pack_pose"), r"pack_pose: Field required"),
    (lambda d: d["bins"][0].update(category="landfill"), r"bins\.0\.category"),
    (lambda d: d["bins"][0]["pose"].update(pos_m=[0.0, 1.0]), r"bins\.0\.pose\.pos_m"),
    (lambda d: d["arms"][2].update(id=d["arms"][0]["id"]), r"arm ids must be unique"),
    (lambda d: d.update(sorting={"reuse_soh": 1.5}), r"sorting\.reuse_soh"),
    (lambda d: d.update(colour="red"), r"colour: Extra inputs are not permitted"),
    (lambda d: d["arms"][2].update(q_work=[0.0] * 6), r"iiwa_gripper: q_work needs 7 joint angles for a iiwa, got 6"),
])
def test_bad_setup_names_the_field(tmp_path: Path, edit: Any, field: str) -> None:
    data = _setup_raw()
    edit(data)
    with pytest.raises(PackError, match=rf"invalid setup setup_bad\.yaml: .*{field}"):
        load_setup(_write(tmp_path, data))


def test_unknown_setup_and_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(PackError, match=r"unknown setup 'setup9'.*setup1.*setup3"):
        load_setup("setup9")
    with pytest.raises(PackError, match="setup file not found"):
        load_setup(tmp_path / "missing.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("arms: [\n")
    with pytest.raises(PackError, match="cannot parse setup file"):
        load_setup(p)


def test_look_at() -> None:
    T = look_at(np.array([1.0, 0.0, 1.0]), np.zeros(3), np.array([0.0, 0.0, 1.0]))
    z = T[:3, 2]
    np.testing.assert_allclose(z, -np.array([1.0, 0.0, 1.0]) / math.sqrt(2))
    assert T[:3, 1] @ np.array([0.0, 0.0, 1.0]) < 0  # image y points away from up
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="parallel"):
        look_at(np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
