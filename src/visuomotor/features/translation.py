r"""Translation features (ViSP ``vpFeatureTranslation``), twist in the current camera frame.

* ``"cdMc"``: ``s = c*t_c`` (position of the current camera in the desired frame): ``L = [c*Rc | 0]``;
* ``"cMcd"``: ``s = c t_c*`` (desired camera in the current frame): ``L = [−I | [c t_c*]×]``;
* ``"cMo"``:  ``s = c t_o`` (object origin in the current frame): ``L = [−I | [c t_o]×]``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor.spatial import skew

FloatArray = NDArray[np.float64]


def translation_interaction(T: ArrayLike, kind: Literal["cdMc", "cMcd", "cMo"] = "cdMc") -> FloatArray:
    """Interaction matrix ``(3, 6)`` of the translation of ``T`` (a 4×4 pose of the named kind)."""
    T = np.asarray(T, dtype=float)
    L = np.zeros((3, 6))
    if kind == "cdMc":
        L[:, :3] = T[:3, :3]
    elif kind in ("cMcd", "cMo"):
        L[:, :3] = -np.eye(3)
        L[:, 3:] = skew(T[:3, 3])
    else:
        raise ValueError(f"translation kind must be 'cdMc', 'cMcd' or 'cMo', got {kind!r}")
    return L
