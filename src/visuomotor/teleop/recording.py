r"""Recording of teleoperated (and automatic) demonstration episodes (thesis §5.5, §4.5).

An episode is a :class:`TeleopEpisode`: equal-length NumPy arrays (first axis = sample, ``T ≥ 1``) plus scalar
metadata. :class:`Recorder` fills one from a control loop at a few µs per step; the episodes are stored in a
robomimic-style HDF5 file (:func:`save_robomimic`) or a LeRobot-v3-style dataset directory (:func:`save_lerobot`),
and converted to/from the chapter-4 ``visuomotor-demonstrations`` episodes (:func:`to_contact_demonstrations`,
:func:`from_contact_demonstrations`) that the TCP workspace hulls are built from.

Conventional arrays (SI units; cell/world frame)
------------------------------------------------
=============  ===========  ==========================================================================
name           shape        meaning
=============  ===========  ==========================================================================
``time_s``     (T,)  float  sample time (s), non-decreasing                                  *required*
``tcp_pose``   (T, 7)       TCP position (m) + unit quaternion (w, x, y, z), world frame     *required*
``action``     (T, k)       the slave's commanded reference, e.g. TCP target pose (T, 7) or
                            joint target (T, n) (units of the reference)                     *required*
``q``          (T, n)       joint positions (rad)
``qd``         (T, n)       joint velocities (rad/s), same ``n`` as ``q``
``wrench``     (T, 6)       force (N) and torque (N·m) at the TCP, world axes
``device``     (T, m)       master device state (device units)
``buttons``    (T, b) bool  master device buttons
``phase``      (T,)  int    task phase: ``-1`` none, else an index into :data:`PHASES`
                            (0 coarse, 1 fine, 2 action, 3 place); :class:`Recorder` uses int8
``reward``     (T,)         reward (optional)
=============  ===========  ==========================================================================

Any other numeric/bool array with first dimension ``T`` (trailing dimensions ≥ 1) may be added. Array names are
non-empty and contain no ``/``. Metadata: ``task``, ``mapping`` (e.g. ``"cartesian"``, ``"joint_mirror"``,
``"auto"``), ``robot``, ``arm_id`` (str), ``fps`` (Hz, > 0, the rate of the stored samples), ``success`` (bool),
``reason`` (str or ``None``; ``""`` is normalised to ``None``), ``seed`` (int), ``meta`` (str → bool/int/float/str).

robomimic-style HDF5 file (:func:`save_robomimic`)
--------------------------------------------------
::

    /                           attrs: format = "visuomotor-teleop-robomimic", version = 1
    ├── data/                   attrs: total = Σ T, env_args = JSON {"env_name", "env_type", "env_kwargs"}
    │   ├── demo_0/             attrs: num_samples = T, task, mapping, robot, arm_id, fps, success,
    │   │   │                          reason ("" for None), seed, meta (JSON object),
    │   │   │                          arrays (JSON list: the episode's array names in order),
    │   │   │                          has_reward (bool)
    │   │   ├── actions         (T, k)  = action
    │   │   ├── states          (T, ·)  = [q, qd] concatenated when q exists (qd if present), else tcp_pose
    │   │   ├── obs/<name>      (T, …)  every array except action and reward (time_s, tcp_pose, q, qd, ...)
    │   │   ├── next_obs/<name> (T, …)  obs shifted by one sample, the last row repeated
    │   │   ├── rewards         (T,)    the ``reward`` array (its dtype) or float64 zeros
    │   │   └── dones           (T,)    int64, 1 at the last sample, else 0
    │   ├── demo_1/ ...
    └── mask/
        ├── train               (·,) bytes: demo names
        └── valid               (·,) bytes: demo names

Every per-demo dataset is gzip-compressed and keeps its dtype. Split (deterministic, by demo index ``i``):
``demo_i`` is validation iff ``(i + 1) % 10 == 0``; with 2 to 9 demos (none selected by that rule) the last demo
is validation; a single demo goes to train (``valid`` is empty). Loading uses ``actions``, ``obs/*``, ``rewards``
(when ``has_reward``) and the attrs; ``states``, ``next_obs`` and ``dones`` are derived and ignored.

LeRobot-v3-style dataset directory (:func:`save_lerobot`)
--------------------------------------------------------
::

    root/
    ├── meta/info.json      codebase_version "v3.0", fps, robot_type, total_episodes, total_frames, total_tasks,
    │                       chunks_size 1000, data_files_size_in_mb, splits, data_path, video_path (null),
    │                       features {column: {dtype, shape, names, source_array, source_shape}}
    ├── meta/tasks.parquet  task_index (int64), task (string)
    ├── meta/episodes/chunk-000/file-000.parquet
    │                       episode_index, length, task, task_index, mapping, success, reason (null for None),
    │                       seed, robot, arm_id, fps, meta (JSON), dataset_from_index, dataset_to_index,
    │                       data/chunk_index, data/file_index
    ├── meta/stats.json     {column: {min, max, mean, std, count}} per dimension over all frames
    └── data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet
                            one row per frame: the feature columns, then timestamp (float32,
                            frame_index / fps, s), frame_index, episode_index, index (global), task_index (int64)

Columns: ``q`` → ``observation.state``, ``qd`` → ``observation.velocity``, ``action`` → ``action``, any other
array ``x`` → ``observation.x`` (e.g. ``observation.tcp_pose``, ``observation.wrench``, ``observation.time_s``).
A (T,) array is a scalar column (feature shape ``[1]``); a (T, d1, …) array a fixed-size list column of
``d1·…`` values (feature shape ``[d1, …]``). ``dtype`` is the array's exact NumPy dtype, ``source_array`` its
name and ``source_shape`` its trailing shape, so loading reconstructs arrays and dtypes exactly. All episodes must
share fps, array names, dtypes and trailing shapes. Episodes are never split across data files: a new file
(``file_index + 1``; chunk ``+1`` every ``chunks_size`` files) starts before an episode that would push the
current file past ``max_rows_per_file`` (default: rows of 100 MB uncompressed), so only a single episode larger
than the budget can exceed it.

Both writers are atomic (a temporary file/directory next to the destination, then ``os.replace``).
``h5py`` and ``pyarrow`` are imported lazily.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray

from visuomotor.contact.demonstrations import Episode as ContactEpisode
from visuomotor.io import atomic_path, chmod_default

__all__ = [
    "CONVENTIONAL_ARRAYS",
    "LEROBOT_CODEBASE_VERSION",
    "PHASES",
    "PHASE_NONE",
    "REQUIRED_ARRAYS",
    "ROBOMIMIC_FORMAT",
    "Recorder",
    "RecordingFormatError",
    "TeleopEpisode",
    "from_contact_demonstrations",
    "load_lerobot",
    "load_robomimic",
    "robomimic_env_args",
    "save_lerobot",
    "save_robomimic",
    "to_contact_demonstrations",
]

Scalar = bool | int | float | str
PHASES: tuple[str, ...] = ("coarse", "fine", "action", "place")
PHASE_NONE = -1
REQUIRED_ARRAYS: tuple[str, ...] = ("time_s", "tcp_pose", "action")
#: conventional array → (trailing shape, ``None`` = any size; allowed dtype kinds; description with units)
CONVENTIONAL_ARRAYS: dict[str, tuple[tuple[int | None, ...], str, str]] = {
    "time_s": ((), "f", "sample time (s)"),
    "tcp_pose": ((7,), "biuf", "TCP position (m) + quaternion (w, x, y, z), world frame"),
    "action": ((None,), "biuf", "commanded slave reference"),
    "q": ((None,), "biuf", "joint positions (rad)"),
    "qd": ((None,), "biuf", "joint velocities (rad/s)"),
    "wrench": ((6,), "biuf", "TCP force (N) and torque (N·m), world axes"),
    "device": ((None,), "biuf", "master device state"),
    "buttons": ((None,), "b", "master device buttons"),
    "phase": ((), "iu", "phase index into PHASES, -1 none"),
    "reward": ((), "biuf", "reward"),
}
_NUMERIC_KINDS = "biuf"

ROBOMIMIC_FORMAT = "visuomotor-teleop-robomimic"
ROBOMIMIC_VERSION = 1
_ROBOMIMIC_GYM_ENV_TYPE = 2  # robomimic EnvType.GYM_TYPE
_GZIP_LEVEL = 4

LEROBOT_CODEBASE_VERSION = "v3.0"
LEROBOT_CHUNKS_SIZE = 1000
LEROBOT_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
_EPISODES_PATH = "meta/episodes/chunk-000/file-000.parquet"
_LEROBOT_RENAMES = {"q": "observation.state", "qd": "observation.velocity", "action": "action"}
_LEROBOT_NAMES: dict[str, list[str]] = {
    "tcp_pose": ["x", "y", "z", "qw", "qx", "qy", "qz"],
    "wrench": ["fx", "fy", "fz", "tx", "ty", "tz"],
}
_BOOKKEEPING = ("timestamp", "frame_index", "episode_index", "index", "task_index")


class RecordingFormatError(ValueError):
    """An episode, recorder row or stored recording does not follow the formats of this module."""


# ----------------------------------------------------------------------------------------------------------------
# the episode
# ----------------------------------------------------------------------------------------------------------------
def _scalar(where: str, key: object, v: object) -> Scalar:
    if not isinstance(key, str) or not key:
        raise RecordingFormatError(f"{where}: meta keys must be non-empty strings, got {key!r}")
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, (bool, int, float, str)):
        return v
    raise RecordingFormatError(f"{where}: meta[{key!r}] must be a scalar bool/int/float/str, got {type(v).__name__}")


def _check_array(where: str, name: str, a: NDArray[Any]) -> None:
    if not isinstance(name, str) or not name or "/" in name:
        raise RecordingFormatError(f"{where}: array names must be non-empty strings without '/', got {name!r}")
    if a.ndim == 0 or a.dtype.kind not in _NUMERIC_KINDS:
        raise RecordingFormatError(
            f"{where}: array {name!r} must be a numeric/bool array (T, ...), got dtype {a.dtype}, shape {a.shape}"
        )
    if any(d < 1 for d in a.shape[1:]):
        raise RecordingFormatError(f"{where}: array {name!r} needs trailing dimensions ≥ 1, got shape {a.shape}")
    if name not in CONVENTIONAL_ARRAYS:
        return
    trailing, kinds, what = CONVENTIONAL_ARRAYS[name]
    got = a.shape[1:]
    if len(got) != len(trailing) or any(w is not None and w != g for w, g in zip(trailing, got)):
        want = "(T," + "".join(f" {'n' if w is None else w}," for w in trailing).rstrip(",") + ")"
        raise RecordingFormatError(f"{where}: array {name!r} ({what}) must have shape {want}, got {a.shape}")
    if a.dtype.kind not in kinds:
        kind_names = {"f": "float", "b": "bool", "iu": "integer", "biuf": "numeric/bool"}[kinds]
        raise RecordingFormatError(f"{where}: array {name!r} ({what}) must have a {kind_names} dtype, got {a.dtype}")


def _check_conventional_values(where: str, arrays: Mapping[str, NDArray[Any]]) -> None:
    t = arrays["time_s"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise RecordingFormatError(f"{where}: array 'time_s' must be finite and non-decreasing (s)")
    if "q" in arrays and "qd" in arrays and arrays["q"].shape != arrays["qd"].shape:
        raise RecordingFormatError(
            f"{where}: arrays 'q' and 'qd' must have the same shape (T, n), got {arrays['q'].shape} and "
            f"{arrays['qd'].shape}"
        )
    if "phase" in arrays:
        p = arrays["phase"]
        if np.any((p < PHASE_NONE) | (p >= len(PHASES))):
            raise RecordingFormatError(
                f"{where}: array 'phase' must lie in [-1, {len(PHASES) - 1}] (-1 none, else index into {PHASES})"
            )


@dataclass(eq=False)
class TeleopEpisode:
    """One recorded episode: equal-length arrays (see the module docstring for names, shapes and units) plus
    scalar metadata. ``len(episode)`` is the number of samples ``T``; ``==`` compares arrays (values, dtypes,
    shapes; NaN equals NaN) and metadata."""

    arrays: dict[str, NDArray[Any]]
    task: str
    mapping: str
    robot: str
    arm_id: str
    fps: float
    success: bool = False
    reason: str | None = None
    seed: int = 0
    meta: dict[str, Scalar] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def name(self) -> str:
        """A short label used in error messages."""
        return f"episode(task={self.task!r}, arm_id={self.arm_id!r})"

    def validate(self, where: str | None = None) -> int:
        """Check and normalise arrays and metadata; return ``T``. Raises :class:`RecordingFormatError`."""
        where = where or self.name
        self._validate_metadata(where)
        if not isinstance(self.arrays, Mapping):
            raise RecordingFormatError(f"{where}: arrays must be a dict of name → array")
        self.arrays = {k: np.asarray(v) for k, v in self.arrays.items()}
        missing = [k for k in REQUIRED_ARRAYS if k not in self.arrays]
        if missing:
            raise RecordingFormatError(f"{where}: missing required array(s) {missing}; required: {REQUIRED_ARRAYS}")
        for k, a in self.arrays.items():
            _check_array(where, k, a)
        lengths = {k: int(a.shape[0]) for k, a in self.arrays.items()}
        if len(set(lengths.values())) != 1:
            raise RecordingFormatError(f"{where}: arrays must have equal length along axis 0, got {lengths}")
        if lengths["time_s"] < 1:
            raise RecordingFormatError(f"{where}: an episode needs at least one sample (T ≥ 1), got T = 0")
        _check_conventional_values(where, self.arrays)
        return lengths["time_s"]

    def _validate_metadata(self, where: str) -> None:
        for key in ("task", "mapping", "robot", "arm_id"):
            if not isinstance(getattr(self, key), str):
                raise RecordingFormatError(f"{where}: {key} must be a str, got {getattr(self, key)!r}")
        fps = self.fps
        if isinstance(fps, (bool, np.bool_)) or not isinstance(fps, (int, float, np.integer, np.floating)) or not (
            math.isfinite(float(fps)) and float(fps) > 0.0
        ):
            raise RecordingFormatError(f"{where}: fps must be a finite number > 0 (Hz), got {fps!r}")
        self.fps = float(fps)
        if not isinstance(self.success, (bool, np.bool_)):
            raise RecordingFormatError(f"{where}: success must be a bool, got {self.success!r}")
        self.success = bool(self.success)
        if self.reason is not None and not isinstance(self.reason, str):
            raise RecordingFormatError(f"{where}: reason must be a str or None, got {self.reason!r}")
        self.reason = self.reason or None
        if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, (int, np.integer)):
            raise RecordingFormatError(f"{where}: seed must be an int, got {self.seed!r}")
        self.seed = int(self.seed)
        if not isinstance(self.meta, Mapping):
            raise RecordingFormatError(f"{where}: meta must be a dict of scalars, got {type(self.meta).__name__}")
        self.meta = {k: _scalar(where, k, v) for k, v in self.meta.items()}

    def __len__(self) -> int:
        return int(self.arrays["time_s"].shape[0])

    def metadata(self) -> dict[str, Any]:
        """The metadata fields as a dict (``meta`` copied), suitable for ``TeleopEpisode(arrays, **metadata)``."""
        return {
            "task": self.task, "mapping": self.mapping, "robot": self.robot, "arm_id": self.arm_id,
            "fps": self.fps, "success": self.success, "reason": self.reason, "seed": self.seed,
            "meta": dict(self.meta),
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TeleopEpisode):
            return NotImplemented
        if self.metadata() != other.metadata() or self.arrays.keys() != other.arrays.keys():
            return False
        return all(_arrays_identical(a, other.arrays[k]) for k, a in self.arrays.items())


def _arrays_identical(a: NDArray[Any], b: NDArray[Any]) -> bool:
    if a.dtype != b.dtype or a.shape != b.shape:
        return False
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))


def _validated(episodes: Iterable[TeleopEpisode]) -> list[TeleopEpisode]:
    eps = list(episodes)
    if not eps:
        raise RecordingFormatError("no episodes to save (need at least one TeleopEpisode)")
    for i, ep in enumerate(eps):
        if not isinstance(ep, TeleopEpisode):
            raise RecordingFormatError(f"episode {i}: expected a TeleopEpisode, got {type(ep).__name__}")
        ep.validate(f"episode {i} ({ep.name})")
    return eps


# ----------------------------------------------------------------------------------------------------------------
# the recorder
# ----------------------------------------------------------------------------------------------------------------
_DEFAULT_DTYPES: dict[str, DTypeLike] = {"buttons": np.bool_, "phase": np.int8}


class Recorder:
    """Per-step recording into preallocated NumPy buffers for a control loop.

    Args:
        fields: array name → per-sample shape, e.g. ``{"time_s": (), "q": (6,), "tcp_pose": (7,)}``.
        dtypes: optional array name → dtype; default float64, ``buttons`` bool, ``phase`` int8.
        capacity: initial number of rows; buffers double when full (amortised O(1) per row).
        decimate: keep every ``decimate``-th call of :meth:`record` (the 1st, (k+1)-th, ...).

    :meth:`record` copies one row into every buffer (NumPy assignment semantics: a value is broadcast to the
    field's shape, a wrong size raises). Every call must give exactly the configured fields.
    """

    def __init__(
        self,
        fields: Mapping[str, tuple[int, ...]],
        dtypes: Mapping[str, DTypeLike] | None = None,
        capacity: int = 1024,
        decimate: int = 1,
    ) -> None:
        if not fields:
            raise RecordingFormatError("Recorder needs at least one field")
        if int(capacity) < 1 or int(decimate) < 1:
            raise RecordingFormatError(f"capacity and decimate must be ≥ 1, got {capacity} and {decimate}")
        dtypes = dict(dtypes or {})
        unknown = set(dtypes) - set(fields)
        if unknown:
            raise RecordingFormatError(f"dtypes given for unknown field(s) {sorted(unknown)}")
        self.shapes: dict[str, tuple[int, ...]] = {k: tuple(int(d) for d in s) for k, s in fields.items()}
        self.dtypes: dict[str, np.dtype[Any]] = {
            k: np.dtype(dtypes.get(k, _DEFAULT_DTYPES.get(k, np.float64))) for k in self.shapes
        }
        self.decimate = int(decimate)
        self._keys = frozenset(self.shapes)
        self._capacity = int(capacity)
        self._buffers = {k: np.empty((self._capacity, *s), self.dtypes[k]) for k, s in self.shapes.items()}
        self._n = 0
        self._calls = 0

    @property
    def capacity(self) -> int:
        """Rows the buffers hold before they next grow."""
        return self._capacity

    @property
    def calls(self) -> int:
        """Calls of :meth:`record` since construction/:meth:`clear` (including decimated ones)."""
        return self._calls

    def __len__(self) -> int:
        return self._n

    def _grow(self) -> None:
        self._capacity *= 2
        for k, old in self._buffers.items():
            new = np.empty((self._capacity, *old.shape[1:]), old.dtype)
            new[: self._n] = old[: self._n]
            self._buffers[k] = new

    def record(self, **values: Any) -> bool:
        """Store one row (every field by name); return whether it was kept (``False`` when decimated)."""
        c = self._calls
        self._calls = c + 1
        if c % self.decimate:
            return False
        if values.keys() != self._keys:
            raise self._fields_error(values)
        n = self._n
        if n == self._capacity:
            self._grow()
        bufs = self._buffers
        try:
            for k, v in values.items():
                bufs[k][n] = v
        except (ValueError, TypeError) as exc:
            raise RecordingFormatError(
                f"Recorder.record: field {k!r} expects shape {self.shapes[k]} ({self.dtypes[k]}), got {v!r:.80}"
            ) from exc
        self._n = n + 1
        return True

    def _fields_error(self, values: Mapping[str, Any]) -> RecordingFormatError:
        missing, extra = sorted(self._keys - values.keys()), sorted(values.keys() - self._keys)
        return RecordingFormatError(f"Recorder.record: missing field(s) {missing}, unknown field(s) {extra}")

    def arrays(self) -> dict[str, NDArray[Any]]:
        """Trimmed copies of the recorded rows."""
        return {k: b[: self._n].copy() for k, b in self._buffers.items()}

    def episode(self, **metadata: Any) -> TeleopEpisode:
        """A :class:`TeleopEpisode` of the rows so far (copies) with ``metadata`` (``task``, ``mapping``,
        ``robot``, ``arm_id``, ``fps`` = rate of the *stored* rows, ...). Without a ``time_s`` field,
        ``time_s = arange(T) / fps``."""
        arrays = self.arrays()
        if "time_s" not in arrays and "fps" in metadata:
            arrays = {"time_s": np.arange(self._n) / float(metadata["fps"]), **arrays}
        return TeleopEpisode(arrays, **metadata)

    def clear(self) -> None:
        """Forget the rows (buffers and capacity are kept) and reset the call counter."""
        self._n = 0
        self._calls = 0

    @staticmethod
    def benchmark(n: int = 10_000, n_fields: int = 10, width: int = 7) -> float:
        """Mean wall time (s) of one :meth:`record` call with ``n_fields`` (``width``,) float64 fields given as
        NumPy arrays, over ``n`` calls (capacity growth included)."""
        names = [f"f{i}" for i in range(n_fields)]
        rec = Recorder({k: (width,) for k in names}, capacity=64)
        row = {k: np.full(width, float(i)) for i, k in enumerate(names)}
        t0 = time.perf_counter()
        for _ in range(int(n)):
            rec.record(**row)
        return (time.perf_counter() - t0) / max(int(n), 1)


# ----------------------------------------------------------------------------------------------------------------
# shared file helpers
# ----------------------------------------------------------------------------------------------------------------
def _h5py() -> Any:
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("robomimic files need h5py: pip install h5py") from exc
    return h5py


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("LeRobot datasets need pyarrow: pip install pyarrow") from exc
    return pa, pq


def _json_object(where: str, text: Any) -> Any:
    try:
        return json.loads(text)
    except (TypeError, json.JSONDecodeError) as exc:
        raise RecordingFormatError(f"{where}: not valid JSON: {text!r:.80}") from exc


def _py(v: Any) -> Any:
    """HDF5/Arrow attribute value → Python scalar."""
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    return v.item() if isinstance(v, np.generic) else v


def _episode_from_record(where: str, arrays: dict[str, NDArray[Any]], rec: Mapping[str, Any]) -> TeleopEpisode:
    """Rebuild an episode from stored arrays and a metadata record (str fields, fps, success, reason, seed, meta)."""
    try:
        meta = _json_object(f"{where} meta", rec["meta"])
        if not isinstance(meta, dict):
            raise RecordingFormatError(f"{where}: meta must be a JSON object")
        return TeleopEpisode(
            arrays, task=_py(rec["task"]), mapping=_py(rec["mapping"]), robot=_py(rec["robot"]),
            arm_id=_py(rec["arm_id"]), fps=_py(rec["fps"]), success=bool(_py(rec["success"])),
            reason=_py(rec["reason"]) or None, seed=_py(rec["seed"]), meta=meta,
        )
    except KeyError as exc:
        raise RecordingFormatError(f"{where}: missing metadata {exc}") from exc


# ----------------------------------------------------------------------------------------------------------------
# robomimic-style HDF5
# ----------------------------------------------------------------------------------------------------------------
def _valid_indices(n: int) -> list[int]:
    """Deterministic ~10 % validation split by demo index (see the module docstring)."""
    valid = [i for i in range(n) if (i + 1) % 10 == 0]
    return valid if valid or n < 2 else [n - 1]


def _env_args(env_args: Mapping[str, Any] | None, eps: Sequence[TeleopEpisode]) -> str:
    args: dict[str, Any] = {
        "env_name": eps[0].task or "visuomotor-teleop",
        "env_type": _ROBOMIMIC_GYM_ENV_TYPE,
        "env_kwargs": {"robot": eps[0].robot, "fps": eps[0].fps},
    }
    args.update(dict(env_args or {}))
    if not isinstance(args["env_name"], str) or not isinstance(args["env_kwargs"], dict):
        raise RecordingFormatError(f"env_args: env_name must be a str and env_kwargs a dict, got {args!r:.120}")
    try:
        return json.dumps(args)
    except (TypeError, ValueError) as exc:
        raise RecordingFormatError(f"env_args must be JSON-serialisable: {exc}") from exc


def _states(arrays: Mapping[str, NDArray[Any]]) -> NDArray[Any]:
    if "q" not in arrays:
        return arrays["tcp_pose"]
    parts = [arrays["q"]] + ([arrays["qd"]] if "qd" in arrays else [])
    return np.concatenate(parts, axis=1)


def _next(a: NDArray[Any]) -> NDArray[Any]:
    return np.concatenate([a[1:], a[-1:]], axis=0)


def _write_demo(g: Any, ep: TeleopEpisode) -> None:
    T = len(ep)

    def ds(name: str, data: NDArray[Any]) -> None:
        g.create_dataset(name, data=np.ascontiguousarray(data), compression="gzip",
                         compression_opts=_GZIP_LEVEL, shuffle=True)

    a = ep.arrays
    ds("actions", a["action"])
    ds("states", _states(a))
    for name, arr in a.items():
        if name not in ("action", "reward"):
            ds(f"obs/{name}", arr)
            ds(f"next_obs/{name}", _next(arr))
    ds("rewards", a["reward"] if "reward" in a else np.zeros(T))
    dones = np.zeros(T, np.int64)
    dones[-1] = 1
    ds("dones", dones)
    md = ep.metadata()
    md["reason"] = md["reason"] or ""
    md["meta"] = json.dumps(md["meta"])
    g.attrs.update({"num_samples": T, **md, "arrays": json.dumps(list(a)), "has_reward": "reward" in a})


def save_robomimic(
    path: str | os.PathLike[str],
    episodes: Iterable[TeleopEpisode],
    env_args: Mapping[str, Any] | None = None,
) -> Path:
    """Write episodes atomically as a robomimic-style HDF5 file (layout in the module docstring).

    Args:
        path: destination file (``*.hdf5``); parent directories are created.
        episodes: at least one :class:`TeleopEpisode`.
        env_args: overrides of the ``data`` attr ``env_args``; defaults ``env_name`` = first task,
            ``env_type`` = 2 (robomimic ``EnvType.GYM_TYPE``), ``env_kwargs`` = {robot, fps}.

    Returns:
        The path written.
    """
    h5py = _h5py()
    eps = _validated(episodes)
    env_json = _env_args(env_args, eps)
    names = [f"demo_{i}" for i in range(len(eps))]
    valid = set(_valid_indices(len(eps)))
    dest = Path(path)
    with atomic_path(dest) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": ROBOMIMIC_FORMAT, "version": ROBOMIMIC_VERSION})
        data = f.create_group("data")
        data.attrs.update({"total": sum(len(e) for e in eps), "env_args": env_json})
        for name, ep in zip(names, eps):
            _write_demo(data.create_group(name), ep)
        width = max(len(n) for n in names)
        for split, keep in (("train", False), ("valid", True)):
            chosen = [n.encode() for i, n in enumerate(names) if (i in valid) == keep]
            f.create_dataset(f"mask/{split}", data=np.array(chosen, dtype=f"S{width}"))
    return dest


def _demo_index(where: str, name: str) -> int:
    if not name.startswith("demo_") or not name[5:].isdigit():
        raise RecordingFormatError(f"{where}: unexpected group 'data/{name}' (expected demo_<int>)")
    return int(name[5:])


def _read_demo(where: str, g: Any) -> TeleopEpisode:
    attrs = {k: _py(v) for k, v in g.attrs.items()}
    if "arrays" not in attrs:
        raise RecordingFormatError(f"{where}: missing attr 'arrays' (not written by save_robomimic?)")
    arrays: dict[str, NDArray[Any]] = {}
    for name in _json_object(f"{where} attr 'arrays'", attrs["arrays"]):
        if name == "action":
            key = "actions"
        elif name == "reward" and attrs.get("has_reward"):
            key = "rewards"
        else:
            key = f"obs/{name}"
        if key not in g:
            raise RecordingFormatError(f"{where}: missing dataset '{key}' for array {name!r}")
        arrays[name] = g[key][()]
    ep = _episode_from_record(where, arrays, attrs)
    if attrs.get("num_samples") != len(ep):
        raise RecordingFormatError(f"{where}: num_samples = {attrs.get('num_samples')} but arrays have T = {len(ep)}")
    return ep


def load_robomimic(path: str | os.PathLike[str]) -> list[TeleopEpisode]:
    """Read a file written by :func:`save_robomimic`; episodes come back exactly (arrays, dtypes, metadata) in
    demo-index order. Raises ``FileNotFoundError`` or :class:`RecordingFormatError`."""
    h5py = _h5py()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"robomimic file not found: {p}")
    if not h5py.is_hdf5(p):
        raise RecordingFormatError(f"{p}: not an HDF5 file")
    with h5py.File(p, "r") as f:
        if "data" not in f:
            raise RecordingFormatError(f"{p}: missing group '/data'")
        data = f["data"]
        names = sorted(data.keys(), key=lambda n: _demo_index(str(p), n))
        return [_read_demo(f"{p}: data/{n}", data[n]) for n in names]


def robomimic_env_args(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The decoded ``data`` attr ``env_args`` of a robomimic-style file."""
    with _h5py().File(Path(path), "r") as f:
        return dict(_json_object(f"{path}: data attr env_args", _py(f["data"].attrs["env_args"])))


# ----------------------------------------------------------------------------------------------------------------
# LeRobot-v3-style dataset
# ----------------------------------------------------------------------------------------------------------------
def _column_name(array: str) -> str:
    return _LEROBOT_RENAMES.get(array, f"observation.{array}")


def _feature_names(array: str, trailing: tuple[int, ...]) -> list[str] | None:
    if array in _LEROBOT_NAMES:
        return list(_LEROBOT_NAMES[array])
    if array in ("q", "qd") and len(trailing) == 1:
        return [f"{array}{i}" for i in range(trailing[0])]
    return None


def _schema(eps: Sequence[TeleopEpisode]) -> dict[str, tuple[str, np.dtype[Any], tuple[int, ...]]]:
    """Column → (array, dtype, trailing shape), identical for all episodes (checked)."""
    first = {k: (a.dtype, a.shape[1:]) for k, a in eps[0].arrays.items()}
    for i, ep in enumerate(eps[1:], start=1):
        got = {k: (a.dtype, a.shape[1:]) for k, a in ep.arrays.items()}
        if got != first:
            raise RecordingFormatError(
                f"episode {i}: a LeRobot dataset needs the same arrays/dtypes/trailing shapes in every episode; "
                f"episode 0 has {first}, episode {i} has {got}"
            )
    cols = {_column_name(k): (k, dt, sh) for k, (dt, sh) in first.items()}
    if len(cols) != len(first):
        raise RecordingFormatError(
            f"arrays {sorted(first)} map to clashing LeRobot columns "
            "(q ↔ observation.state, qd ↔ observation.velocity, x ↔ observation.x)"
        )
    return cols


def _common_fps(eps: Sequence[TeleopEpisode]) -> float:
    fps = {ep.fps for ep in eps}
    if len(fps) != 1:
        raise RecordingFormatError(f"all episodes of a LeRobot dataset must share one fps (Hz), got {sorted(fps)}")
    return fps.pop()


def _file_plan(lengths: Sequence[int], max_rows: int) -> list[int]:
    """Data-file number (0, 1, ...) of every episode; a new file starts before an episode that would overflow."""
    plan, file_no, rows = [], 0, 0
    for n in lengths:
        if rows and rows + n > max_rows:
            file_no, rows = file_no + 1, 0
        plan.append(file_no)
        rows += n
    return plan


def _default_max_rows(schema: Mapping[str, tuple[str, np.dtype[Any], tuple[int, ...]]], mb: float) -> int:
    row_bytes = 4 + 4 * 8 + sum(dt.itemsize * math.prod(sh) for _, dt, sh in schema.values())
    return max(1, int(mb * 1e6 // row_bytes))


def _arrow_column(a: NDArray[Any]) -> Any:
    pa, _ = _pyarrow()
    if a.ndim == 1:
        return pa.array(a)
    flat = np.ascontiguousarray(a).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat), int(math.prod(a.shape[1:])))


def _numpy_column(col: Any, dtype: np.dtype[Any], trailing: tuple[int, ...]) -> NDArray[Any]:
    arr = col.combine_chunks() if hasattr(col, "combine_chunks") else col
    if trailing:
        values = arr.flatten().to_numpy(zero_copy_only=False)
        return values.astype(dtype, copy=False).reshape((len(arr), *trailing))
    return arr.to_numpy(zero_copy_only=False).astype(dtype, copy=False)


def _stats(columns: Mapping[str, NDArray[Any]]) -> dict[str, dict[str, list[float] | list[int]]]:
    out: dict[str, dict[str, list[float] | list[int]]] = {}
    for name, a in columns.items():
        x = a.reshape(a.shape[0], -1).astype(np.float64)
        out[name] = {"min": x.min(0).tolist(), "max": x.max(0).tolist(), "mean": x.mean(0).tolist(),
                     "std": x.std(0).tolist(), "count": [int(x.shape[0])]}
    return out


def _features(schema: Mapping[str, tuple[str, np.dtype[Any], tuple[int, ...]]]) -> dict[str, dict[str, Any]]:
    feats: dict[str, dict[str, Any]] = {
        col: {"dtype": dt.name, "shape": list(sh) or [1], "names": _feature_names(arr, sh),
              "source_array": arr, "source_shape": list(sh)}
        for col, (arr, dt, sh) in schema.items()
    }
    feats["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for col in _BOOKKEEPING[1:]:
        feats[col] = {"dtype": "int64", "shape": [1], "names": None}
    return feats


def _episodes_table(eps: Sequence[TeleopEpisode], task_index: Mapping[str, int], plan: Sequence[int]) -> Any:
    pa, _ = _pyarrow()
    ends = np.cumsum([len(e) for e in eps])
    rows: dict[str, list[Any]] = {
        "episode_index": list(range(len(eps))), "length": [len(e) for e in eps],
        "task": [e.task for e in eps], "task_index": [task_index[e.task] for e in eps],
        "mapping": [e.mapping for e in eps], "success": [e.success for e in eps],
        "reason": [e.reason for e in eps], "seed": [e.seed for e in eps], "robot": [e.robot for e in eps],
        "arm_id": [e.arm_id for e in eps], "fps": [e.fps for e in eps],
        "meta": [json.dumps(e.meta) for e in eps],
        "dataset_from_index": (ends - [len(e) for e in eps]).tolist(), "dataset_to_index": ends.tolist(),
        "data/chunk_index": [f // LEROBOT_CHUNKS_SIZE for f in plan],
        "data/file_index": [f % LEROBOT_CHUNKS_SIZE for f in plan],
    }
    strings = {"task", "mapping", "reason", "robot", "arm_id", "meta"}
    types = {k: pa.string() if k in strings else pa.int64() for k in rows}
    types.update({"fps": pa.float64(), "success": pa.bool_()})
    return pa.table({k: pa.array(v, type=types[k]) for k, v in rows.items()})


def _frame_columns(eps: Sequence[TeleopEpisode], schema: Mapping[str, tuple[str, np.dtype[Any], tuple[int, ...]]],
                   task_index: Mapping[str, int], fps: float) -> dict[str, NDArray[Any]]:
    """Every column over all frames, in dataset order (features, then bookkeeping)."""
    lengths = np.array([len(e) for e in eps])
    starts = np.cumsum(lengths) - lengths
    total = int(lengths.sum())
    frame = np.arange(total) - np.repeat(starts, lengths)
    cols = {col: np.concatenate([e.arrays[arr] for e in eps]) for col, (arr, _, _) in schema.items()}
    cols["timestamp"] = (frame / fps).astype(np.float32)
    cols["frame_index"] = frame.astype(np.int64)
    cols["episode_index"] = np.repeat(np.arange(len(eps), dtype=np.int64), lengths)
    cols["index"] = np.arange(total, dtype=np.int64)
    cols["task_index"] = np.repeat(np.array([task_index[e.task] for e in eps], np.int64), lengths)
    return cols


def _write_data_files(tmp: Path, cols: Mapping[str, NDArray[Any]], lengths: Sequence[int],
                      plan: Sequence[int]) -> None:
    pa, pq = _pyarrow()
    file_of_row = np.repeat(np.asarray(plan), lengths)
    bounds = np.searchsorted(file_of_row, np.arange(plan[-1] + 2))
    for f in range(plan[-1] + 1):
        lo, hi = int(bounds[f]), int(bounds[f + 1])
        rel = LEROBOT_DATA_PATH.format(chunk_index=f // LEROBOT_CHUNKS_SIZE, file_index=f % LEROBOT_CHUNKS_SIZE)
        out = tmp / rel
        out.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table({k: _arrow_column(v[lo:hi]) for k, v in cols.items()}), out)


def _write_lerobot_tree(tmp: Path, eps: Sequence[TeleopEpisode], max_rows: int | None, max_mb: float) -> None:
    pa, pq = _pyarrow()
    fps = _common_fps(eps)
    schema = _schema(eps)
    tasks = list(dict.fromkeys(e.task for e in eps))
    task_index = {t: i for i, t in enumerate(tasks)}
    lengths = [len(e) for e in eps]
    budget = int(max_rows) if max_rows is not None else _default_max_rows(schema, max_mb)
    if budget < 1:
        raise RecordingFormatError(f"max_rows_per_file must be ≥ 1, got {max_rows}")
    plan = _file_plan(lengths, budget)
    cols = _frame_columns(eps, schema, task_index, fps)
    _write_data_files(tmp, cols, lengths, plan)
    (tmp / "meta/episodes/chunk-000").mkdir(parents=True)
    pq.write_table(pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()),
                             "task": pa.array(tasks, pa.string())}), tmp / "meta/tasks.parquet")
    pq.write_table(_episodes_table(eps, task_index, plan), tmp / _EPISODES_PATH)
    robots = sorted({e.robot for e in eps})
    info = {
        "codebase_version": LEROBOT_CODEBASE_VERSION, "robot_type": robots[0] if len(robots) == 1 else "mixed",
        "total_episodes": len(eps), "total_frames": int(sum(lengths)), "total_tasks": len(tasks),
        "chunks_size": LEROBOT_CHUNKS_SIZE, "data_files_size_in_mb": max_mb,
        "fps": int(fps) if float(fps).is_integer() else fps, "splits": {"train": f"0:{len(eps)}"},
        "data_path": LEROBOT_DATA_PATH, "video_path": None, "features": _features(schema),
    }
    (tmp / "meta/info.json").write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    (tmp / "meta/stats.json").write_text(json.dumps(_stats(cols), indent=2) + "\n", encoding="utf-8")


