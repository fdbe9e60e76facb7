"""Pack descriptions as data: the shipped packs' invariants, the validation of bad pack files, parameter overrides
and the seeded electrical states of the modules."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from visuomotor.disassembly.electrical import ElectricalSpec, cell_ocv, module_states
from visuomotor.disassembly.pack import (
    BENCHMARK_TARGET_TYPES,
    PACK_DIR,
    PackError,
    PackModel,
    available_packs,
    load_pack,
    overlapping_parts,
)

PACKS = ["leaf2011", "generic_prismatic"]


@pytest.fixture(scope="module")
def leaf() -> PackModel:
    return load_pack("leaf2011")


@pytest.fixture(scope="module", params=PACKS)
def pack(request: pytest.FixtureRequest) -> PackModel:
    return load_pack(request.param)


def _raw(name: str) -> dict[str, Any]:
    return yaml.safe_load((PACK_DIR / f"{name}.yaml").read_text())


def _write(tmp_path: Path, data: dict[str, Any], name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _component(data: dict[str, Any], cid: str) -> dict[str, Any]:
    return next(c for c in data["components"] if c["id"] == cid)


# ==================================================================================================================
# the Nissan Leaf 2011 pack
# ==================================================================================================================
def test_shipped_packs_are_listed() -> None:
    assert set(PACKS) <= set(available_packs())


def test_leaf_counts(leaf: PackModel) -> None:
    assert len(leaf.modules()) == 48
    assert len(leaf.cells()) == 192
    s = leaf.summary()
    assert s["components"]["module"] == 48 and s["components"]["cell"] == 192
    assert {k: v["modules"] for k, v in s["stacks"].items()} == {"front_lh": 12, "front_rh": 12, "rear": 24}


def test_leaf_module_type_and_cells(leaf: PackModel) -> None:
    mt = leaf.module_types["aesc_gen1"]
    assert (mt.series, mt.parallel) == (2, 2)  # 2s2p
    assert mt.nominal_voltage_v == pytest.approx(7.5)
    assert mt.nominal_voltage_v == pytest.approx(mt.series * leaf.cell_types["aesc_32ah"].nominal_voltage_v)
    np.testing.assert_allclose(mt.size_m, [0.303, 0.223, 0.035])
    assert mt.mass_kg == pytest.approx(3.8, abs=0.1)
    for m in leaf.modules():
        np.testing.assert_allclose(m.boxes[0].size, [0.303, 0.223, 0.035])
        assert m.mass_kg == pytest.approx(3.8, abs=0.1)
        kids = [leaf.components[c] for c in leaf.children(m.id)]
        assert sorted(k.type for k in kids if k.type != "terminal_cover") == ["cell"] * 4 + ["module_cover"]
        # cells stack along the module's thickness axis, inside the module
        centres = np.array([k.center for k in kids if k.type == "cell"])
        t_axis = m.boxes[0].R[:, 2]
        along = np.sort((centres - m.boxes[0].center) @ t_axis)
        assert np.all(np.diff(along) > 0) and np.all(np.abs(along) < 0.5 * 0.035)


def test_leaf_mass_consistent_with_summary(leaf: PackModel) -> None:
    s = leaf.summary()
    assert s["mass_kg"] == pytest.approx(294.0)
    assert leaf.total_mass() == pytest.approx(294.0, rel=1e-6)  # the lower case takes what the parts leave
    lower = leaf.components["lower_case"].mass_kg
    assert 0 < lower < 294.0
    modules = sum(m.mass_kg for m in leaf.modules())
    assert modules == pytest.approx(48 * 3.8)
    assert sum(s["fasteners"].values()) == len(leaf.fasteners)
    assert sum(s["components"].values()) == len(leaf.components)


def test_leaf_stacks_orientation(leaf: PackModel) -> None:
    st = leaf.stacks
    for sid in ("front_lh", "front_rh"):
        assert st[sid].orientation == "on_edge"
        np.testing.assert_allclose(st[sid].stacking_axis, [1, 0, 0])
        np.testing.assert_allclose(st[sid].module_axes["width"], [0, 0, 1])  # terminals up
    assert st["rear"].orientation == "flat"
    np.testing.assert_allclose(st["rear"].stacking_axis, [0, 0, 1])
    np.testing.assert_allclose(st["rear"].module_axes["length"], [0, -1, 0])
    for s in st.values():
        for mid in s.modules:
            R = leaf.components[mid].boxes[0].R
            np.testing.assert_allclose(R[:, 0], s.module_axes["length"], atol=1e-12)
            np.testing.assert_allclose(R[:, 2], s.stacking_axis, atol=1e-12)
        # modules are ordered along the stacking axis, one pitch apart
        pos = np.array([leaf.components[m].boxes[0].center @ s.stacking_axis for m in s.modules])
        np.testing.assert_allclose(np.diff(pos), 0.035 + 0.001)


def test_leaf_blockers(leaf: PackModel) -> None:
    # a bus-bar bolt: the bus-bar cover and the upper case over it
    assert set(leaf.blockers("front_lh.bb03.b01")) == {"front_lh.bus_bar_cover", "upper_case"}
    # a bus bar: its two bolts, then the cover
    b = leaf.blockers("front_lh.bb03")
    assert b[:2] == ["front_lh.bb03.b01", "front_lh.bb03.b02"] and "front_lh.bus_bar_cover" in b
    # a module: the end plate and the bus bars on its terminals; in the flat pile the module above it
    assert {"front_lh.end_plate", "front_lh.bb01"} <= set(leaf.blockers("front_lh.m01"))
    assert {"front_lh.bb05", "front_lh.bb06"} <= set(leaf.blockers("front_lh.m06"))
    assert "rear.m02" in leaf.blockers("rear.m01")
    assert [x for x in leaf.blockers("rear.m23") if x in leaf.components
            and leaf.components[x].type == "module"] == ["rear.m24"]
    assert not any(x in leaf.components and leaf.components[x].type == "module" for x in leaf.blockers("rear.m24"))
    # the standing front stacks: no module rests on another
    assert not any(x in leaf.components and leaf.components[x].type == "module" for x in leaf.blockers("front_lh.m05"))
    # the upper case is under the service plug, and covers everything inside
    assert "service_plug" in leaf.blockers("upper_case")
    assert "upper_case" in leaf.components["front_lh.bus_bar_cover"].blocked_by


def test_leaf_prerequisites(leaf: PackModel) -> None:
    pre = leaf.prerequisites("front_lh.bb04")
    for x in ("upper_case", "service_plug", "front_lh.bus_bar_cover", "front_lh.bb04.b01", "front_lh.bb04.b02"):
        assert x in pre
    assert "front_lh.bb04" not in pre
    assert pre.index("service_plug") < pre.index("upper_case") < pre.index("front_lh.bus_bar_cover")
    assert pre.index("front_lh.bus_bar_cover") < pre.index("front_lh.bb04.b01")
    # nothing of the other stacks
    assert not any(x.startswith(("front_rh.", "rear.")) for x in pre)


def test_leaf_benchmark_targets(leaf: PackModel) -> None:
    t = leaf.benchmark_targets
    assert t["unbolt"] == [f"front_lh.bb{k:02d}.b0{j}" for k in (3, 5, 7, 9) for j in (1, 2)] + [
        "front_lh.frame.n03", "front_lh.frame.n04"]
    assert t["remove_part"] == ["front_rh.bus_bar_cover", "front_lh.bb02", "front_lh.bb04", "front_lh.bb06"]
    assert t["sort"] == [m.id for m in leaf.modules() if m.stack == "front_lh"][:6]
    assert t["cut"] == [f"{m.id}.cover" for m in leaf.modules() if m.stack == "rear"][-4:]
    assert t["cut"] == ["rear.m21.cover", "rear.m22.cover", "rear.m23.cover", "rear.m24.cover"]


def test_access_blockers_follow_the_geometry(leaf: PackModel) -> None:
    # the battery member pipe runs 0.21 m over two of the front-left stack's mounting nuts: a socket coming down
    # their axis hits it, so it must come off first; the bus-bar cover lies over the bus-bar bolts
    assert "battery_member_pipe" in leaf.access_blockers("front_lh.frame.n02")
    assert "battery_member_pipe" in leaf.prerequisites("front_lh.frame.n02")
    assert "battery_member_pipe" not in leaf.access_blockers("front_lh.frame.n04")
    assert "front_lh.bus_bar_cover" in leaf.access_blockers("front_lh.bb04.b01")
    # the part a fastener holds never blocks it, and nothing fixed (lower case, frames) is listed
    for fid, f in leaf.fasteners.items():
        blk = leaf.access_blockers(fid)
        assert f.holds not in blk
        assert all(leaf.components[b].type not in ("lower_case", "stack_frame", "cell", "module_cover") for b in blk)


# ==================================================================================================================
# both packs
# ==================================================================================================================
def test_references_resolve(pack: PackModel) -> None:
    ids = set(pack.components) | set(pack.fasteners)
    assert not set(pack.components) & set(pack.fasteners)
    assert sum(c.type == "lower_case" for c in pack.components.values()) == 1
    for c in pack.components.values():
        assert c.parent is None or c.parent in pack.components, c.id
        assert set(c.blocked_by) <= ids, c.id
        for f in c.fasteners:
            assert pack.fasteners[f].holds == c.id
    for f in pack.fasteners.values():
        assert f.id in pack.components[f.holds].fasteners
    for s in pack.stacks.values():
        assert pack.components[s.frame].type == "stack_frame"
        assert pack.components[s.end_plate].type == "end_plate"
        assert all(pack.components[m].type == "module" and pack.components[m].stack == s.id for m in s.modules)
    for m in pack.modules():
        assert m.module_type in pack.module_types


def test_parent_chains_end_at_a_case(pack: PackModel) -> None:
    for c in pack.components.values():
        seen, x = set(), c
        while x.parent is not None:
            assert x.id not in seen, f"parent cycle through {x.id}"
            seen.add(x.id)
            x = pack.components[x.parent]
        assert x.type in ("lower_case", "upper_case"), c.id
        if c.type in ("module", "cell", "bus_bar", "end_plate", "stack_frame"):
            assert x.type == "lower_case", c.id


def test_no_overlapping_parts(pack: PackModel) -> None:
    assert overlapping_parts(pack) == []


def test_parts_inside_the_lower_case(pack: PackModel) -> None:
    lo, hi = pack.components["lower_case"].aabb()
    for c in pack.components.values():
        clo, chi = c.aabb()
        assert np.all(clo[:2] >= lo[:2] - 0.05) and np.all(chi[:2] <= hi[:2] + 0.05), c.id
        assert clo[2] >= lo[2] - 1e-9, c.id


def test_masses(pack: PackModel) -> None:
    assert pack.total_mass() == pytest.approx(pack.mass_kg, rel=1e-6)
    for c in pack.components.values():
        assert c.mass_kg > 0, c.id
    for f in pack.fasteners.values():
        assert f.mass_kg > 0, f.id
    for m in pack.modules():
        inside = sum(pack.components[k].mass_kg for k in pack.children(m.id))
        assert inside <= m.mass_kg + 1e-9


def test_cells_match_module_type(pack: PackModel) -> None:
    for m in pack.modules():
        mt = pack.module_types[m.module_type]
        ct = pack.cell_types[mt.cell_type]
        cells = [k for k in pack.children(m.id) if pack.components[k].type == "cell"]
        assert len(cells) == mt.series * mt.parallel
        assert mt.capacity_ah >= ct.capacity_ah * mt.parallel - 1e-9


def test_removal_order_respects_prerequisites(pack: PackModel) -> None:
    order = pack.removal_order()
    assert len(order) == len(set(order))
    removable = set(pack.fasteners) | {c.id for c in pack.components.values() if c.type != "lower_case"}
    assert set(order) == removable
    pos = {x: i for i, x in enumerate(order)}
    for x in order:
        for b in pack.blockers(x):
            assert pos[b] < pos[x], f"{b} must come off before {x}"


def test_prerequisites_are_closed_and_ordered(pack: PackModel) -> None:
    targets = [t for ids in pack.benchmark_targets.values() for t in ids]
    assert targets
    for t in targets:
        pre = pack.prerequisites(t)
        assert t not in pre and len(pre) == len(set(pre))
        pos = {x: i for i, x in enumerate(pre)}
        for x in pre + [t]:
            for b in pack.blockers(x):
                assert b in pos and (x == t or pos[b] < pos[x]), (t, x, b)


def test_fastener_geometry(pack: PackModel) -> None:
    for f in pack.fasteners.values():
        assert np.linalg.norm(f.axis) == pytest.approx(1.0)
        np.testing.assert_allclose(f.head_pos, f.seat_pos + f.head_height_m * f.axis)
        T = f.pMf()
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
        np.testing.assert_allclose(T[:3, 2], f.axis, atol=1e-12)
        if f.threaded:
            assert f.turns_to_release == pytest.approx(f.engaged_length_m / f.pitch_m)
            assert f.breakaway_torque_nm >= f.tightening_torque_nm > f.running_torque_nm > 0
        else:
            assert f.turns_to_release == 0.0


def test_benchmark_targets_are_sensible(pack: PackModel) -> None:
    t = pack.benchmark_targets
    assert set(t) == {"unbolt", "remove_part", "sort", "cut"}
    for fid in t["unbolt"]:
        assert pack.fasteners[fid].threaded
    for cid in t["remove_part"]:
        assert pack.components[cid].type in BENCHMARK_TARGET_TYPES["remove_part"]
        assert pack.components[cid].grasp in ("suction", "gripper")
    assert all(pack.components[m].type == "module" for m in t["sort"])
    for cid in t["cut"]:
        c = pack.components[cid]
        assert c.type == "module_cover" and pack.components[c.parent].type == "module"


# ==================================================================================================================
# the generic prismatic pack
# ==================================================================================================================
def test_generic_pack_differs_from_the_leaf(leaf: PackModel) -> None:
    g = load_pack("generic_prismatic")
    assert g.name == "generic_prismatic"
    assert len(g.stacks) == 2 and all(8 <= len(s.modules) <= 12 for s in g.stacks.values())
    (mt,) = g.module_types.values()
    assert 5.0 <= mt.mass_kg <= 7.0
    assert (mt.series, mt.parallel) != (2, 2)
    assert not np.allclose(mt.size_m, leaf.module_types["aesc_gen1"].size_m)
    (ct,) = g.cell_types.values()
    assert ct.nominal_voltage_v != leaf.cell_types["aesc_32ah"].nominal_voltage_v
    kinds = g.summary()["components"]
    for k in ("end_plate", "bus_bar", "bus_bar_cover", "upper_case", "controller"):
        assert kinds.get(k, 0) >= 1, k
    assert all(len(g.components[s.end_plate].fasteners) == 4 for s in g.stacks.values())
    assert all(len(g.components[b.id].fasteners) == 2 for b in g.of_type("bus_bar") if b.stack is not None)
    assert g.components["upper_case"].fasteners


def test_generic_pack_fits_the_setup_bins() -> None:
    from visuomotor.disassembly.setups import load_setup

    g = load_pack("generic_prismatic")
    s = load_setup("setup1")
    waste = max(min(b.size_m[:2]) for b in s.bins_of("waste"))
    for c in g.of_type("bus_bar_cover"):
        assert max(c.boxes[0].size[:2]) < waste - 0.04  # fits the bin with a margin on both sides


# ==================================================================================================================
# bad pack files
# ==================================================================================================================
def test_unknown_parent_is_named(tmp_path: Path) -> None:
    data = _raw("leaf2011")
    _component(data, "junction_box")["parent"] = "no_such_part"
    with pytest.raises(PackError, match=r"components\.junction_box\.parent.*no_such_part"):
        load_pack(_write(tmp_path, data))


def test_unknown_blocker_is_named(tmp_path: Path) -> None:
    data = _raw("leaf2011")
    data["stacks"][0]["frame_blocked_by"] = ["heater_lh", "ghost_part"]
    with pytest.raises(PackError, match=r"front_lh\.frame\.blocked_by.*ghost_part"):
        load_pack(_write(tmp_path, data))


def test_unknown_module_type_is_named(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    data["stacks"][1]["module_type"] = "vda_phev2"
    with pytest.raises(PackError, match=r"stacks\[1\]\.module_type 'vda_phev2'"):
        load_pack(_write(tmp_path, data))


def test_negative_mass_is_named(tmp_path: Path) -> None:
    data = _raw("leaf2011")
    _component(data, "battery_controller")["mass_kg"] = -1.2
    with pytest.raises(PackError, match=r"components\.\d+\.mass_kg.*greater than 0"):
        load_pack(_write(tmp_path, data))
    with pytest.raises(PackError, match=r"module_types\.aesc_gen1\.mass_kg"):
        load_pack("leaf2011", {"parameters.module_mass_kg": -3.8})


def test_missing_field_is_named(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    del data["module_types"]["prismatic_3s1p"]["series"]
    with pytest.raises(PackError, match=r"module_types\.prismatic_3s1p\.series: Field required"):
        load_pack(_write(tmp_path, data))
    data = _raw("leaf2011")
    del data["mass_kg"]
    with pytest.raises(PackError, match=r"(^|\W)mass_kg: Field required"):
        load_pack(_write(tmp_path, data, "b2.yaml"))


def test_overweight_parts_rejected(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    data["parameters"]["pack_mass_kg"] = 50.0  # less than its 16 modules
    with pytest.raises(PackError, match=r"mass_kg"):
        load_pack(_write(tmp_path, data))


def test_cells_heavier_than_module_rejected() -> None:
    with pytest.raises(PackError, match=r"module front_lh\.m01.*outweigh"):
        load_pack("leaf2011", {"parameters.module_mass_kg": 2.0})


def test_overlap_rejected(tmp_path: Path) -> None:
    data = _raw("leaf2011")
    _component(data, "heater_rh")["boxes"][0]["pos_m"] = [0.33, -0.27, 0.1]  # inside the front_rh stack
    with pytest.raises(PackError, match=r"overlap.*heater_rh"):
        load_pack(_write(tmp_path, data))


def test_benchmark_targets_unknown_skill(tmp_path: Path) -> None:
    data = _raw("leaf2011")
    data["benchmark_targets"]["cutt"] = data["benchmark_targets"].pop("cut")
    with pytest.raises(PackError, match=r"benchmark_targets.*'cutt'.*unbolt, remove_part, sort, cut"):
        load_pack(_write(tmp_path, data))


@pytest.mark.parametrize(("skill", "bad", "why"), [
    ("unbolt", "front_lh.bb03", r"unknown fastener 'front_lh\.bb03'"),
    ("unbolt", "front_lh.bus_bar_cover.k01", r"is a clip"),
    ("remove_part", "front_lh.frame", r"is a stack_frame"),
    ("remove_part", "front_lh.bb99", r"unknown component 'front_lh\.bb99'.*did you mean"),
    ("sort", "front_lh.bb03", r"is a bus_bar"),
    ("cut", "rear.m24", r"is a module"),
])
def test_benchmark_targets_bad_id(tmp_path: Path, skill: str, bad: str, why: str) -> None:
    data = _raw("leaf2011")
    data["benchmark_targets"][skill] = data["benchmark_targets"][skill][:1] + [bad]
    with pytest.raises(PackError, match=rf"benchmark_targets\.{skill}\[1\]: .*{why}"):
        load_pack(_write(tmp_path, data))


def test_benchmark_targets_empty_or_duplicate(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    data["benchmark_targets"]["sort"] = []
    with pytest.raises(PackError, match=r"benchmark_targets.*sort"):
        load_pack(_write(tmp_path, data))
    data["benchmark_targets"]["sort"] = ["stack_lh.m01", "stack_lh.m01"]
    with pytest.raises(PackError, match=r"benchmark_targets.*duplicate.*stack_lh\.m01"):
        load_pack(_write(tmp_path, data, "b2.yaml"))


def test_benchmark_targets_optional(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    del data["benchmark_targets"]
    assert load_pack(_write(tmp_path, data)).benchmark_targets == {}


def test_unknown_pack_and_parameter() -> None:
    with pytest.raises(PackError, match=r"unknown pack 'tesla'.*generic_prismatic.*leaf2011"):
        load_pack("tesla")
    with pytest.raises(PackError, match=r"no parameter 'module_mas_kg'"):
        load_pack("leaf2011", {"parameters.module_mas_kg": 3.7})
    with pytest.raises(PackError, match=r"override 'module_types\.nope\.mass_kg'"):
        load_pack("leaf2011", {"module_types.nope.mass_kg": 3.7})


def test_unknown_placeholder(tmp_path: Path) -> None:
    data = _raw("generic_prismatic")
    data["module_types"]["prismatic_3s1p"]["cover_mass_kg"] = "${cover_mass}"
    with pytest.raises(PackError, match=r"unknown parameter 'cover_mass'"):
        load_pack(_write(tmp_path, data))


# ==================================================================================================================
# parameter overrides
# ==================================================================================================================
def test_module_mass_override(leaf: PackModel) -> None:
    heavy = load_pack("leaf2011", {"parameters.module_mass_kg": 3.9})
    assert heavy is not leaf
    assert all(m.mass_kg == pytest.approx(3.9) for m in heavy.modules())
    # the pack's mass is fixed, so the lower case takes 48 × 0.1 kg less
    d = leaf.components["lower_case"].mass_kg - heavy.components["lower_case"].mass_kg
    assert d == pytest.approx(48 * 0.1)
    assert heavy.total_mass() == pytest.approx(294.0)
    assert all(m.mass_kg == pytest.approx(3.8) for m in leaf.modules())  # the cached default is untouched


def test_geometry_and_torque_overrides() -> None:
    g = load_pack("generic_prismatic")
    g2 = load_pack("generic_prismatic", {"parameters.cell_thickness_m": 0.012, "parameters.bus_bar_bolt_torque_nm": 9.0,
                                         "parameters.pack_mass_kg": 150.0})
    c, c2 = g.components["stack_lh.m01.c1"], g2.components["stack_lh.m01.c1"]
    assert c.boxes[0].size[2] == pytest.approx(0.0135) and c2.boxes[0].size[2] == pytest.approx(0.012)
    f, f2 = g.fasteners["stack_lh.bb02.b01"], g2.fasteners["stack_lh.bb02.b01"]
    assert f2.tightening_torque_nm == pytest.approx(9.0) and f.tightening_torque_nm == pytest.approx(6.0)
    assert f2.breakaway_torque_nm / f.breakaway_torque_nm == pytest.approx(1.5)
    assert g2.mass_kg == 150.0
    assert g2.components["lower_case"].mass_kg - g.components["lower_case"].mass_kg == pytest.approx(10.0)
    assert g2.parameters["cell_thickness_m"] == 0.012 and g.parameters["cell_thickness_m"] == 0.0135


def test_upper_case_sealant_override() -> None:
    p = load_pack("leaf2011", {"parameters.upper_case_sealant_n": 120.0})
    assert p.components["upper_case"].adhesion_n == pytest.approx(120.0)
    assert load_pack("leaf2011").components["upper_case"].adhesion_n == 0.0


def test_dotted_override_of_a_non_parameter() -> None:
    p = load_pack("generic_prismatic", {"stacks.0.count": 9, "benchmark_targets.sort": ["stack_lh.m09"]})
    assert len(p.stacks["stack_lh"].modules) == 9 and "stack_lh.bb08" in p.components
    assert len(p.stacks["stack_rh"].modules) == 8


# ==================================================================================================================
# electrical states
# ==================================================================================================================
@pytest.mark.parametrize("name", PACKS)
def test_module_states_deterministic_per_seed(name: str) -> None:
    p = load_pack(name)
    a, b = module_states(p, 7), module_states(p, 7)
    assert a == b
    c = module_states(p, 8)
    assert set(c) == set(a) == {m.id for m in p.modules()}
    assert any(a[k] != c[k] for k in a)


@pytest.mark.parametrize("name", PACKS)
def test_module_states_spread(name: str) -> None:
    p = load_pack(name)
    spec = ElectricalSpec(**p.electrical)
    states = [s for seed in range(5) for s in module_states(p, seed).values()]
    soc = np.array([s.soc for s in states])
    soh = np.array([s.soh for s in states])
    r = np.array([s.resistance_ohm for s in states])
    assert np.all((soc >= spec.soc_min) & (soc <= spec.soc_max))
    assert soc.max() - soc.min() > 0.6 * (spec.soc_max - spec.soc_min)  # spread over the window
    assert np.all((soh >= spec.soh_min) & (soh <= 1.0))
    assert abs(soh.mean() - spec.soh_mean) < 3 * spec.soh_std / np.sqrt(len(soh)) + 0.02
    assert soh.std() > 0.3 * spec.soh_std
    assert r.std() > 0 and np.all(r > 0)
    mt = next(iter(p.module_types.values()))
    for s in states:
        assert s.capacity_ah == pytest.approx(s.soh * mt.capacity_ah)
        if s.defect is None:
            assert s.ocv_v == pytest.approx(mt.series * float(cell_ocv(s.soc)))
            assert s.resistance_ohm >= mt.internal_resistance_ohm * (1 + spec.resistance_aging * (1 - s.soh)) * 0.7


def test_module_states_defect_rate_override() -> None:
    none = module_states(load_pack("leaf2011", {"electrical.defect_rate": 0.0}), 3)
    assert all(s.defect is None for s in none.values())
    every = module_states(load_pack("leaf2011", {"electrical.defect_rate": 1.0}), 3)
    kinds = {s.defect for s in every.values()}
    assert kinds == {"self_discharge", "high_resistance"}
    for s in every.values():
        if s.defect == "self_discharge":
            assert s.ocv_v < 2 * 2.8 + 1e-9  # collapsed below any healthy 2-cell voltage
