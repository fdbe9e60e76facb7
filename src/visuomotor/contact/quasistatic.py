r"""Quasi-static series-spring contact with stick–slip friction, stable at 50 Hz for 1e4–1e9 N/m (thesis ch. 4).

Why this engine: the thesis' robot is position-controlled at ``Ts = 0.02 s``. Integrating a 1e9 N/m contact
explicitly would need ~300 substeps per control step (ω = √(k/m) for the tool's mass); the arm's joint servo,
however, is far faster than the commanded motion, so each control step can be *solved* as an equilibrium
instead of integrated — algebraic, hence unconditionally stable at any stiffness, and exact in the quasi-static
limit (checked against a fine-step dynamic reference, :mod:`visuomotor.contact.reference`).

Model, per control step, for the commanded tool-centre point ``p_cmd`` (from the joint command by FK):

* **normal** — the servo (Cartesian stiffness ``k_r``) and the surface (``k_e``) act in series:
  ``δ_cmd = max(0, −φ(p_cmd))``, ``F_n = k_eff δ_cmd`` with ``k_eff = k_r k_e/(k_r + k_e)``; the tool actually
  penetrates ``δ = F_n/k_e`` (the servo yields the rest). A stiff workpiece therefore limits the force through
  the robot's compliance (k_eff → k_r), as a position-servoed arm in Gazebo does;
* **tangential** — a spring–slider: the contact sticks to an anchor ``x_a`` set at touch-down, through the
  contact's tangential stiffness ``k_t`` in series with ``k_r``; the trial force
  ``F_tr = k_r k_t/(k_r + k_t)·(x_a − x_cmd)_t`` is kept while ``‖F_tr‖ ≤ μF_n`` (stick); otherwise the tool slips
  with ``F_t = μF_n·F_tr/‖F_tr‖`` and the anchor follows so that the contact spring carries exactly ``F_t``
  (Coulomb, single dynamic μ as in the thesis);
* the tool settles where the servo spring balances the contact force, ``p = p_cmd + (δ_cmd − δ)n + F_t/k_r``.

The force on the tool is ``F = F_n n + F_t`` (world frame, N); :meth:`ContactResult.wrench_tool` expresses it in
the tool frame (the contact is at the TCP, so the moment about the TCP is zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]

STIFFNESS_RANGE = (1e3, 1e10)
FRICTION_RANGE = (0.0, 3.0)


class Surface(Protocol):
    def signed_distance(self, p: FloatArray) -> FloatArray: ...
    def normal(self, xy: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class ContactParams:
    """Surface stiffness ``stiffness`` (N/m), Coulomb ``friction`` μ, the arm's Cartesian servo stiffness
    ``servo_stiffness`` (N/m) and the contact's tangential stiffness (``None`` = equal to the normal one)."""

    stiffness: float
    friction: float
    servo_stiffness: float = 1e4
    tangential_stiffness: float | None = None

    def __post_init__(self) -> None:
        lo, hi = STIFFNESS_RANGE
        for name in ("stiffness", "servo_stiffness"):
            v = getattr(self, name)
            if not (np.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"{name} must be within [{lo:g}, {hi:g}] N/m, got {v}")
        if self.tangential_stiffness is not None and not (np.isfinite(self.tangential_stiffness) and lo <= self.tangential_stiffness <= hi):
            raise ValueError(f"tangential_stiffness must be within [{lo:g}, {hi:g}] N/m, got {self.tangential_stiffness}")
        if not (np.isfinite(self.friction) and FRICTION_RANGE[0] <= self.friction <= FRICTION_RANGE[1]):
            raise ValueError(f"friction must be within [{FRICTION_RANGE[0]}, {FRICTION_RANGE[1]}], got {self.friction}")

    @property
    def k_t(self) -> float:
        return self.stiffness if self.tangential_stiffness is None else self.tangential_stiffness

    @property
    def k_normal_effective(self) -> float:
        return self.servo_stiffness * self.stiffness / (self.servo_stiffness + self.stiffness)

    @property
    def k_tangential_effective(self) -> float:
        return self.servo_stiffness * self.k_t / (self.servo_stiffness + self.k_t)


