"""Demonstration recording (visuomotor.teleop.recording): episodes, Recorder, robomimic HDF5, LeRobot v3,
chapter-4 conversion."""

from __future__ import annotations

import json
import string
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.contact.demonstrations import all_tcp_points, load_episodes, save_episodes
from visuomotor.contact.workspace import ConvexHullWorkspace
from visuomotor.teleop.recording import (
    PHASES,
    Recorder,
    RecordingFormatError,
    TeleopEpisode,
    from_contact_demonstrations,
    load_lerobot,
    load_robomimic,
    robomimic_env_args,
    save_lerobot,
    save_robomimic,
    to_contact_demonstrations,
)


def make_episode(T: int = 6, n: int = 6, *, seed: int = 0, fps: float = 50.0, reason: str | None = None,
                 task: str = "unscrew", success: bool = True, reward: bool = False) -> TeleopEpisode:
    rng = np.random.default_rng(seed)
    tcp = np.concatenate([rng.uniform(-0.2, 0.2, (T, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))], axis=1)
    arrays = {
        "time_s": np.arange(T) / fps,
        "tcp_pose": tcp,
        "action": (tcp + rng.normal(0.0, 1e-3, (T, 7))).astype(np.float32),
        "q": rng.normal(size=(T, n)),
        "qd": rng.normal(size=(T, n)),
        "wrench": rng.normal(size=(T, 6)),
        "device": rng.normal(size=(T, 3)).astype(np.float32),
        "buttons": rng.random((T, 2)) > 0.5,
        "phase": rng.integers(-1, len(PHASES), T).astype(np.int8),
    }
    if reward:
        arrays["reward"] = rng.random(T).astype(np.float32)
    return TeleopEpisode(arrays, task=task, mapping="cartesian", robot="ur5e", arm_id="left", fps=fps,
                         success=success, reason=reason, seed=seed, meta={"operator": "A", "trial": seed, "k": 0.5})


