r"""Manufacturers' published kinematic models (DH tables, joint limits) as :class:`SerialChain` objects.

Every factory takes an optional ``base`` (4×4 ``wMb``, default identity). Lengths in metres, angles in
radians, speeds in rad/s. Each flange frame is the manufacturer's mechanical interface (tool flange) frame
as given by the kinematic table: its z axis is the tool axis, pointing out of the flange.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from visuomotor.robots.serial import SerialChain

_PI = np.pi


def _translation_z(dz: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = dz
    return T


def _base(base: ArrayLike | None) -> np.ndarray:
    return np.eye(4) if base is None else np.asarray(base, dtype=float)


def panda(base: ArrayLike | None = None) -> SerialChain:
    r"""Franka Emika Panda (FR3-compatible kinematics), Craig modified DH.

    Source: Franka Control Interface (FCI) documentation, "Robot and interface specifications" →
    "Denavit–Hartenberg parameters" (frames 1…7 and the flange frame 8) and "Limits for Panda" (joint
    position limits ``q_min/q_max`` and velocity limits ``q̇_max``).

    ======  ========  =======  ========
    joint   a (m)     d (m)    α (rad)
    ======  ========  =======  ========
    1        0        0.333     0
    2        0        0        -π/2
    3        0        0.316     π/2
    4        0.0825   0         π/2
    5       -0.0825   0.384    -π/2
    6        0        0         π/2
    7        0.088    0         π/2
    flange   0        0.107     0
    ======  ========  =======  ========

    The flange is ``T_z(0.107)`` from frame 7 (the hand, if mounted, is a further −π/4 about z and is not
    part of this model). At ``q = 0`` the flange origin is at (0.088, 0, 0.926) m in the base.
    ``q_home = (0, −π/4, 0, −3π/4, 0, π/2, π/4)`` is Franka's "ready" pose. Joint torque limits
    ``tau_max = (87, 87, 87, 87, 12, 12, 12)`` N·m (FCI "Limits for Panda").
    """
    return SerialChain(
        name="Franka Emika Panda",
        convention="mdh",
        a=np.array([0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088]),
        d=np.array([0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0]),
        alpha=np.array([0.0, -_PI / 2, _PI / 2, _PI / 2, -_PI / 2, _PI / 2, _PI / 2]),
        theta_offset=np.zeros(7),
        q_min=np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]),
        q_max=np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
        qd_max=np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
        flange=_translation_z(0.107),
        base=_base(base),
        q_home=np.array([0.0, -_PI / 4, 0.0, -3 * _PI / 4, 0.0, _PI / 2, _PI / 4]),
        tau_max=np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
    )


def iiwa14_r820(tool_length: float = 0.126, base: ArrayLike | None = None) -> SerialChain:
    r"""KUKA LBR iiwa 14 R820, Craig modified DH.

    Source: KUKA "LBR iiwa 7 R800, LBR iiwa 14 R820 — Specification" (dimensions of the axes: base to A2
    0.360 m, A2 to A4 0.420 m, A4 to A6 0.400 m, A6 to the media-flange face 0.126 m; axis ranges and
    maximum axis speeds for the 14 R820). The DH table itself is the one consistent with those dimensions and
    with KUKA's axis directions (A1, A3, A5, A7 vertical and A2, A4, A6 horizontal at the zero, "candle",
    position):

    ======  =====  ===============  ========
    joint   a (m)  d (m)            α (rad)
    ======  =====  ===============  ========
    1       0      0.36              0
    2       0      0                -π/2
    3       0      0.42              π/2
    4       0      0                 π/2
    5       0      0.40             -π/2
    6       0      0                -π/2
    7       0      ``tool_length``   π/2
    ======  =====  ===============  ========

    Args:
        tool_length: distance (m) from the A6/A7 intersection to the flange along the A7 axis:
            0.126 for the media flange face (default); the thesis cutter TCP uses 0.36017.
        base: ``wMb``.

    Limits: ±(170, 120, 170, 120, 170, 120, 175)° and (85, 85, 100, 75, 130, 135, 135)°/s, converted to
    rad and rad/s; maximum axis torques (320, 320, 176, 176, 110, 40, 40) N·m. At ``q = 0`` the arm stands straight up and the flange is at (0, 0, 0.36 + 0.42 + 0.40 +
    ``tool_length``) m, a singular configuration (A1, A3, A5, A7 collinear); ``q_home = (0, 0.6, 0, −1.4, 0,
    1.2, 0)`` rad is a bent, well-conditioned pose.
    """
    if not np.isfinite(tool_length):
        raise ValueError(f"tool_length must be finite, got {tool_length}")
    deg = _PI / 180.0
    q_lim = np.array([170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0]) * deg
    return SerialChain(
        name="KUKA LBR iiwa 14 R820",
        convention="mdh",
        a=np.zeros(7),
        d=np.array([0.36, 0.0, 0.42, 0.0, 0.40, 0.0, float(tool_length)]),
        alpha=np.array([0.0, -_PI / 2, _PI / 2, _PI / 2, -_PI / 2, -_PI / 2, _PI / 2]),
        theta_offset=np.zeros(7),
        q_min=-q_lim,
        q_max=q_lim,
        qd_max=np.array([85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0]) * deg,
        base=_base(base),
        q_home=np.array([0.0, 0.6, 0.0, -1.4, 0.0, 1.2, 0.0]),
        tau_max=np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]),
    )


def ur10e(base: ArrayLike | None = None) -> SerialChain:
    r"""Universal Robots UR10e, standard DH.

    Source: Universal Robots, "DH parameters for calculations of kinematics and dynamics" (UR support
    article, e-Series table) for the geometry; joint ranges ±360° and maximum joint speeds
    (120, 120, 180, 180, 180, 180)°/s and joint torques (330, 330, 150, 56, 56, 56) N·m from the UR10e
    technical specifications (size 4/4/3/2/2/2 joints).

    =====  ==========  ==========  ========
    joint  a (m)       d (m)       α (rad)
    =====  ==========  ==========  ========
    1       0          0.1807       π/2
    2      −0.6127     0            0
    3      −0.57155    0            0
    4       0          0.17415      π/2
    5       0          0.11985     −π/2
    6       0          0.11655      0
    =====  ==========  ==========  ========

    The flange is DH frame 6 (UR's tool flange frame). At ``q = 0`` it is at (−1.18425, −0.2907, 0.06085) m,
    a singular pose (wrist, q5 = 0, and elbow, q3 = 0). ``q_home = (0, −π/2, π/2, −π/2, −π/2, 0)``.
    """
    return SerialChain(
        name="Universal Robots UR10e",
        convention="dh",
        a=np.array([0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0]),
        d=np.array([0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655]),
        alpha=np.array([_PI / 2, 0.0, 0.0, _PI / 2, -_PI / 2, 0.0]),
        theta_offset=np.zeros(6),
        q_min=np.full(6, -2 * _PI),
        q_max=np.full(6, 2 * _PI),
        qd_max=np.array([2.0944, 2.0944, 3.1416, 3.1416, 3.1416, 3.1416]),
        base=_base(base),
        q_home=np.array([0.0, -_PI / 2, _PI / 2, -_PI / 2, -_PI / 2, 0.0]),
        tau_max=np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0]),
    )


#: Registry of the built-in models: name → factory.
ROBOTS: dict[str, Callable[..., SerialChain]] = {
    "panda": panda,
    "iiwa": iiwa14_r820,
    "ur10e": ur10e,
}


def get_robot(name: str, **kwargs: Any) -> SerialChain:
    """Build a registered robot by name (see :data:`ROBOTS`); ``kwargs`` go to its factory (e.g. ``base``,
    ``tool_length`` for ``"iiwa"``). ``ValueError`` listing the accepted names for an unknown ``name``."""
    try:
        factory = ROBOTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown robot name {name!r}; accepted names: {', '.join(sorted(ROBOTS))}") from None
    return factory(**kwargs)