@dataclass
class ContactResult:
    p_tcp: FloatArray  # (3,) where the tool settles (m, world)
    force: FloatArray  # (3,) force of the surface on the tool (N, world)
    normal_force: float  # F_n ≥ 0 (N)
    tangential_force: FloatArray  # (3,) F_t (N, world), ‖F_t‖ ≤ μ F_n
    penetration: float  # δ (m) into the surface
    in_contact: bool
    slipping: bool
    dissipated: float  # friction work of this step (J, ≥ 0)

    def wrench_tool(self, wRt: FloatArray) -> FloatArray:
        """``(F, M)`` in the tool frame (6,), for the tool orientation ``wRt``; ``M = 0`` about the TCP."""
        return np.concatenate([np.asarray(wRt, dtype=float).T @ self.force, np.zeros(3)])


class QuasiStaticContact:
    """Stateful contact of one tool point with one surface (the stick anchor persists between steps)."""

    def __init__(self, surface: Surface, params: ContactParams) -> None:
        self.surface, self.params = surface, params
        self.anchor: FloatArray | None = None

    def reset(self) -> None:
        self.anchor = None

    def step(self, p_cmd: FloatArray) -> ContactResult:
        p_cmd = np.asarray(p_cmd, dtype=float)
        if p_cmd.shape != (3,) or not np.all(np.isfinite(p_cmd)):
            raise ValueError(f"p_cmd must be a finite 3-vector (m), got {p_cmd}")
        prm = self.params
        phi = float(self.surface.signed_distance(p_cmd))
        n = np.asarray(self.surface.normal(p_cmd[:2]), dtype=float) if phi < 0.0 else np.array([0.0, 0.0, 1.0])
        anchor = np.zeros(3) if self.anchor is None else self.anchor
        (p, F, Fn, Ft, delta, contact, slipping, dissipated, new_anchor, has_anchor) = contact_step(
            p_cmd, phi, n, anchor, self.anchor is not None, prm.stiffness, prm.k_normal_effective,
            prm.k_tangential_effective, prm.servo_stiffness, prm.friction)
        self.anchor = new_anchor if has_anchor else None
        return ContactResult(p, F, Fn, Ft, delta, contact, slipping, dissipated)


@jit
def contact_step(p_cmd: FloatArray, phi: float, n: FloatArray, anchor: FloatArray, has_anchor: bool, k_e: float,
                 k_eff: float, k_teff: float, k_r: float, mu: float
                 ) -> tuple[FloatArray, FloatArray, float, FloatArray, float, bool, bool, float, FloatArray, bool]:
    """One quasi-static contact step (the model of the module docstring), compiled: used by
    :class:`QuasiStaticContact` and by the contact environments' fused step.

    ``phi`` is the signed distance of the commanded TCP ``p_cmd`` (m), ``n`` the unit surface normal there,
    ``anchor``/``has_anchor`` the stick anchor. Returns ``(p_tcp, F, F_n, F_t, δ, in_contact, slipping,
    dissipated, anchor, has_anchor)``.
    """
    zero = np.zeros(3)
    if phi >= 0.0:
        return p_cmd.copy(), zero, 0.0, zero.copy(), 0.0, False, False, 0.0, zero.copy(), False
    d_cmd = -phi
    Fn = k_eff * d_cmd
    delta = Fn / k_e
    a = anchor.copy() if has_anchor else p_cmd.copy()  # touch-down: the contact sticks where it starts
    d = a - p_cmd
    dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2]
    F_tr = k_teff * (d - dn * n)
    limit = mu * Fn
    mag = math.sqrt(F_tr[0] ** 2 + F_tr[1] ** 2 + F_tr[2] ** 2)
    slipping = mag > limit
    dissipated = 0.0
    if slipping:
        Ft = F_tr * (limit / mag) if mag > 0.0 else np.zeros(3)
        # the anchor follows: the series springs carry exactly Ft; the slip distance is the anchor's move
        new_a = p_cmd + Ft / k_teff
        m = a - new_a
        mn = m[0] * n[0] + m[1] * n[1] + m[2] * n[2]
        m = m - mn * n
        dissipated = limit * math.sqrt(m[0] ** 2 + m[1] ** 2 + m[2] ** 2)
        a = new_a
    else:
        Ft = F_tr
    p = p_cmd + (d_cmd - delta) * n + Ft / k_r
    return p, Fn * n + Ft, Fn, Ft, delta, True, slipping, dissipated, a, True