def _check_destination(root: Path, overwrite: bool) -> None:
    if root.exists() and not root.is_dir():
        raise FileExistsError(f"{root} exists and is not a directory")
    if root.is_dir() and any(root.iterdir()) and not overwrite:
        raise FileExistsError(f"{root} exists and is not empty; pass overwrite=True to replace it")


def _move_into_place(tmp: Path, root: Path) -> None:
    if root.is_dir() and not any(root.iterdir()):
        root.rmdir()
    if not root.exists():
        os.replace(tmp, root)
        return
    old = root.with_name(f".{root.name}.old-{uuid.uuid4().hex}")
    os.replace(root, old)
    os.replace(tmp, root)
    shutil.rmtree(old, ignore_errors=True)


def save_lerobot(
    root: str | os.PathLike[str],
    episodes: Iterable[TeleopEpisode],
    *,
    overwrite: bool = False,
    max_rows_per_file: int | None = None,
    max_file_size_mb: float = 100.0,
) -> Path:
    """Write episodes as a LeRobot-v3-style dataset directory (layout in the module docstring).

    Args:
        root: dataset directory; built in a temporary directory next to it, then renamed into place.
        episodes: at least one :class:`TeleopEpisode`; all with the same fps (Hz) and array schema.
        overwrite: replace an existing non-empty ``root`` (otherwise ``FileExistsError``).
        max_rows_per_file: data-file row budget; default = rows of ``max_file_size_mb`` uncompressed.
        max_file_size_mb: data-file size budget (MB, 10⁶ bytes) for the default row budget.

    Returns:
        ``root``.
    """
    eps = _validated(episodes)
    _common_fps(eps)
    _schema(eps)
    dest = Path(root)
    _check_destination(dest, overwrite)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    try:
        chmod_default(tmp, 0o777)
        _write_lerobot_tree(tmp, eps, max_rows_per_file, float(max_file_size_mb))
        _move_into_place(tmp, dest)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return dest