def assert_same(a: list[TeleopEpisode], b: list[TeleopEpisode]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.metadata() == y.metadata()
        assert list(x.arrays) == list(y.arrays)
        for k in x.arrays:
            assert x.arrays[k].dtype == y.arrays[k].dtype, k
            np.testing.assert_array_equal(x.arrays[k], y.arrays[k])
        assert x == y


# ---------------------------------------------------------------------------------------------------------------
# episodes and validation
# ---------------------------------------------------------------------------------------------------------------
def test_episode_validation_errors() -> None:
    good = make_episode(4)
    arrays = dict(good.arrays)
    md = good.metadata()
    with pytest.raises(RecordingFormatError, match=r"equal length.*'q': 3"):
        TeleopEpisode({**arrays, "q": arrays["q"][:3], "qd": arrays["qd"][:3]}, **md)
    with pytest.raises(RecordingFormatError, match=r"fps must be a finite number > 0"):
        TeleopEpisode(arrays, **{**md, "fps": 0.0})
    with pytest.raises(RecordingFormatError, match=r"fps must be a finite number > 0"):
        TeleopEpisode(arrays, **{**md, "fps": float("nan")})
    with pytest.raises(RecordingFormatError, match=r"missing required array\(s\) \['action'\]"):
        TeleopEpisode({k: v for k, v in arrays.items() if k != "action"}, **md)
    with pytest.raises(RecordingFormatError, match=r"'tcp_pose'.*shape \(T, 7\), got \(4, 3\)"):
        TeleopEpisode({**arrays, "tcp_pose": arrays["tcp_pose"][:, :3]}, **md)
    with pytest.raises(RecordingFormatError, match=r"'phase' must lie in \[-1, 3\]"):
        TeleopEpisode({**arrays, "phase": np.full(4, 4, np.int8)}, **md)
    with pytest.raises(RecordingFormatError, match=r"'buttons'.*bool dtype"):
        TeleopEpisode({**arrays, "buttons": arrays["buttons"].astype(float)}, **md)
    with pytest.raises(RecordingFormatError, match=r"'time_s' must be finite and non-decreasing"):
        TeleopEpisode({**arrays, "time_s": arrays["time_s"][::-1].copy()}, **md)
    with pytest.raises(RecordingFormatError, match=r"'q' and 'qd' must have the same shape"):
        TeleopEpisode({**arrays, "qd": arrays["qd"][:, :2]}, **md)
    with pytest.raises(RecordingFormatError, match=r"meta\['bad'\] must be a scalar"):
        TeleopEpisode(arrays, **{**md, "meta": {"bad": [1, 2]}})
    with pytest.raises(RecordingFormatError, match=r"at least one sample"):
        TeleopEpisode({k: v[:0] for k, v in arrays.items()}, **md)
    with pytest.raises(RecordingFormatError, match=r"seed must be an int"):
        TeleopEpisode(arrays, **{**md, "seed": 1.5})


def test_episode_normalises_metadata() -> None:
    ep = make_episode(3)
    ep2 = TeleopEpisode(dict(ep.arrays), **{**ep.metadata(), "fps": np.float32(50), "seed": np.int64(0),
                                            "success": np.bool_(True), "reason": "",
                                            "meta": {"operator": np.str_("A"), "trial": np.int32(0), "k": 0.5}})
    assert ep2.reason is None and type(ep2.fps) is float and type(ep2.seed) is int
    assert type(ep2.meta["trial"]) is int and ep2 == ep
    assert len(ep) == 3


# ---------------------------------------------------------------------------------------------------------------
# Recorder
# ---------------------------------------------------------------------------------------------------------------
def test_recorder_grows_past_capacity_and_trims() -> None:
    rec = Recorder({"time_s": (), "tcp_pose": (7,), "action": (7,), "buttons": (2,), "phase": ()}, capacity=2)
    for i in range(11):
        rec.record(time_s=0.01 * i, tcp_pose=np.full(7, i), action=[i] * 7, buttons=[i % 2 == 0, True], phase=i % 4)
    assert len(rec) == 11 and rec.capacity == 16
    ep = rec.episode(task="t", mapping="auto", robot="r", arm_id="a", fps=100.0)
    assert ep.arrays["buttons"].dtype == np.bool_ and ep.arrays["phase"].dtype == np.int8
    np.testing.assert_array_equal(ep.arrays["tcp_pose"][:, 0], np.arange(11))
    np.testing.assert_allclose(ep.arrays["time_s"], 0.01 * np.arange(11))
    assert ep.arrays["tcp_pose"].shape == (11, 7)
    ep.arrays["tcp_pose"][0, 0] = -1.0  # episode arrays are copies
    rec.clear()
    assert len(rec) == 0 and rec.calls == 0 and rec.capacity == 16
    rec.record(time_s=1.0, tcp_pose=np.zeros(7), action=np.zeros(7), buttons=[False, False], phase=-1)
    assert len(rec) == 1


def test_recorder_decimation_and_synthesised_time() -> None:
    rec = Recorder({"tcp_pose": (7,), "action": (3,), "q": (2,)}, dtypes={"action": np.float32}, decimate=3)
    kept = [rec.record(tcp_pose=np.full(7, i), action=np.full(3, i), q=[i, -i]) for i in range(10)]
    assert kept == [i % 3 == 0 for i in range(10)]
    assert len(rec) == 4 and rec.calls == 10
    ep = rec.episode(task="t", mapping="auto", robot="r", arm_id="a", fps=10.0)
    np.testing.assert_array_equal(ep.arrays["q"][:, 0], [0, 3, 6, 9])
    np.testing.assert_allclose(ep.arrays["time_s"], [0.0, 0.1, 0.2, 0.3])
    assert ep.arrays["action"].dtype == np.float32


def test_recorder_errors() -> None:
    rec = Recorder({"time_s": (), "tcp_pose": (7,), "action": (7,)})
    with pytest.raises(RecordingFormatError, match=r"missing field\(s\) \['action'\], unknown field\(s\) \['x'\]"):
        rec.record(time_s=0.0, tcp_pose=np.zeros(7), x=1)
    with pytest.raises(RecordingFormatError, match=r"field 'tcp_pose' expects shape \(7,\)"):
        rec.record(time_s=0.0, tcp_pose=np.zeros(6), action=np.zeros(7))
    assert len(rec) == 0  # a failed row is not committed
    with pytest.raises(RecordingFormatError, match=r"at least one sample"):
        rec.episode(task="t", mapping="auto", robot="r", arm_id="a", fps=10.0)
    with pytest.raises(RecordingFormatError, match=r"unknown field"):
        Recorder({"a": ()}, dtypes={"b": float})
    assert Recorder.benchmark(50) > 0.0  # timing itself is left to the caller (no wall-time asserts)


# ---------------------------------------------------------------------------------------------------------------
# robomimic
# ---------------------------------------------------------------------------------------------------------------
def test_robomimic_round_trip_and_layout(tmp_path: Path) -> None:
    eps = [make_episode(5, seed=1, reason=None), make_episode(3, seed=2, reason="timeout", success=False,
                                                              reward=True)]
    path = save_robomimic(tmp_path / "sub" / "demos.hdf5", eps, env_args={"env_kwargs": {"cell": "disassembly"}})
    assert path.exists() and not list(path.parent.glob(".*tmp"))
    back = load_robomimic(path)
    assert_same(eps, back)
    assert back[0].reason is None and back[1].reason == "timeout"
    assert robomimic_env_args(path) == {"env_name": "unscrew", "env_type": 2, "env_kwargs": {"cell": "disassembly"}}
    with h5py.File(path, "r") as f:
        data = f["data"]
        assert data.attrs["total"] == 8
        assert set(json.loads(data.attrs["env_args"])) == {"env_name", "env_type", "env_kwargs"}
        d0, d1 = data["demo_0"], data["demo_1"]
        assert d0.attrs["num_samples"] == 5 and d0.attrs["reason"] == "" and d1.attrs["reason"] == "timeout"
        assert json.loads(d0.attrs["meta"]) == {"operator": "A", "trial": 1, "k": 0.5}
        assert {"actions", "states", "obs", "next_obs", "rewards", "dones"} <= set(d0)
        assert set(d0["obs"]) == {"time_s", "tcp_pose", "q", "qd", "wrench", "device", "buttons", "phase"}
        np.testing.assert_array_equal(d0["states"][()], np.concatenate([eps[0].arrays["q"], eps[0].arrays["qd"]], 1))
        np.testing.assert_array_equal(d0["next_obs/q"][()][:-1], eps[0].arrays["q"][1:])
        np.testing.assert_array_equal(d0["next_obs/q"][()][-1], eps[0].arrays["q"][-1])
        np.testing.assert_array_equal(d0["dones"][()], [0, 0, 0, 0, 1])
        np.testing.assert_array_equal(d0["rewards"][()], np.zeros(5))
        np.testing.assert_array_equal(d1["rewards"][()], eps[1].arrays["reward"])
        assert "reward" not in d1["obs"]
        assert d0["actions"].compression == "gzip" and d0["actions"].dtype == np.float32
        assert list(f["mask/train"][()]) == [b"demo_0"] and list(f["mask/valid"][()]) == [b"demo_1"]


def test_robomimic_states_fall_back_to_tcp_pose_and_masks(tmp_path: Path) -> None:
    ep = make_episode(2)
    lean = TeleopEpisode({k: ep.arrays[k] for k in ("time_s", "tcp_pose", "action")}, **ep.metadata())
    save_robomimic(tmp_path / "one.hdf5", [lean])
    with h5py.File(tmp_path / "one.hdf5", "r") as f:
        np.testing.assert_array_equal(f["data/demo_0/states"][()], lean.arrays["tcp_pose"])
        assert list(f["mask/train"][()]) == [b"demo_0"] and len(f["mask/valid"]) == 0
    save_robomimic(tmp_path / "many.hdf5", [lean] * 21)
    with h5py.File(tmp_path / "many.hdf5", "r") as f:
        assert list(f["mask/valid"][()]) == [b"demo_9", b"demo_19"]
        assert len(f["mask/train"]) == 19
    assert len(load_robomimic(tmp_path / "many.hdf5")) == 21
    with pytest.raises(RecordingFormatError, match="no episodes"):
        save_robomimic(tmp_path / "none.hdf5", [])


# ---------------------------------------------------------------------------------------------------------------
# LeRobot v3
# ---------------------------------------------------------------------------------------------------------------
def test_lerobot_round_trip_layout_and_multiple_files(tmp_path: Path) -> None:
    eps = [make_episode(4, seed=0), make_episode(3, seed=1, reason="dropped part", task="pick"),
           make_episode(5, seed=2, reward=False)]
    root = save_lerobot(tmp_path / "ds", eps, max_rows_per_file=7)
    back = load_lerobot(root)
    assert_same(eps, back)
    assert back[0].reason is None
    files = sorted(p.relative_to(root).as_posix() for p in (root / "data").rglob("*.parquet"))
    assert files == ["data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet"]
    assert pq.read_table(root / files[0]).num_rows == 7 and pq.read_table(root / files[1]).num_rows == 5

    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50 and info["chunks_size"] == 1000
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 12, 2)
    assert info["robot_type"] == "ur5e"
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    feats = info["features"]
    for col in ("timestamp", "frame_index", "episode_index", "index", "task_index", "observation.state",
                "observation.velocity", "observation.tcp_pose", "observation.wrench", "observation.device",
                "observation.buttons", "observation.phase", "observation.time_s", "action"):
        assert col in feats, col
    assert feats["observation.state"] == {"dtype": "float64", "shape": [6], "names": [f"q{i}" for i in range(6)],
                                          "source_array": "q", "source_shape": [6]}
    assert feats["action"]["dtype"] == "float32" and feats["observation.phase"]["shape"] == [1]

    table = pq.read_table(root / files[0])
    np.testing.assert_array_equal(table["frame_index"].to_numpy(), [0, 1, 2, 3, 0, 1, 2])
    np.testing.assert_array_equal(table["episode_index"].to_numpy(), [0, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(table["task_index"].to_numpy(), [0, 0, 0, 0, 1, 1, 1])
    tcp_type = table.schema.field("observation.tcp_pose").type
    assert tcp_type.list_size == 7 and str(tcp_type.value_type) == "double"

    tasks = pq.read_table(root / "meta/tasks.parquet").to_pylist()
    assert tasks == [{"task_index": 0, "task": "unscrew"}, {"task_index": 1, "task": "pick"}]
    meta_eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["dataset_from_index"], r["dataset_to_index"], r["data/file_index"]) for r in meta_eps] == [
        (0, 4, 0), (4, 7, 0), (7, 12, 1)]
    assert meta_eps[1]["reason"] == "dropped part" and meta_eps[0]["reason"] is None
    assert json.loads(meta_eps[2]["meta"]) == {"operator": "A", "trial": 2, "k": 0.5}

    stats = json.loads((root / "meta/stats.json").read_text())
    q = np.concatenate([e.arrays["q"] for e in eps])
    np.testing.assert_allclose(stats["observation.state"]["mean"], q.mean(0))
    np.testing.assert_allclose(stats["observation.state"]["std"], q.std(0))
    np.testing.assert_allclose(stats["observation.state"]["min"], q.min(0))
    assert stats["observation.state"]["count"] == [12] and stats["index"]["max"] == [11.0]


