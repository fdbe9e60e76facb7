r"""Rigid-body mass model of an all-revolute :class:`~visuomotor.robots.serial.SerialChain`.

Joint-space inertia (zero gravity, no friction, no motor/armature inertia):

.. math::
    H(q) = \sum_{i=1}^{n} \Big( m_i\, J_{v,i}^\top J_{v,i} + J_{ω,i}^\top\, {}^wR_i\, I_i\, {}^wR_i^\top J_{ω,i} \Big),

with :math:`J_{v,i}` the 3×n Jacobian of the world velocity of the centre of mass (CoM) :math:`c_i` of link *i*
and :math:`J_{ω,i}` that of its angular velocity: for joint *j ≤ i*, column *j* is
:math:`(z_j \times (c_i - p_j),\; z_j)` and zero for *j > i* (:math:`z_j, p_j` the world axis and origin of joint
frame *j*, as returned by :meth:`SerialChain.fk_all`). ``½ q̇ᵀ H q̇`` is the kinetic energy of the arm.

Link *i* is the body moved by joint *i*; its inertial data (:class:`LinkInertia`) are expressed in **joint frame
i** of the chain (Craig's MDH frame {i} for an ``"mdh"`` chain: z = axis of joint *i*). The last link carries
everything rigidly attached to the flange (tool included).

Two models for the KUKA LBR iiwa 14 R820 (:func:`~visuomotor.robots.models.iiwa14_r820`):

* :func:`iiwa14_inertia` — the commonly used approximate inertial parameters of the ``iiwa_stack`` URDF
  (IFL-CAMP ``iiwa_description/urdf/iiwa14.xacro``; link masses 4, 4, 3, 2.7, 1.7, 1.8, 0.3 kg, diagonal
  inertias about the CoM in the URDF link frames). They are *approximate* (rounded values, not KUKA's
  identified parameters; KUKA does not publish the latter), good enough for a conditioning mass model, not
  for torque control. The URDF link frames differ from this chain's MDH frames by a rotation of 0 or π about
  the joint axis and a shift along it; the conversion is computed here from the URDF joint origins and the
  chain's own frames at ``q = 0`` (the relation is constant in ``q`` because both frames rotate with the same
  joint about the same axis, in the same direction — checked in ``tests/test_robot_dynamics.py``). A tool
  (default 0.5 kg point mass at the TCP) is lumped into link 7.
* :func:`fzi_inertia` — the "conditioned" model of the FZI ``cartesian_controllers`` forward-dynamics solver
  (as that package documents it): each moving link 0.1 kg at its joint-frame origin with rotational inertia 1e-6 kg·m²,
  the last link 1 kg and 1 kg·m² at its origin (for ``iiwa14_r820`` frame 7's origin is the TCP).

Resulting iiwa 14 data in this chain's MDH frames (``tool_length`` = ℓ, CoM in m; inertia axes = MDH axes):

=====  ========  ==============================  ====================================
link   m (kg)    CoM in MDH frame {i}            I about the CoM (diag, kg·m²)
=====  ========  ==============================  ====================================
1      4.0       (0, −0.03, −0.0825)             (0.1, 0.09, 0.02)
2      4.0       (−0.0003, −0.059, 0.042)        (0.05, 0.018, 0.044)
3      3.0       (0, 0.03, −0.0855)              (0.08, 0.075, 0.01)
4      2.7       (0, 0.067, 0.034)               (0.03, 0.01, 0.029)
5      1.7       (−0.0001, −0.021, −0.1395)      (0.02, 0.018, 0.005)
6      1.8       (0, −0.0006, 0.0004)            (0.005, 0.0036, 0.0047)
7      0.3       (0, 0, 0.101 − ℓ)               (0.001, 0.001, 0.001)   (+ tool)
=====  ========  ==============================  ====================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit
from visuomotor.robots.serial import SerialChain

FloatArray = NDArray[np.float64]

_SYM_TOL = 1e-9


# ---------------------------------------------------------------------------------------------------------
# inertial data
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LinkInertia:
    """Inertial data of one rigid link.

    Attributes:
        mass: kg, ≥ 0.
        com: centre of mass in the link's joint frame, shape ``(3,)``, m.
        inertia: 3×3 inertia tensor about the CoM in the link-frame axes, kg·m² (symmetric, positive
            semidefinite, principal moments satisfying the triangle inequality).
    """

    mass: float
    com: FloatArray
    inertia: FloatArray

    def __post_init__(self) -> None:
        m = float(self.mass)
        if not (math.isfinite(m) and m >= 0.0):
            raise ValueError(f"mass must be finite and >= 0 kg, got {self.mass}")
        com = np.array(self.com, dtype=float)
        if com.shape != (3,) or not np.isfinite(com).all():
            raise ValueError(f"com must be a finite 3-vector (m), got {self.com!r}")
        inertia = np.array(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.isfinite(inertia).all():
            raise ValueError(f"inertia must be a finite 3x3 matrix (kg·m²), got {self.inertia!r}")
        scale = max(1.0, float(np.abs(inertia).max()))
        if not np.allclose(inertia, inertia.T, atol=_SYM_TOL * scale, rtol=0.0):
            raise ValueError(f"inertia must be symmetric, got\n{inertia}")
        inertia = 0.5 * (inertia + inertia.T)
        ev = np.linalg.eigvalsh(inertia)
        tol = 1e-12 * scale
        if ev[0] < -tol:
            raise ValueError(f"inertia must be positive semidefinite, eigenvalues {ev}")
        if ev[0] + ev[1] < ev[2] - tol:
            raise ValueError(f"inertia principal moments {ev} violate the triangle inequality I1 + I2 >= I3")
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)

    def __repr__(self) -> str:
        return f"LinkInertia(mass={self.mass:g}, com={self.com.tolist()}, inertia_diag={np.diag(self.inertia).tolist()})"

    def transformed(self, T: ArrayLike) -> LinkInertia:
        """The same body expressed in another frame: ``T`` is the pose of the current frame in the new one."""
        T = np.asarray(T, dtype=float)
        R = T[:3, :3]
        return LinkInertia(self.mass, R @ self.com + T[:3, 3], R @ self.inertia @ R.T)


def combine(bodies: Sequence[LinkInertia]) -> LinkInertia:
    """One rigid body equivalent to several bodies fixed together (all expressed in the same frame):
    total mass, mass-weighted CoM and the parallel-axis inertia about the combined CoM."""
    if len(bodies) == 0:
        raise ValueError("bodies must contain at least one LinkInertia")
    m = sum(b.mass for b in bodies)
    if m <= 0.0:
        return LinkInertia(0.0, np.zeros(3), sum((b.inertia for b in bodies), np.zeros((3, 3))))
    c = sum((b.mass * b.com for b in bodies), np.zeros(3)) / m
    inertia = np.zeros((3, 3))
    for b in bodies:
        d = b.com - c
        inertia += b.inertia + b.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return LinkInertia(m, c, inertia)


@dataclass(frozen=True, eq=False)
class MassModel:
    """Stacked inertial data of an n-link chain (what :func:`mass_matrix` consumes on the hot path).

    Attributes:
        masses: ``(n,)`` kg.
        coms: ``(n, 3)`` m, in the joint frames.
        inertias: ``(n, 3, 3)`` kg·m² about the CoMs, joint-frame axes.
    """

    masses: FloatArray
    coms: FloatArray
    inertias: FloatArray

    @staticmethod
    def from_links(links: Sequence[LinkInertia]) -> MassModel:
        links = list(links)
        if not links or not all(isinstance(b, LinkInertia) for b in links):
            raise ValueError("inertias must be a non-empty sequence of LinkInertia")
        masses = np.array([b.mass for b in links], dtype=float)
        coms = np.ascontiguousarray(np.array([b.com for b in links], dtype=float))
        inertias = np.ascontiguousarray(np.array([b.inertia for b in links], dtype=float))
        for a in (masses, coms, inertias):
            a.setflags(write=False)
        return MassModel(masses, coms, inertias)

    @property
    def n(self) -> int:
        return int(self.masses.shape[0])

    def links(self) -> tuple[LinkInertia, ...]:
        return tuple(LinkInertia(float(m), c, i) for m, c, i in zip(self.masses, self.coms, self.inertias))


def as_mass_model(inertias: Sequence[LinkInertia] | MassModel, n: int | None = None) -> MassModel:
    """``inertias`` as a :class:`MassModel`; ``ValueError`` if it does not have ``n`` links."""
    model = inertias if isinstance(inertias, MassModel) else MassModel.from_links(inertias)
    if n is not None and model.n != n:
        raise ValueError(f"inertias must describe {n} links (one per joint), got {model.n}")
    return model


# ---------------------------------------------------------------------------------------------------------
# the iiwa 14 R820 and the FZI-conditioned models
# ---------------------------------------------------------------------------------------------------------
#: iiwa_stack ``iiwa14.xacro`` joint origins (xyz in m, rpy in rad) of joints 1…7 in the parent link frame.
_IIWA14_URDF_JOINTS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.0, 0.1575), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.2025), (math.pi / 2, 0.0, math.pi)),
    ((0.0, 0.2045, 0.0), (math.pi / 2, 0.0, math.pi)),
    ((0.0, 0.0, 0.2155), (math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.1845, 0.0), (-math.pi / 2, math.pi, 0.0)),
    ((0.0, 0.0, 0.2155), (math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.081, 0.0), (-math.pi / 2, math.pi, 0.0)),
)
#: iiwa_stack ``iiwa14.xacro`` link inertials: (mass kg, CoM in the URDF link frame m, diag inertia kg·m²).
_IIWA14_URDF_LINKS: tuple[tuple[float, tuple[float, float, float], tuple[float, float, float]], ...] = (
    (4.0, (0.0, -0.03, 0.12), (0.1, 0.09, 0.02)),
    (4.0, (0.0003, 0.059, 0.042), (0.05, 0.018, 0.044)),
    (3.0, (0.0, 0.03, 0.13), (0.08, 0.075, 0.01)),
    (2.7, (0.0, 0.067, 0.034), (0.03, 0.01, 0.029)),
    (1.7, (0.0001, 0.021, 0.076), (0.02, 0.018, 0.005)),
    (1.8, (0.0, 0.0006, 0.0004), (0.005, 0.0036, 0.0047)),
    (0.3, (0.0, 0.0, 0.02), (0.001, 0.001, 0.001)),
)
#: distance (m) from the A6/A7 intersection to the media-flange face (KUKA specification; URDF 0.081 + 0.045).
IIWA14_FLANGE_DISTANCE = 0.126


def _rpy(r: float, p: float, y: float) -> FloatArray:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(y) Ry(p) Rx(r)``."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def iiwa14_urdf_link_frames(q: ArrayLike) -> FloatArray:
    """World (= URDF ``iiwa_link_0``) poses of the iiwa_stack URDF link frames 1…7, shape ``(7, 4, 4)``.

    Every URDF joint rotates about its link frame's +z. Used to express the URDF inertials in the MDH frames
    and, in the tests, to check that the two descriptions agree for every ``q``.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (7,) or not np.isfinite(q).all():
        raise ValueError(f"q must be a finite (7,) vector (rad), got {q!r}")
    T = np.eye(4)
    out = np.empty((7, 4, 4))
    for i, ((xyz, rpy), qi) in enumerate(zip(_IIWA14_URDF_JOINTS, q)):
        O = np.eye(4)
        O[:3, :3] = _rpy(*rpy)
        O[:3, 3] = xyz
        Q = np.eye(4)
        Q[:3, :3] = _rpy(0.0, 0.0, float(qi))
        T = T @ O @ Q
        out[i] = T
    return out