def _read_info(root: Path) -> dict[str, Any]:
    p = root / "meta/info.json"
    if not p.is_file():
        raise FileNotFoundError(f"LeRobot dataset info not found: {p}")
    info = _json_object(str(p), p.read_text(encoding="utf-8"))
    if not isinstance(info, dict) or info.get("codebase_version") != LEROBOT_CODEBASE_VERSION:
        raise RecordingFormatError(f"{p}: codebase_version must be {LEROBOT_CODEBASE_VERSION!r}")
    return info


def load_lerobot(root: str | os.PathLike[str]) -> list[TeleopEpisode]:
    """Read a dataset written by :func:`save_lerobot`; episodes come back exactly (arrays, dtypes, metadata) in
    episode-index order. Raises ``FileNotFoundError`` or :class:`RecordingFormatError`."""
    pa, pq = _pyarrow()
    base = Path(root)
    info = _read_info(base)
    ep_rows = pq.read_table(base / _EPISODES_PATH).sort_by("episode_index").to_pylist()
    files = sorted({(r["data/chunk_index"], r["data/file_index"]) for r in ep_rows})
    tables = [pq.read_table(base / info["data_path"].format(chunk_index=c, file_index=f)) for c, f in files]
    table = pa.concat_tables(tables) if tables else None
    if table is None or table.num_rows != info["total_frames"]:
        raise RecordingFormatError(f"{base}: data files hold {0 if table is None else table.num_rows} frames, "
                                   f"info.json says {info['total_frames']}")
    if not np.array_equal(_numpy_column(table["index"], np.dtype(np.int64), ()), np.arange(table.num_rows)):
        raise RecordingFormatError(f"{base}: data files' 'index' column is not 0..{table.num_rows - 1} in order")
    arrays = {
        spec["source_array"]: _numpy_column(table[col], np.dtype(spec["dtype"]), tuple(spec["source_shape"]))
        for col, spec in info["features"].items() if "source_array" in spec
    }
    return [
        _episode_from_record(f"{base}: episode {r['episode_index']}",
                             {k: a[r["dataset_from_index"]:r["dataset_to_index"]].copy() for k, a in arrays.items()},
                             r)
        for r in ep_rows
    ]


