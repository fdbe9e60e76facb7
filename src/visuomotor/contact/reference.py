r"""Fine-step dynamic reference of the same contact, for validating :mod:`visuomotor.contact.quasistatic`.

A tool point of mass ``m`` hangs on the arm's servo spring–damper (``k_r``, ζ = 1) towards the commanded TCP
(linearly interpolated between control steps); below the plane ``z = z0`` a Kelvin–Voigt contact
(``k_e``, ζ = 1, never pulling) and a damped spring–slider friction (``k_t``, Coulomb limit ``μF_n``) act. It is
integrated by semi-implicit Euler with ``dt ≤ 0.02/ω``, ``ω = √((k_r + k_e)/m)`` — up to ~10⁵ substeps per
50 Hz control step at 1e9 N/m, which is why the quasi-static model exists. Slow commanded motions let the
reference reach the quasi-static equilibrium, so both must agree there.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


@jit
def _integrate(p_cmd: FloatArray, Ts: float, z0: float, k_e: float, mu: float, k_r: float, k_t: float, m: float,
               max_substeps: int) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    T = p_cmd.shape[0]
    omega = math.sqrt((k_r + k_e + k_t) / m)
    n_sub = min(max_substeps, max(10, int(math.ceil(Ts * omega / 0.02))))
    h = Ts / n_sub
    c_r, c_e, c_t = 2.0 * math.sqrt(k_r * m), 2.0 * math.sqrt(k_e * m), 2.0 * math.sqrt(k_t * m)
    x = p_cmd[0].copy()
    v = np.zeros(3)
    a = np.zeros(3)
    touching = False
    pos = np.zeros((T, 3))
    force = np.zeros((T, 3))
    work = np.zeros(T)
    pos[0] = x
    for k in range(1, T):
        v_cmd = (p_cmd[k] - p_cmd[k - 1]) / Ts
        diss = 0.0
        F = np.zeros(3)
        for i in range(n_sub):
            s = (i + 1) / n_sub
            target = p_cmd[k - 1] + s * (p_cmd[k] - p_cmd[k - 1])
            F = np.zeros(3)
            delta = z0 - x[2]
            if delta > 0.0:
                if not touching:
                    a[0], a[1] = x[0], x[1]
                    touching = True
                Fn = max(0.0, k_e * delta - c_e * v[2])
                Ftx = k_t * (a[0] - x[0]) - c_t * v[0]
                Fty = k_t * (a[1] - x[1]) - c_t * v[1]
                mag = math.sqrt(Ftx * Ftx + Fty * Fty)
                lim = mu * Fn
                if mag > lim:
                    sc = lim / mag if mag > 0 else 0.0
                    Ftx, Fty = Ftx * sc, Fty * sc
                    # move the anchor so the spring (plus damping) carries exactly the Coulomb force
                    a[0] = x[0] + (Ftx + c_t * v[0]) / k_t
                    a[1] = x[1] + (Fty + c_t * v[1]) / k_t
                    diss += lim * math.sqrt(v[0] * v[0] + v[1] * v[1]) * h
                F[0], F[1], F[2] = Ftx, Fty, Fn
            else:
                touching = False
            acc = (k_r * (target - x) + c_r * (v_cmd - v) + F) / m
            v = v + h * acc
            x = x + h * v
        pos[k] = x
        force[k] = F
        work[k] = diss
    return pos, force, work, n_sub


def simulate_reference(p_cmd: FloatArray, Ts: float, z0: float, stiffness: float, friction: float,
                       servo_stiffness: float = 1e4, tangential_stiffness: float | None = None, mass: float = 0.5,
                       max_substeps: int = 200_000) -> dict[str, FloatArray | int]:
    """Tool positions, contact forces on the tool and friction work at the end of every control step for the
    commanded TCP trajectory ``p_cmd`` (T, 3) over a horizontal plane at ``z0``."""
    P = np.ascontiguousarray(p_cmd, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise ValueError(f"p_cmd must be a finite (T, 3) trajectory, got shape {P.shape}")
    k_t = stiffness if tangential_stiffness is None else tangential_stiffness
    pos, force, work, n_sub = _integrate(P, float(Ts), float(z0), float(stiffness), float(friction),
                                         float(servo_stiffness), float(k_t), float(mass), int(max_substeps))
    return {"p_tcp": pos, "force": force, "dissipated": work, "substeps": int(n_sub)}