def iiwa14_inertia(
    tool_length: float = 0.36017,
    *,
    tool_mass: float = 0.5,
    tool_com: ArrayLike | None = None,
    tool_inertia: ArrayLike | None = None,
) -> tuple[LinkInertia, ...]:
    """Approximate inertial data of the KUKA LBR iiwa 14 R820 plus a tool, in the MDH joint frames of
    ``iiwa14_r820(tool_length)`` (see the module docstring for the source and the table).

    Args:
        tool_length: the chain's ``tool_length`` (m, A6/A7 intersection to the TCP = origin of MDH frame 7);
            it places link 7's CoM in frame 7.
        tool_mass: kg (default 0.5, a small spindle/cutter), lumped into link 7; 0 for the bare arm.
        tool_com: tool CoM in MDH frame 7 (= the TCP frame, m); default ``(0, 0, 0)``, i.e. at the TCP.
        tool_inertia: 3×3 tool inertia about its CoM (frame-7 axes, kg·m²); default 0 (point mass).

    Returns:
        Seven :class:`LinkInertia`, link 1 … link 7 (+ tool).
    """
    if not math.isfinite(tool_length):
        raise ValueError(f"tool_length must be finite (m), got {tool_length}")
    if not (math.isfinite(tool_mass) and tool_mass >= 0.0):
        raise ValueError(f"tool_mass must be finite and >= 0 kg, got {tool_mass}")
    from visuomotor.robots.models import (
        iiwa14_r820,  # local: models does not depend on dynamics
    )

    X = iiwa14_r820(tool_length=tool_length).fk_all(np.zeros(7))
    U = iiwa14_urdf_link_frames(np.zeros(7))
    links = []
    for i, (m, com, diag) in enumerate(_IIWA14_URDF_LINKS):
        iMu = np.linalg.solve(X[i], U[i])  # pose of URDF link frame i in MDH frame i (constant in q)
        links.append(LinkInertia(m, np.array(com), np.diag(diag)).transformed(iMu))
    tool = LinkInertia(
        float(tool_mass),
        np.zeros(3) if tool_com is None else np.asarray(tool_com, dtype=float),
        np.zeros((3, 3)) if tool_inertia is None else np.asarray(tool_inertia, dtype=float),
    )
    if tool.mass > 0.0 or np.any(tool.inertia != 0.0):
        links[-1] = combine([links[-1], tool])
    return tuple(links)