# ----------------------------------------------------------------------------------------------------------------
# chapter-4 demonstrations (visuomotor.contact.demonstrations)
# ----------------------------------------------------------------------------------------------------------------
_CONTACT_ARRAYS = ("tcp", "action", "observation", "reward", "force")
_META_PREFIX = "meta."


def _contact_attrs(ep: TeleopEpisode) -> dict[str, Scalar]:
    md = ep.metadata()
    attrs: dict[str, Scalar] = {k: v for k, v in md.items() if k != "meta"}
    attrs["reason"] = ep.reason or ""
    attrs.update({_META_PREFIX + k: v for k, v in ep.meta.items()})
    return attrs


def to_contact_demonstrations(episodes: Iterable[TeleopEpisode], *, keep_arrays: bool = True) -> list[ContactEpisode]:
    """Convert to chapter-4 :class:`visuomotor.contact.demonstrations.Episode` objects (for the TCP workspace
    hulls, ``save_episodes``, ``all_tcp_points``).

    ``tcp = tcp_pose[:, :3]`` (m), ``action = action[:, :3]`` (TCP target position, needs ``k ≥ 3``),
    ``force = wrench[:, :3]`` (N; zeros if absent), ``observation`` = the ``observation`` array if present else
    ``tcp_pose``, ``reward`` = the ``reward`` array or zeros. With ``keep_arrays`` every other array
    (``tcp_pose``, ``time_s``, ``q``, ...) is kept under its own name. Attrs: ``task``, ``mapping``, ``robot``,
    ``arm_id``, ``fps``, ``success``, ``reason`` (``""`` for None), ``seed`` and ``meta.<key>`` per meta entry.
    """
    out: list[ContactEpisode] = []
    for i, ep in enumerate(_validated(episodes)):
        a = ep.arrays
        if a["action"].shape[1] < 3:
            raise RecordingFormatError(f"episode {i}: 'action' needs ≥ 3 columns (TCP target position, m), "
                                       f"got shape {a['action'].shape}")
        T = len(ep)
        arrays = {
            "tcp": a["tcp_pose"][:, :3].copy(), "action": a["action"][:, :3].copy(),
            "observation": a.get("observation", a["tcp_pose"]).copy(),
            "reward": a["reward"].copy() if "reward" in a else np.zeros(T),
            "force": a["wrench"][:, :3].copy() if "wrench" in a else np.zeros((T, 3)),
        }
        if keep_arrays:
            arrays.update({k: v.copy() for k, v in a.items() if k not in _CONTACT_ARRAYS})
        out.append(ContactEpisode(arrays, _contact_attrs(ep)))
    return out