def test_lerobot_refusals(tmp_path: Path) -> None:
    a, b = make_episode(3, fps=50.0), make_episode(3, fps=30.0)
    with pytest.raises(RecordingFormatError, match=r"share one fps.*\[30.0, 50.0\]"):
        save_lerobot(tmp_path / "mixed", [a, b])
    assert not (tmp_path / "mixed").exists()
    lean = TeleopEpisode({k: a.arrays[k] for k in ("time_s", "tcp_pose", "action")}, **a.metadata())
    with pytest.raises(RecordingFormatError, match=r"same arrays/dtypes/trailing shapes"):
        save_lerobot(tmp_path / "schema", [a, lean])
    root = save_lerobot(tmp_path / "ds", [a])
    with pytest.raises(FileExistsError, match="not empty; pass overwrite=True"):
        save_lerobot(root, [lean])
    assert_same(load_lerobot(root), [a])
    save_lerobot(root, [lean, lean], overwrite=True)
    assert_same(load_lerobot(root), [lean, lean])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no temporary or old directories left
    (tmp_path / "empty").mkdir()
    save_lerobot(tmp_path / "empty", [lean])  # an existing empty directory is fine
    assert len(load_lerobot(tmp_path / "empty")) == 1


# ---------------------------------------------------------------------------------------------------------------
# round-trip property (both formats)
# ---------------------------------------------------------------------------------------------------------------
_text = st.text(alphabet=string.ascii_letters + string.digits + " _-.é", max_size=6)
_meta = st.dictionaries(st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=4),
                        st.one_of(st.booleans(), st.integers(-10**6, 10**6), _text,
                                  st.floats(allow_nan=False, allow_infinity=False, width=64)), max_size=3)


