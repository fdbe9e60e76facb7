r"""HDF5 storage of human/scripted demonstration episodes for contact-rich path following (thesis §4.5).

File format ``visuomotor-demonstrations``, version 1
----------------------------------------------------
::

    /                                  file attrs: format = "visuomotor-demonstrations"
    │                                              version = 1
    │                                              n_episodes = <int>
    │                                              units = JSON object {array name: unit string}
    │                                              + any user scalar attrs (e.g. env id, date, git hash)
    └── episodes/
        ├── 000000/                    group attrs: per-episode scalars (stiffness N/m, friction, demonstrator,
        │   │                                       seed, ...)
        │   ├── tcp          (T, 3)    TCP position in the world/base frame (m)
        │   ├── action       (T, 3)    commanded action (units per file attr ``units``)
        │   ├── observation  (T, n)    agent observation
        │   ├── reward       (T,)      reward
        │   ├── force        (T, 3)    measured contact force (N)
        │   └── <other>      (T, ...)  optional extra arrays, same length T
        ├── 000001/
        └── ...

Every dataset is gzip-compressed (chunked, shuffle filter) and keeps its dtype. All arrays of one episode share
their first dimension ``T ≥ 1``. Episode groups are named by their zero-padded index; they are read back in that
order. Attribute values are scalars only: ``bool``, ``int``, ``float``, ``str`` (and NumPy scalars of those kinds);
on load NumPy scalars are returned as the matching Python type.

Writes are atomic: the file is written to a temporary file in the destination directory and moved into place with
``os.replace``, so readers never see a half-written file. Loading validates the format name and version, the
presence and shapes of the required arrays, and equal lengths, raising :class:`DemonstrationFormatError`
(a ``ValueError``) with the offending episode and array named.

``h5py`` is imported lazily (it is only needed for this module).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_UNITS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "REQUIRED_ARRAYS",
    "DemonstrationFormatError",
    "Episode",
    "all_tcp_points",
    "load_episodes",
    "save_episodes",
]

FORMAT_NAME = "visuomotor-demonstrations"
FORMAT_VERSION = 1
REQUIRED_ARRAYS: tuple[str, ...] = ("tcp", "action", "observation", "reward", "force")
#: required arrays' trailing shapes (``None`` = any size, ``()`` = 1-D)
_TRAILING: dict[str, tuple[int | None, ...]] = {
    "tcp": (3,),
    "action": (3,),
    "observation": (None,),
    "reward": (),
    "force": (3,),
}
DEFAULT_UNITS: dict[str, str] = {"tcp": "m", "force": "N"}
_RESERVED_FILE_ATTRS = frozenset({"format", "version", "n_episodes", "units"})
_EPISODES = "episodes"

Scalar = bool | int | float | str


class DemonstrationFormatError(ValueError):
    """A demonstration file or episode does not follow the ``visuomotor-demonstrations`` format."""


@dataclass
class Episode:
    """One demonstration: equal-length arrays (first axis = time step) plus scalar attributes.

    ``episode["tcp"]`` indexes :attr:`arrays`; ``len(episode)`` is the number of steps ``T``.
    """

    arrays: dict[str, NDArray[Any]]
    attrs: dict[str, Scalar] = field(default_factory=dict)

    def __getitem__(self, key: str) -> NDArray[Any]:
        return self.arrays[key]

    def __contains__(self, key: object) -> bool:
        return key in self.arrays

    def __iter__(self) -> Iterator[str]:
        return iter(self.arrays)

    def __len__(self) -> int:
        return int(next(iter(self.arrays.values())).shape[0]) if self.arrays else 0

    @classmethod
    def from_mapping(cls, m: Episode | Mapping[str, Any]) -> Episode:
        """Accept an :class:`Episode` or a dict of arrays with an optional ``"attrs"`` dict of scalars."""
        if isinstance(m, Episode):
            return cls(dict(m.arrays), dict(m.attrs))
        if not isinstance(m, Mapping):
            raise DemonstrationFormatError(f"an episode must be an Episode or a mapping, got {type(m).__name__}")
        attrs = dict(m.get("attrs", {}) or {})
        arrays = {k: np.asarray(v) for k, v in m.items() if k != "attrs"}
        return cls(arrays, attrs)


# ----------------------------------------------------------------------------------------------------------------
def _h5py() -> Any:
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("demonstration files need h5py: pip install h5py") from exc
    return h5py


def _check_scalar(where: str, key: str, v: Any) -> Scalar | np.generic:
    if not isinstance(key, str) or not key or "/" in key:
        raise DemonstrationFormatError(f"{where}: attribute names must be non-empty strings without '/', got {key!r}")
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if isinstance(v, (bool, int, float, str, np.bool_, np.integer, np.floating, np.str_)):
        return v
    raise DemonstrationFormatError(
        f"{where}: attribute {key!r} must be a scalar bool/int/float/str, got {type(v).__name__}"
    )


def _from_h5_attr(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _validate_episode(ep: Episode, where: str) -> int:
    missing = [k for k in REQUIRED_ARRAYS if k not in ep.arrays]
    if missing:
        raise DemonstrationFormatError(
            f"{where}: missing required array(s) {missing}; required: {list(REQUIRED_ARRAYS)}"
        )
    lengths: dict[str, int] = {}
    for name, arr in ep.arrays.items():
        if not isinstance(name, str) or not name or "/" in name or name == "attrs":
            raise DemonstrationFormatError(f"{where}: invalid array name {name!r}")
        if arr.ndim == 0:
            raise DemonstrationFormatError(f"{where}: array {name!r} must have a time axis, got a 0-d array")
        if arr.dtype.kind not in "biufc":
            raise DemonstrationFormatError(f"{where}: array {name!r} must be numeric/bool, got dtype {arr.dtype}")
        lengths[name] = int(arr.shape[0])
        if name in _TRAILING:
            want = _TRAILING[name]
            got = arr.shape[1:]
            if len(got) != len(want) or any(w is not None and w != g for w, g in zip(want, got)):
                shape = "(T," + "".join(f" {'n' if w is None else w}," for w in want).rstrip(",") + ")"
                raise DemonstrationFormatError(f"{where}: array {name!r} must have shape {shape}, got {arr.shape}")
    if len(set(lengths.values())) != 1:
        raise DemonstrationFormatError(f"{where}: arrays must have equal length along axis 0, got {lengths}")
    T = next(iter(lengths.values()))
    if T < 1:
        raise DemonstrationFormatError(f"{where}: episodes must have at least one step, got T = 0")
    for k, v in ep.attrs.items():
        _check_scalar(where, k, v)
    return T


# ----------------------------------------------------------------------------------------------------------------
def save_episodes(
    path: str | os.PathLike[str],
    episodes: Iterable[Episode | Mapping[str, Any]],
    attrs: Mapping[str, Any] | None = None,
    *,
    units: Mapping[str, str] | None = None,
    compression_level: int = 4,
) -> Path:
    """Write episodes atomically to ``path`` (HDF5, format ``visuomotor-demonstrations`` v1).

    Args:
        path: destination file (conventionally ``*.h5``); parent directories are created.
        episodes: :class:`Episode` objects or dicts of equal-length arrays (``tcp`` (T,3) m, ``action`` (T,3),
            ``observation`` (T,n), ``reward`` (T,), ``force`` (T,3) N, plus any others) with an optional
            ``"attrs"`` dict of per-episode scalars.
        attrs: file-level scalar attributes (names ``format``, ``version``, ``n_episodes``, ``units`` are reserved).
        units: units per array name, merged over :data:`DEFAULT_UNITS` (``tcp``: m, ``force``: N).
        compression_level: gzip level 0–9.

    Returns:
        The path written.
    """
    h5py = _h5py()
    eps = [Episode.from_mapping(e) for e in episodes]
    for i, ep in enumerate(eps):
        _validate_episode(ep, f"episode {i}")
    file_attrs = dict(attrs or {})
    clash = _RESERVED_FILE_ATTRS & set(file_attrs)
    if clash:
        raise DemonstrationFormatError(f"attrs: names {sorted(clash)} are reserved by the file format")
    for k, v in file_attrs.items():
        _check_scalar("file attrs", k, v)
    all_units = {**DEFAULT_UNITS, **dict(units or {})}
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in all_units.items()):
        raise DemonstrationFormatError("units must map array names (str) to unit strings (str)")

    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_name, 0o666 & ~umask)  # mkstemp creates 0600; give the final file the usual permissions
        with h5py.File(tmp_name, "w") as f:
            f.attrs["format"] = FORMAT_NAME
            f.attrs["version"] = FORMAT_VERSION
            f.attrs["n_episodes"] = len(eps)
            f.attrs["units"] = json.dumps(all_units, sort_keys=True)
            for k, v in file_attrs.items():
                f.attrs[k] = v
            root = f.create_group(_EPISODES)
            for i, ep in enumerate(eps):
                g = root.create_group(f"{i:06d}")
                for name, arr in ep.arrays.items():
                    g.create_dataset(
                        name, data=np.ascontiguousarray(arr), compression="gzip",
                        compression_opts=int(compression_level), shuffle=True,
                    )
                for k, v in ep.attrs.items():
                    g.attrs[k] = v
        os.replace(tmp_name, dest)
    except BaseException:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        raise
    return dest


def load_episodes(path: str | os.PathLike[str]) -> tuple[list[Episode], dict[str, Any]]:
    """Read and validate a demonstration file.

    Returns:
        ``(episodes, file_attrs)``; ``file_attrs`` holds ``format``, ``version``, ``n_episodes``, ``units``
        (decoded to a dict) and the user attributes.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        DemonstrationFormatError: not HDF5, wrong format name/version, missing arrays, unequal lengths, wrong shapes.
    """
    h5py = _h5py()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"demonstration file not found: {p}")
    if not h5py.is_hdf5(p):
        raise DemonstrationFormatError(f"{p}: not an HDF5 file")
    with h5py.File(p, "r") as f:
        fa = {k: _from_h5_attr(v) for k, v in f.attrs.items()}
        if fa.get("format") != FORMAT_NAME:
            raise DemonstrationFormatError(f"{p}: file attr 'format' must be {FORMAT_NAME!r}, got {fa.get('format')!r}")
        if fa.get("version") != FORMAT_VERSION:
            raise DemonstrationFormatError(
                f"{p}: unsupported format version {fa.get('version')!r}; this reader supports version {FORMAT_VERSION}"
            )
        try:
            fa["units"] = json.loads(fa.get("units", "{}"))
        except (TypeError, json.JSONDecodeError) as exc:
            raise DemonstrationFormatError(f"{p}: file attr 'units' is not a JSON object") from exc
        if _EPISODES not in f or not isinstance(f[_EPISODES], h5py.Group):
            raise DemonstrationFormatError(f"{p}: missing group '/{_EPISODES}'")
        root = f[_EPISODES]
        names = sorted(root.keys())
        eps: list[Episode] = []
        for name in names:
            g = root[name]
            where = f"{p}: episode '/{_EPISODES}/{name}'"
            if not isinstance(g, h5py.Group):
                raise DemonstrationFormatError(f"{where} must be a group")
            arrays = {}
            for k, d in g.items():
                if not isinstance(d, h5py.Dataset):
                    raise DemonstrationFormatError(f"{where}: '{k}' must be a dataset")
                arrays[k] = d[()]
            ep = Episode(arrays, {k: _from_h5_attr(v) for k, v in g.attrs.items()})
            _validate_episode(ep, where)
            eps.append(ep)
        n = fa.get("n_episodes")
        if n is not None and n != len(eps):
            raise DemonstrationFormatError(f"{p}: file attr n_episodes = {n} but {len(eps)} episode groups found")
    return eps, fa


def all_tcp_points(episodes: Iterable[Episode | Mapping[str, Any]]) -> NDArray[np.float64]:
    """Stack every episode's ``tcp`` positions into one (N, 3) float array (m), e.g. for
    :func:`visuomotor.contact.workspace.boundary`."""
    parts: list[ArrayLike] = []
    for i, e in enumerate(episodes):
        tcp = np.asarray(e["tcp"], dtype=float)
        if tcp.ndim != 2 or tcp.shape[1] != 3:
            raise DemonstrationFormatError(f"episode {i}: 'tcp' must have shape (T, 3), got {tcp.shape}")
        parts.append(tcp)
    if not parts:
        return np.empty((0, 3))
    return np.concatenate(parts, axis=0)
