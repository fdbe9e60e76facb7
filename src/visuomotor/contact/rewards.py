r"""Rewards of contact-rich path following (thesis eqs. 4.9 and 4.14, deviation A14), as configuration values.

.. math::
    r = −w_d d^2 − w_s \frac{|s|}{\lVert c\rVert} − w_u \lVert u\rVert^2 + w_c C − w_f(\max(f_{max}, \lVert f_e\rVert) − f_{max})
        + w_{Δs} Δs

* ``d`` (m) — distance of the TCP to the surface-path point ``p_s`` (eq. 4.3); ``s`` (m) — signed distance to the
  end point along the path (eq. 4.2), ``‖c‖`` the path length, so the slicing term is the remaining fraction;
* ``u`` — the normalized action in [−1, 1]³ (the author's code uses the raw policy output; with u in m/s the
  effort weights of Table 4.4 would be meaningless);
* ``C = [f_z > f_min]`` (eq. 4.15) with the tool-frame pressing force ``f_z`` (N, positive into the surface);
* the ``as_coded`` preset adds the per-step progress ``Δs`` (m) the author's code rewards instead of the slicing
  penalty and uses ``|f_z|`` for the force ramp.

A terminating failure costs ``r_term`` (``termination="constant"``), or its own reward for every remaining
step (``"hold"``, the default for eq. 4.9, which prints no penalty: without one an agent earns more by leaving
the workspace at once than by cutting), or nothing (``"none"``).

Presets: ``eq4_9`` (w_d 1000, w_s 10, w_u 1e-6), ``table4_4`` (w_d 1000, w_s 2, w_u 0.3, w_c 0.75, w_f 0.006,
r_term 400; f_min 5 N, f_max 150 N from the code, the thesis gives none), ``as_coded`` (deviation A14) and
``tracking`` (ours, used to train the benchmark's agents): w_d = 1e5 — a 1 mm deviation costs 0.1 per step;
with d in metres the thesis' w_d = 1000 makes even a 1 cm deviation cost only 0.1 against up to 10 for the
slicing term, so the printed weights barely ask for accuracy — plus the code's progress reward (1000 per metre,
i.e. +1 for a full-speed step: immediate credit instead of the slicing term's long-horizon one, which keeps a
small weight w_s = 1), a light contact bonus above 1 N and a force ramp above 20 N, terminal penalty 200.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Termination = Literal["constant", "hold", "none"]


class RewardWeights(BaseModel):
    """All weights of the contact reward (see the module docstring); SI units (m, N)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    w_d: float = Field(1000.0, ge=0.0, le=1e9)
    w_s: float = Field(10.0, ge=0.0, le=1e6)
    w_u: float = Field(1e-6, ge=0.0, le=1e6)
    w_c: float = Field(0.0, ge=0.0, le=1e6)
    w_f: float = Field(0.0, ge=0.0, le=1e6)
    w_progress: float = Field(0.0, ge=0.0, le=1e9, description="weight of the per-step progress Δs (m), as coded")
    f_min: float = Field(5.0, ge=0.0, le=1e4, description="contact-bonus threshold on f_z (N)")
    f_max: float = Field(150.0, gt=0.0, le=1e5, description="force above which the ramp penalty starts (N)")
    force_on_fz: bool = Field(False, description="ramp on |f_z| (as coded) instead of ‖f_e‖ (eq. 4.14)")
    r_term: float = Field(0.0, ge=0.0, le=1e9, description="terminal penalty for termination='constant'")
    termination: Termination = "hold"


REWARD_PRESETS: dict[str, RewardWeights] = {
    "eq4_9": RewardWeights(w_d=1000.0, w_s=10.0, w_u=1e-6, termination="hold"),
    "table4_4": RewardWeights(w_d=1000.0, w_s=2.0, w_u=0.3, w_c=0.75, w_f=0.006, r_term=400.0, termination="constant"),
    "as_coded": RewardWeights(w_d=2.8, w_s=0.0, w_u=1.6e-5, w_c=1.7e-4, w_f=9.8e-6, w_progress=0.96, force_on_fz=True,
                              r_term=0.0, termination="none"),
    "tracking": RewardWeights(w_d=1e5, w_s=1.0, w_u=1e-3, w_c=0.1, f_min=1.0, w_f=0.1, f_max=20.0, w_progress=1000.0,
                              r_term=200.0, termination="constant"),
}


def reward_weights(preset: str, **overrides: float | str | bool) -> RewardWeights:
    """A preset with some fields replaced; ``ValueError`` listing the presets for an unknown name."""
    if preset not in REWARD_PRESETS:
        raise ValueError(f"reward preset must be one of {sorted(REWARD_PRESETS)}, got {preset!r}")
    base = REWARD_PRESETS[preset].model_dump()
    base.update(overrides)
    return RewardWeights(**base)