def fzi_inertia(
    n: int = 7, *, link_mass: float = 0.1, link_inertia: float = 1e-6, end_mass: float = 1.0,
    end_inertia: float = 1.0,
) -> tuple[LinkInertia, ...]:
    """The FZI ``cartesian_controllers`` conditioned mass model: links 1…n−1 get ``link_mass`` (kg) at their
    joint-frame origin with isotropic rotational inertia ``link_inertia`` (kg·m²); link n gets ``end_mass``
    and ``end_inertia`` at its origin (for ``iiwa14_r820`` the TCP)."""
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    for name, v in (("link_mass", link_mass), ("link_inertia", link_inertia), ("end_mass", end_mass),
                    ("end_inertia", end_inertia)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {v}")
    body = LinkInertia(link_mass, np.zeros(3), link_inertia * np.eye(3))
    end = LinkInertia(end_mass, np.zeros(3), end_inertia * np.eye(3))
    return tuple([body] * (int(n) - 1) + [end])


# ---------------------------------------------------------------------------------------------------------
# mass matrix
# ---------------------------------------------------------------------------------------------------------
@jit
def _mass_matrix_kernel(X: FloatArray, masses: FloatArray, coms: FloatArray, inertias: FloatArray) -> FloatArray:
    """H from the joint frames ``X`` (n+1, 4, 4) (the last entry, the flange, is unused)."""
    n = masses.shape[0]
    H = np.zeros((n, n))
    Jv = np.empty((3, n))
    Jw = np.empty((3, n))
    for i in range(n):
        R = np.ascontiguousarray(X[i, :3, :3])
        c = R @ np.ascontiguousarray(coms[i]) + X[i, :3, 3]
        Iw = R @ np.ascontiguousarray(inertias[i]) @ np.ascontiguousarray(R.T)
        for j in range(i + 1):
            zx, zy, zz = X[j, 0, 2], X[j, 1, 2], X[j, 2, 2]
            rx, ry, rz = c[0] - X[j, 0, 3], c[1] - X[j, 1, 3], c[2] - X[j, 2, 3]
            Jv[0, j] = zy * rz - zz * ry
            Jv[1, j] = zz * rx - zx * rz
            Jv[2, j] = zx * ry - zy * rx
            Jw[0, j], Jw[1, j], Jw[2, j] = zx, zy, zz
        m = masses[i]
        IJ = Iw @ np.ascontiguousarray(Jw[:, : i + 1])
        for a in range(i + 1):
            for b in range(a, i + 1):
                s = m * (Jv[0, a] * Jv[0, b] + Jv[1, a] * Jv[1, b] + Jv[2, a] * Jv[2, b])
                s += Jw[0, a] * IJ[0, b] + Jw[1, a] * IJ[1, b] + Jw[2, a] * IJ[2, b]
                H[a, b] += s
    for a in range(n):
        for b in range(a):
            H[a, b] = H[b, a]
    return H


def mass_matrix_from_frames(X: ArrayLike, inertias: Sequence[LinkInertia] | MassModel) -> FloatArray:
    """H (n×n, kg·m²) from precomputed joint frames ``X = chain.fk_all(q)`` (shape ``(n+1, 4, 4)``)."""
    X = np.ascontiguousarray(X, dtype=float)
    if X.ndim != 3 or X.shape[1:] != (4, 4) or X.shape[0] < 2:
        raise ValueError(f"X must have shape (n+1, 4, 4), got {X.shape}")
    model = as_mass_model(inertias, X.shape[0] - 1)
    return _mass_matrix_kernel(X, model.masses, model.coms, model.inertias)


def armature_vector(armature: ArrayLike | float | None, n: int) -> FloatArray:
    """``armature`` (scalar or ``(n,)``, kg·m², ≥ 0; ``None`` = 0) as an ``(n,)`` array."""
    if armature is None:
        return np.zeros(n)
    a = np.broadcast_to(np.asarray(armature, dtype=float), (n,)).copy() if np.ndim(armature) == 0 else np.array(
        armature, dtype=float)
    if a.shape != (n,) or not np.isfinite(a).all() or np.any(a < 0.0):
        raise ValueError(f"armature must be a finite scalar or ({n},) vector >= 0 (kg·m²), got {armature!r}")
    return a


def mass_matrix(
    chain: SerialChain, inertias: Sequence[LinkInertia] | MassModel, q: ArrayLike,
    armature: ArrayLike | float | None = None,
) -> FloatArray:
    r"""Joint-space inertia :math:`H(q)` (n×n, symmetric positive definite for a full mass model; units
    kg·m² per rad², i.e. ``½ q̇ᵀHq̇`` in J for ``q̇`` in rad/s). ``inertias``: one :class:`LinkInertia` per
    joint, in the chain's joint frames (or a :class:`MassModel`). ``armature``: optional reflected rotor
    inertia per joint (kg·m², scalar or ``(n,)``), added to the diagonal (``k_r² I_m`` of a geared drive;
    the rigid-body link data do not contain it)."""
    model = as_mass_model(inertias, chain.n)
    X = chain.fk_all(q)
    H = _mass_matrix_kernel(X, model.masses, model.coms, model.inertias)
    if armature is not None:
        H[np.diag_indices(chain.n)] += armature_vector(armature, chain.n)
    return H


def com_positions(chain: SerialChain, inertias: Sequence[LinkInertia] | MassModel, q: ArrayLike) -> FloatArray:
    """World positions of the link centres of mass, shape ``(n, 3)``, m."""
    model = as_mass_model(inertias, chain.n)
    X = chain.fk_all(q)[:-1]
    return np.einsum("nij,nj->ni", X[:, :3, :3], model.coms) + X[:, :3, 3]


def cartesian_mass_matrix(
    chain: SerialChain, inertias: Sequence[LinkInertia] | MassModel, q: ArrayLike,
    armature: ArrayLike | float | None = None,
) -> FloatArray:
    r"""Operational-space (effective) inertia of the flange/TCP, :math:`Λ = (J H^{-1} J^\top)^{-1}` (6×6;
    rows/columns ``(v, ω)`` in world axes: kg in the translational block, kg·m² in the rotational one).
    ``ValueError`` at a kinematic singularity (``J H⁻¹ Jᵀ`` singular) or for a chain with
    (``n < 6``)."""
    if chain.n < 6:
        raise ValueError(f"the Cartesian mass matrix needs n >= 6 joints, got {chain.n}")
    H = mass_matrix(chain, inertias, q, armature)
    J = chain.jacobian(q)
    A = J @ np.linalg.solve(H, J.T)
    if np.linalg.cond(A) > 1e12:
        raise ValueError("J H^-1 J^T is singular (kinematic singularity): no Cartesian mass matrix at this q")
    L = np.linalg.inv(A)
    return 0.5 * (L + L.T)


# ---------------------------------------------------------------------------------------------------------
# approximate models of the other arms (link masses + geometry)
# ---------------------------------------------------------------------------------------------------------
#: Published link masses (kg), link 1 … link n. Panda: the identified masses of Gaz, Cognetti, Oliva,
#: Robuffo Giordano, De Luca, "Dynamic identification of the Franka Emika Panda robot with retrieval of feasible
#: parameters using penalty-based optimization", IEEE RA-L 4(4), 2019. UR10e: Universal Robots' "DH parameters for
#: calculations of kinematics and dynamics" table. iiwa: the iiwa_stack URDF values above.
LINK_MASSES: dict[str, tuple[float, ...]] = {
    "panda": (4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522),
    "ur10e": (7.369, 13.051, 3.989, 2.1, 1.98, 0.615),
    "iiwa": tuple(m for m, _, _ in _IIWA14_URDF_LINKS),
}


def segment_inertia(robot: SerialChain, masses: Sequence[float], radius: float = 0.05) -> tuple[LinkInertia, ...]:
    r"""Approximate link inertias from the kinematic table: link *i* is a uniform solid cylinder of mass
    ``masses[i]`` and ``radius`` (m) on the segment from the origin of joint frame *i* to the origin of joint
    frame *i+1* (the flange for the last link), expressed in joint frame *i*.

    Both ends are fixed in link *i* (joint *i+1* turns about an axis through its own origin), so the segment is
    taken at ``q = 0``. A zero-length segment becomes a solid sphere of ``radius`` at the frame origin. For a
    cylinder of length ℓ about the axis ``u``: :math:`I = m\,(r^2/2)\,uu^\top + m\,(3r^2 + ℓ^2)/12\,(I_3 - uu^\top)`.
    Good enough for a dynamic simulation whose controller compensates the same model; not identified parameters.
    """
    masses = np.asarray(masses, dtype=float)
    if masses.shape != (robot.n,) or not np.all(np.isfinite(masses)) or np.any(masses < 0):
        raise ValueError(f"masses must be {robot.n} finite values >= 0 kg, got {masses}")
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be finite and > 0 m, got {radius}")
    X = robot.fk_all(np.zeros(robot.n))
    links = []
    for i in range(robot.n):
        p = np.linalg.solve(X[i], X[i + 1])[:3, 3]  # next origin in frame i
        length = float(np.linalg.norm(p))
        m = float(masses[i])
        if length < 1e-6:
            links.append(LinkInertia(m, np.zeros(3), 0.4 * m * radius**2 * np.eye(3)))
            continue
        u = p / length
        uu = np.outer(u, u)
        inertia = m * 0.5 * radius**2 * uu + m * (3 * radius**2 + length**2) / 12.0 * (np.eye(3) - uu)
        links.append(LinkInertia(m, 0.5 * p, inertia))
    return tuple(links)


def link_inertias(name: str, robot: SerialChain) -> tuple[LinkInertia, ...]:
    """Inertial data of a built-in arm (``"panda"``, ``"iiwa"``, ``"ur10e"``) in ``robot``'s joint frames, without
    a tool: the iiwa_stack URDF values for the iiwa, :func:`segment_inertia` with :data:`LINK_MASSES` otherwise."""
    if name == "iiwa":
        return iiwa14_inertia(tool_length=float(robot.d[-1]), tool_mass=0.0)
    if name not in LINK_MASSES:
        raise ValueError(f"no inertial data for robot {name!r}; accepted: {', '.join(sorted(LINK_MASSES))}")
    radius = {"panda": 0.06, "ur10e": 0.075}[name]
    return segment_inertia(robot, LINK_MASSES[name], radius)