@st.composite
def episodes(draw: st.DrawFn) -> list[TeleopEpisode]:
    n_eps = draw(st.integers(1, 3))
    n = draw(st.integers(1, 3))
    k = draw(st.integers(1, 4))
    fdt = draw(st.sampled_from([np.float32, np.float64, np.float16]))
    optional = draw(st.sets(st.sampled_from(["q", "qd", "wrench", "buttons", "phase", "extra", "reward"])))
    fps = draw(st.sampled_from([10.0, 12.5, 500.0]))
    out = []
    for i in range(n_eps):
        T = draw(st.integers(1, 5))
        rng = np.random.default_rng(draw(st.integers(0, 2**16)))
        arrays = {"time_s": np.sort(rng.random(T)), "tcp_pose": rng.normal(size=(T, 7)).astype(fdt),
                  "action": rng.normal(size=(T, k)).astype(fdt)}
        shapes = {"q": (T, n), "qd": (T, n), "wrench": (T, 6)}
        for name in sorted(optional):
            if name in shapes:
                arrays[name] = rng.normal(size=shapes[name]).astype(fdt)
            elif name == "buttons":
                arrays[name] = rng.random((T, 2)) > 0.5
            elif name == "phase":
                arrays[name] = rng.integers(-1, 4, T).astype(np.int8)
            elif name == "extra":
                arrays[name] = rng.integers(-9, 9, (T, 2, 3)).astype(np.int16)
            else:
                arrays[name] = rng.random(T)
        out.append(TeleopEpisode(arrays, task=draw(_text), mapping=draw(_text), robot=draw(_text),
                                 arm_id=draw(_text), fps=fps, success=draw(st.booleans()),
                                 reason=draw(st.one_of(st.none(), _text)), seed=draw(st.integers(-2**31, 2**31)),
                                 meta=draw(_meta)))
    return out