def _split_contact_attrs(attrs: Mapping[str, Any], defaults: Mapping[str, Any]) -> dict[str, Any]:
    md: dict[str, Any] = {k: attrs.get(k, v) for k, v in defaults.items()}
    meta = {k[len(_META_PREFIX):]: v for k, v in attrs.items() if k.startswith(_META_PREFIX)}
    meta.update({k: v for k, v in attrs.items() if k not in defaults and not k.startswith(_META_PREFIX)})
    md["meta"] = meta
    return md


def _pose_from_tcp(tcp: NDArray[Any]) -> NDArray[np.float64]:
    quat = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), (tcp.shape[0], 4))
    return np.concatenate([np.asarray(tcp, dtype=np.float64), quat], axis=1)


def from_contact_demonstrations(
    episodes: Iterable[ContactEpisode | Mapping[str, Any]],
    fps: float,
    *,
    task: str = "",
    mapping: str = "auto",
    robot: str = "",
    arm_id: str = "",
) -> list[TeleopEpisode]:
    """Convert chapter-4 demonstrations to :class:`TeleopEpisode` objects.

    ``tcp_pose = [tcp, 1, 0, 0, 0]`` (identity quaternion) and ``time_s = arange(T) / fps`` unless the episode
    carries ``tcp_pose`` / ``time_s`` arrays (as :func:`to_contact_demonstrations` writes them);
    ``wrench = [force, 0, 0, 0]`` (N, N·m) unless a ``wrench`` array exists; ``action``, ``observation`` and
    ``reward`` are kept; other arrays are copied. Metadata come from the attrs (``task`` ... ``seed``) with the
    keyword arguments as defaults; ``meta.<key>`` and all other attrs go to ``meta``. ``fps`` (Hz) is the
    episodes' sample rate.
    """
    defaults = {"task": task, "mapping": mapping, "robot": robot, "arm_id": arm_id,
                "success": False, "reason": None, "seed": 0}
    out: list[TeleopEpisode] = []
    for i, raw in enumerate(episodes):
        ep = ContactEpisode.from_mapping(raw)
        a = {k: np.asarray(v) for k, v in ep.arrays.items()}
        if "tcp" not in a or "action" not in a:
            raise RecordingFormatError(f"contact episode {i}: needs arrays 'tcp' (T, 3) and 'action' (T, 3)")
        T = a["tcp"].shape[0]
        arrays: dict[str, NDArray[Any]] = {
            "time_s": a.pop("time_s", np.arange(T) / float(fps)),
            "tcp_pose": a.pop("tcp_pose") if "tcp_pose" in a else _pose_from_tcp(a["tcp"]),
            "action": a.pop("action"),
        }
        force = a.pop("force", None)
        if "wrench" not in a and force is not None:
            arrays["wrench"] = np.concatenate([force, np.zeros((T, 3), force.dtype)], axis=1)
        a.pop("tcp")
        arrays.update(a)
        md = _split_contact_attrs(ep.attrs, {**defaults, "fps": float(fps)})
        md["fps"] = float(fps)
        out.append(TeleopEpisode(arrays, **md))
    return out
