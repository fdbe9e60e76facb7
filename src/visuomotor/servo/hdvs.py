r"""Hybrid decoupled visual servoing (HDVS), thesis §2.3.1, eqs. 2.13–2.20 in ViSP convention (deviation A1, A2, A4).

The camera twist is split into ``v_xy = (v_x, v_y)`` and ``v_r = (v_z, ω_x, ω_y, ω_z)``. The image points
constrain ``v_xy`` and the 3-D pose error constrains ``v_r``:

.. math::
    \dot s = L_{xy} v_{xy} + L_r v_r, \qquad \dot s_p = L_{Pxy} v_{xy} + L_{Pr} v_r

with ``L_xy``/``L_r`` columns 1–2 / 3–6 of the point interaction matrix (per point ``L_xy = diag(−1/Z, −1/Z)``)
and ``L_Pxy``/``L_Pr`` columns 1–2 / 3–6 of ``L_P = blockdiag(c*Rc, L_ω)`` for ``e_p = (c*t_c, θu(c*Rc))``.
Eqs. 2.17 and 2.20,

.. math::
    v_{xy} = L_{xy}^+(-k e - L_r v_r), \qquad v_r = L_{Pr}^+(-k e_p - L_{Pxy} v_{xy}),

are linear in ``(v_xy, v_r)``: with ``v = −k d`` they read

.. math::
    \begin{bmatrix} I_2 & L_{xy}^+ L_r \\ L_{Pr}^+ L_{Pxy} & I_4 \end{bmatrix} d
    = \begin{bmatrix} L_{xy}^+ e \\ L_{Pr}^+ e_p \end{bmatrix}

which :class:`HDVS` solves directly (``solve="joint"``, default) or by fixed-point alternation of the two
equations (``solve="alternate"``, the literal reading of Algorithm 1, lines 14 and 16).

A property worth knowing: with ``e_p = (c*t_c, θu)`` the coupling ``L_Pr⁺ L_Pxy`` is exactly zero —
``L_Pr⁺ = [[r₃ᵀ, 0], [0, L_ω⁻¹]]`` and ``r₃ᵀ [r₁ r₂] = 0`` for the orthonormal columns of ``c*Rc`` — so the 3-D
half never depends on ``v_xy``: ``v_z = −k r₃ᵀ c*t_c``, ``ω = −k θu``, and ``v_xy`` then compensates the image
motion that ``v_r`` causes. The joint solve and the alternation therefore agree after one pass; the 6×6
system is kept because it stays correct for other pose features or a weighted/damped ``L_Pr``.

``variant="as_coded"`` reproduces the author's published nodes (deviation A19): two independent full tasks, IBVS
``L⁺e`` and PBVS ``L_P⁻¹e_p``, from which (v_x, v_y, ω_x, ω_y) are taken from IBVS and (v_z, ω_z) from PBVS;
``variant="as_coded_dhvs"`` takes (v_x, v_y) from IBVS and (v_z, ω_x, ω_y, ω_z) from PBVS.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from visuomotor._jit import jit
from visuomotor.features.thetau import _L_omega
from visuomotor.servo.base import ControlLaw, FloatArray, Measurement, pinv
from visuomotor.spatial.transforms import _thetau
from visuomotor.servo.ibvs import INTERACTIONS, Interaction, interaction_matrix
from visuomotor.servo.pbvs import pose_error, pose_interaction

Variant = Literal["decoupled", "as_coded", "as_coded_dhvs"]
VARIANTS: tuple[str, ...] = ("decoupled", "as_coded", "as_coded_dhvs")


class HDVS(ControlLaw):
    """Hybrid decoupled VS. The law's :meth:`error` is the image error ``e`` (the gain's ``‖e‖`` in eq. 2.18)."""

    needs_pose = True

    def __init__(
        self,
        interaction: Interaction = "current",
        variant: Variant = "decoupled",
        solve: Literal["joint", "alternate"] = "joint",
        alternate_iterations: int = 50,
        pinv_threshold: float = 1e-6,
    ) -> None:
        if interaction not in INTERACTIONS:
            raise ValueError(f"interaction must be one of {INTERACTIONS}, got {interaction!r}")
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if solve not in ("joint", "alternate"):
            raise ValueError(f"solve must be 'joint' or 'alternate', got {solve!r}")
        if not 1 <= alternate_iterations <= 10_000:
            raise ValueError(f"alternate_iterations must be within [1, 10000], got {alternate_iterations}")
        self.interaction = interaction
        self.variant = variant
        self.solve = solve
        self.alternate_iterations = alternate_iterations
        self.pinv_threshold = pinv_threshold
        self.name = "hdvs" if variant == "decoupled" else f"hdvs_{variant}"

    def error(self, m: Measurement) -> FloatArray:
        return m.image_error()

    def blocks(self, m: Measurement) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(L_xy, L_r, L_Pxy, L_Pr, e_p)`` for measurement ``m``."""
        L = interaction_matrix(m, self.interaction)
        cdMc = m.cdMc()
        e_p = pose_error(cdMc)
        LP = pose_interaction(cdMc, e_p[3:])
        return L[:, :2], L[:, 2:], LP[:, :2], LP[:, 2:], e_p

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        if self.variant != "decoupled":
            L_xy, L_r, L_Pxy, L_Pr, e_p = self.blocks(m)
            d_img = pinv(np.hstack([L_xy, L_r]), self.pinv_threshold) @ e
            d_pose = np.linalg.solve(np.hstack([L_Pxy, L_Pr]), e_p)
            from_img = [0, 1, 3, 4] if self.variant == "as_coded" else [0, 1]
            d = d_pose.copy()
            d[from_img] = d_img[from_img]
            return d
        L = interaction_matrix(m, self.interaction)
        if self.solve == "joint":
            return _decoupled_direction(L, m.cdMc(), e)
        L_xy, L_r, L_Pxy, L_Pr, e_p = self.blocks(m)
        A, B = _pinv_xy(np.ascontiguousarray(L_xy)), _pinv_pr(np.ascontiguousarray(L_Pr))
        b_xy, b_r = A @ e, B @ e_p
        C_xy, C_r = A @ L_r, B @ L_Pxy
        d_xy, d_r = b_xy, np.zeros(4)
        for _ in range(self.alternate_iterations):
            d_r_new = b_r - C_r @ d_xy
            d_xy_new = b_xy - C_xy @ d_r_new
            done = np.allclose(d_r_new, d_r, atol=1e-12) and np.allclose(d_xy_new, d_xy, atol=1e-12)
            d_xy, d_r = d_xy_new, d_r_new
            if done:
                break
        return np.concatenate([d_xy, d_r])


