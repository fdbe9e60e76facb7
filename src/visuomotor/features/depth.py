r"""Depth-ratio feature ``s = log(Z/Z*)`` of a point (2.5-D visual servoing, thesis eq. 2.6).

With ``Ż = −v_z − Z(y ω_x − x ω_y)`` (point fixed in the scene, camera moving):

.. math:: L = \begin{bmatrix} 0 & 0 & -1/Z & -y & x & 0 \end{bmatrix}
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def log_depth_interaction(x: float, y: float, Z: float) -> NDArray[np.float64]:
    """Interaction matrix ``(1, 6)`` of ``log(Z/Z*)`` for a point at normalized ``(x, y)``, depth ``Z`` (m)."""
    if not (np.isfinite(Z) and Z > 0.0):
        raise ValueError(f"depth Z must be finite and > 0 m, got {Z}")
    return np.array([[0.0, 0.0, -1.0 / Z, -y, x, 0.0]])