@settings(max_examples=15)
@given(eps=episodes(), budget=st.integers(1, 8))
def test_round_trip_property(eps: list[TeleopEpisode], budget: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        assert_same(load_robomimic(save_robomimic(Path(d) / "r.hdf5", eps)), eps)
        assert_same(load_lerobot(save_lerobot(Path(d) / "lr", eps, max_rows_per_file=budget)), eps)


# ---------------------------------------------------------------------------------------------------------------
# chapter-4 demonstrations and the workspace hulls
# ---------------------------------------------------------------------------------------------------------------
def test_conversion_feeds_chapter4_workspace_hull(tmp_path: Path) -> None:
    eps = [make_episode(30, seed=s, reason="ok" if s else None) for s in range(3)]
    contact = to_contact_demonstrations(eps)
    c0 = contact[0]
    np.testing.assert_array_equal(c0["tcp"], eps[0].arrays["tcp_pose"][:, :3])
    np.testing.assert_array_equal(c0["action"], eps[0].arrays["action"][:, :3])
    np.testing.assert_array_equal(c0["force"], eps[0].arrays["wrench"][:, :3])
    np.testing.assert_array_equal(c0["observation"], eps[0].arrays["tcp_pose"])
    np.testing.assert_array_equal(c0["reward"], np.zeros(30))
    assert c0.attrs["task"] == "unscrew" and c0.attrs["reason"] == "" and contact[1].attrs["reason"] == "ok"
    assert c0.attrs["meta.operator"] == "A" and c0.attrs["fps"] == 50.0 and c0.attrs["success"] is True

    path = save_episodes(tmp_path / "teleop_demos.h5", contact)  # the chapter-4 file format
    loaded, file_attrs = load_episodes(path)
    assert file_attrs["n_episodes"] == 3
    points = all_tcp_points(loaded)
    np.testing.assert_array_equal(points, np.concatenate([e.arrays["tcp_pose"][:, :3] for e in eps]))
    hull = ConvexHullWorkspace(points)
    assert hull.volume > 0.0 and bool(np.all(hull.contains(points)))

    from visuomotor.envs.workspace_bound import workspace_from_spec

    ws = workspace_from_spec({"demonstrations": str(path), "method": "hull"})
    assert ws.volume == pytest.approx(hull.volume)

    back = from_contact_demonstrations(loaded, fps=50.0)  # kept tcp_pose/time_s/wrench come back unchanged
    for a, b in zip(eps, back):
        assert a.metadata() == b.metadata()
        for k in ("time_s", "tcp_pose", "q", "qd", "wrench", "buttons", "phase"):
            np.testing.assert_array_equal(a.arrays[k], b.arrays[k])
        np.testing.assert_array_equal(b.arrays["action"], a.arrays["action"][:, :3])


def test_from_contact_demonstrations_defaults() -> None:
    T = 4
    raw = {"tcp": np.arange(12.0).reshape(T, 3), "action": np.ones((T, 3)), "observation": np.zeros((T, 5)),
           "reward": np.arange(T, dtype=float), "force": np.full((T, 3), 2.0),
           "attrs": {"stiffness": 1000.0, "demonstrator": "human", "seed": 7}}
    (ep,) = from_contact_demonstrations([raw], fps=20.0, task="path", robot="kuka")
    np.testing.assert_array_equal(ep.arrays["tcp_pose"][:, :3], raw["tcp"])
    np.testing.assert_array_equal(ep.arrays["tcp_pose"][:, 3:], np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)))
    np.testing.assert_allclose(ep.arrays["time_s"], np.arange(T) / 20.0)
    np.testing.assert_array_equal(ep.arrays["wrench"], np.concatenate([raw["force"], np.zeros((T, 3))], 1))
    np.testing.assert_array_equal(ep.arrays["reward"], raw["reward"])
    assert (ep.task, ep.mapping, ep.robot, ep.seed, ep.fps) == ("path", "auto", "kuka", 7, 20.0)
    assert ep.meta == {"stiffness": 1000.0, "demonstrator": "human"}
    (c,) = to_contact_demonstrations([ep])
    for k in ("tcp", "action", "observation", "reward", "force"):
        np.testing.assert_array_equal(c[k], raw[k])
    lean = TeleopEpisode({"time_s": ep.arrays["time_s"], "tcp_pose": ep.arrays["tcp_pose"],
                          "action": ep.arrays["action"][:, :2]}, **ep.metadata())
    with pytest.raises(RecordingFormatError, match=r"'action' needs ≥ 3 columns"):
        to_contact_demonstrations([lean])