@jit
def _pinv_xy(L_xy: FloatArray) -> FloatArray:
    """Pseudo-inverse of the stacked per-point ``diag(−1/Zᵢ, −1/Zᵢ)`` (2N × 2): ``L_xyᵀ / Σ 1/Zᵢ²``."""
    return np.ascontiguousarray(L_xy.T) / np.sum(L_xy[0::2, 0] ** 2)


@jit
def _pinv_pr(L_Pr: FloatArray) -> FloatArray:
    """Pseudo-inverse of ``L_Pr = [[r₃, 0], [0, L_ω]]`` (6 × 4, ``r₃`` a unit column): ``[[r₃ᵀ, 0], [0, L_ω⁻¹]]``."""
    out = np.zeros((4, 6))
    out[0, :3] = L_Pr[:3, 0]
    out[1:, 3:] = np.linalg.inv(np.ascontiguousarray(L_Pr[3:, 1:]))
    return out


@jit
def _decoupled_direction(L: FloatArray, cdMc: FloatArray, e: FloatArray) -> FloatArray:
    """Joint solution ``d`` of eqs. 2.17 + 2.20 (see the module docstring) from the point matrix ``L`` (2N×6)."""
    R = cdMc[:3, :3].copy()
    w = _thetau(R)
    e_p = np.empty(6)
    e_p[:3] = cdMc[:3, 3]
    e_p[3:] = w
    LP = np.zeros((6, 6))  # L_P = blockdiag(c*Rc, L_ω)
    LP[:3, :3] = R
    LP[3:, 3:] = _L_omega(w)
    A = _pinv_xy(np.ascontiguousarray(L[:, :2]))
    B = _pinv_pr(np.ascontiguousarray(LP[:, 2:]))
    M = np.eye(6)
    M[:2, 2:] = A @ np.ascontiguousarray(L[:, 2:])
    M[2:, :2] = B @ np.ascontiguousarray(LP[:, :2])
    rhs = np.empty(6)
    rhs[:2] = A @ e
    rhs[2:] = B @ e_p
    return np.linalg.solve(M, rhs)
