r"""Classical controllers for the contact path-following envs, and the episode runner the benchmark uses.

Every controller sees what the RL agent sees — the TCP pose, the tool-frame wrench and the depth-estimated
surface point — plus the path definition; none reads the surface stiffness or friction. The interface is
``reset(env)`` then ``act(env)``, where ``env`` is the unwrapped :class:`~visuomotor.envs.contact_path.ContactPathEnv`;
``act`` returns either a normalized Cartesian action (3,) or, for joint-space controllers (``joint_space = True``),
a joint target for :meth:`ContactPathEnv.step_joints`.

* :class:`ForceBandController` — the hybrid force/position controller of thesis §5.4.3: an outer position loop
  in x–y follows a reference moving along the path; the z loop moves down while the pressing force is below
  4 N, up while above 8 N, and holds inside the band.
* :class:`AdmittanceController` — v_z from the force error (``F_d − f_z``) through an admittance gain, plus a
  lateral/progress position loop; the "manually designed admittance controllers" that collect LBMPC data.
* :class:`HumanLikeDemonstrator` — an admittance controller seen through a human's imperfections: reaction
  delay, a second-order (under-damped, overshooting) hand response, and command noise (§4.5 demonstrations).
* :class:`FDMPathFollower` — the FDM baseline (eqs. 4.6–4.7, :mod:`visuomotor.contact.fdm`) tracking the moving
  surface reference in joint space.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class _Env(Protocol):  # the parts of ContactPathEnv the controllers use
    p: FloatArray
    p_s: FloatArray
    p_start: FloatArray
    p_end: FloatArray
    R: FloatArray
    cfg: Any
    _t: int

    def _wrench_tool(self) -> FloatArray: ...
    def sense_path_point(self, arc: float) -> FloatArray: ...


def pressing_force(env: _Env) -> float:
    """Force pressing the tool into the surface (N, along the tool's z axis, which points into it)."""
    return -float(env._wrench_tool()[2])


@dataclass
class PathReference:
    """A point moving along the path at ``speed`` (m/s) from the start, draped on the *estimated* surface."""

    speed: float = 0.04

    def arc(self, env: _Env) -> float:
        length = float(np.linalg.norm((env.p_end - env.p_start)[:2]))
        return min(length, self.speed * env.cfg.ts * env._t)

    def point(self, env: _Env) -> FloatArray:
        return env.sense_path_point(self.arc(env))


def _xy_command(env: _Env, ref: PathReference, gain: float, lead: float) -> FloatArray:
    """Cartesian x–y velocity (m/s): feed-forward along the path plus a P correction to the moving reference."""
    target = env.sense_path_point(min(ref.arc(env) + lead, float(np.linalg.norm((env.p_end - env.p_start)[:2]))))
    fwd = (env.p_end - env.p_start)[:2]
    fwd = fwd / np.linalg.norm(fwd)
    v = ref.speed * fwd + gain * (target[:2] - env.p[:2])
    return v


class _SetpointController:
    """Shared part of the Cartesian controllers: they keep their own TCP setpoint ``p_set`` (as a position-based
    controller on a real arm does) and command the increment that reaches it. The env adds increments to the
    *measured* joints, so a controller that only sent "move down" when the force is low would let the contact
    relax whenever it stops; holding a setpoint below the surface holds the force."""

    speed: float
    xy_gain: float
    ref: PathReference

    def _reset_setpoint(self, env: _Env) -> None:
        self.p_set = np.array(env.p, dtype=float)

    def _action(self, env: _Env, vz: float) -> FloatArray:
        ts = env.cfg.ts
        self.p_set[:2] = self.p_set[:2] + ts * _xy_command(env, self.ref, self.xy_gain, 0.0)
        self.p_set[:2] += 0.5 * (env.p[:2] - self.p_set[:2])  # the x–y setpoint follows the measured TCP (no wind-up)
        self.p_set[2] += ts * vz
        step = self.p_set - env.p
        # never more than one full action away from the tool (anti-windup of the z integrator)
        step = np.clip(step, -env.cfg.v_limit * ts, env.cfg.v_limit * ts)
        self.p_set = env.p + step
        return np.clip(step / (env.cfg.v_limit * ts), -1.0, 1.0)


@dataclass
class ForceBandController(_SetpointController):
    """Hybrid force/position control (§5.4.3): x–y position loop, z force band ``[f_low, f_high]`` N — the z
    setpoint moves down at ``z_speed`` while the pressing force is below the band, up while above, holds inside."""

    f_low: float = 4.0
    f_high: float = 8.0
    z_speed: float = 0.005  # m/s of the z loop (0.1 mm per 20 ms step)
    speed: float = 0.04
    xy_gain: float = 2.0
    joint_space = False
    ref: PathReference = field(init=False)

    def __post_init__(self) -> None:
        if not (0.0 <= self.f_low < self.f_high):
            raise ValueError(f"need 0 ≤ f_low < f_high (N), got [{self.f_low}, {self.f_high}]")
        if not (self.z_speed > 0 and self.speed > 0 and self.xy_gain >= 0):
            raise ValueError("z_speed and speed must be > 0 m/s and xy_gain ≥ 0")
        self.ref = PathReference(self.speed)

    def reset(self, env: _Env) -> None:
        self._reset_setpoint(env)

    def act(self, env: _Env) -> FloatArray:
        f = pressing_force(env)
        vz = -self.z_speed if f < self.f_low else (self.z_speed if f > self.f_high else 0.0)
        return self._action(env, vz)


@dataclass
class AdmittanceController(_SetpointController):
    """Admittance control of the pressing force: the z setpoint moves at ``ż = −k_a (F_d − f_z)`` (m/s per N)
    towards the desired force ``F_d``, at ``approach_speed`` before the first contact; x–y position loop."""

    force: float = 6.0
    admittance: float = 0.002
    approach_speed: float = 0.01
    speed: float = 0.04
    xy_gain: float = 2.0
    joint_space = False
    ref: PathReference = field(init=False)

    def __post_init__(self) -> None:
        if not (self.force > 0 and self.admittance > 0 and self.approach_speed > 0 and self.speed > 0):
            raise ValueError("force (N), admittance (m/s/N), approach_speed and speed (m/s) must be > 0")
        self.ref = PathReference(self.speed)

    def reset(self, env: _Env) -> None:
        self._reset_setpoint(env)
        self._touched = False

    def act(self, env: _Env) -> FloatArray:
        f = pressing_force(env)
        self._touched = self._touched or f > 0.0
        vz = -self.approach_speed if not self._touched else -self.admittance * (self.force - f)
        return self._action(env, vz)


@dataclass
class HumanLikeDemonstrator:
    """An :class:`AdmittanceController` executed by an imperfect hand: the command reaches the tool after
    ``delay_steps`` steps through a second-order response (natural frequency ``omega`` rad/s, damping ratio
    ``zeta`` < 1 → overshoot) with Gaussian noise of ``noise`` (fraction of v_limit) on every step."""

    inner: AdmittanceController = field(default_factory=AdmittanceController)
    delay_steps: int = 5
    omega: float = 12.0
    zeta: float = 0.4
    noise: float = 0.15
    seed: int = 0
    joint_space = False

    def __post_init__(self) -> None:
        if not (0 <= self.delay_steps <= 100 and self.omega > 0 and 0 < self.zeta <= 2 and 0 <= self.noise <= 1):
            raise ValueError("need 0 ≤ delay_steps ≤ 100, omega > 0 rad/s, 0 < zeta ≤ 2, 0 ≤ noise ≤ 1")

    def reset(self, env: _Env) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._queue = [np.zeros(3) for _ in range(self.delay_steps)]
        self._u = np.zeros(3)
        self._du = np.zeros(3)
        self.inner.reset(env)

    def act(self, env: _Env) -> FloatArray:
        self._queue.append(self.inner.act(env))
        cmd = self._queue.pop(0)
        dt = env.cfg.ts
        acc = self.omega**2 * (cmd - self._u) - 2 * self.zeta * self.omega * self._du
        self._du = self._du + dt * acc
        self._u = self._u + dt * self._du
        return np.clip(self._u + self._rng.normal(0.0, self.noise, 3), -1.0, 1.0)


@dataclass
class FDMPathFollower:
    """FDM-H / FDM-L (thesis eqs. 4.6–4.7) tracking the moving surface reference with the tool pointing down."""

    gains: str = "high"
    speed: float = 0.04
    mass_model: str = "iiwa"
    armature: float = 0.1  # kg·m² per joint: reflected rotor inertia (estimate; the rigid-body H has none and the
    # thesis gains are unstable about the tool axis without it — see visuomotor.contact.fdm)
    joint_space = True

    def __post_init__(self) -> None:
        if self.gains not in ("high", "low"):
            raise ValueError(f"gains must be 'high' (FDM-H) or 'low' (FDM-L), got {self.gains!r}")
        self.ref = PathReference(self.speed)

    def reset(self, env: _Env) -> None:
        from visuomotor.contact.fdm import FDMController, fdm_h, fdm_l

        cfg = (fdm_h if self.gains == "high" else fdm_l)(mass_model=self.mass_model, armature=self.armature)
        self._R = np.array(env.R, dtype=float)
        self.ctrl = FDMController(env.robot, cfg)  # type: ignore[attr-defined]
        self.ctrl.reset(env.q)  # type: ignore[attr-defined]

    def act(self, env: _Env) -> FloatArray:
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = self._R, self.ref.point(env)
        return self.ctrl.command(env.q, target, env.cfg.ts)  # type: ignore[attr-defined]


def run_episode(env: Any, controller: Any, seed: int | None = None, options: dict[str, Any] | None = None,
                record: bool = True) -> dict[str, Any]:
    """Roll one episode of ``controller`` (a baseline above, or anything with ``act(env)``; SB3 models go through
    :class:`PolicyController`) and return its trajectory (arrays per step: ``tcp`` (T,3) m, ``tracking_error`` (T,)
    m, ``force`` (T,3) N world, ``force_norm``, ``normal_force``, ``reward``, ``action`` (T,3) normalized,
    ``observation``/``next_observation`` (T,n), ``safety``, ``in_contact``) and totals."""
    base = env.unwrapped
    obs, info0 = env.reset(seed=seed, options=options)
    controller.reset(base)
    rows: dict[str, list[Any]] = {k: [] for k in ("tcp", "tracking_error", "force", "force_norm", "normal_force",
                                                  "reward", "action", "observation", "next_observation", "safety",
                                                  "in_contact")}
    total, terms = 0.0, {}
    info: dict[str, Any] = {}
    while True:
        if hasattr(controller, "act_obs"):
            u = controller.act_obs(obs)
        else:
            u = controller.act(base)
        if getattr(controller, "joint_space", False):
            obs_next, r, term, trunc, info = base.step_joints(u)
            a = np.clip((info["tcp"] - (rows["tcp"][-1] if rows["tcp"] else base.p_prev)) /
                        (base.cfg.v_limit * base.cfg.ts), -1, 1)
        else:
            obs_next, r, term, trunc, info = env.step(np.asarray(u, dtype=np.float32))
            a = np.asarray(u, dtype=float)
        total += float(r)
        for k, v in info["reward_terms"].items():
            terms[k] = terms.get(k, 0.0) + float(v)
        if record:
            rows["tcp"].append(info["tcp"])
            rows["tracking_error"].append(info["tracking_error"])
            rows["force"].append(np.array(base.F, dtype=float))
            rows["force_norm"].append(info["force"])
            rows["normal_force"].append(info["normal_force"])
            rows["reward"].append(float(r))
            rows["action"].append(a)
            rows["observation"].append(np.asarray(obs, dtype=float))
            rows["next_observation"].append(np.asarray(obs_next, dtype=float))
            rows["safety"].append(info["safety"])
            rows["in_contact"].append(info["in_contact"])
        obs = obs_next
        if term or trunc:
            break
    out: dict[str, Any] = {k: np.asarray(v) for k, v in rows.items()} if record else {}
    out.update(stiffness=info0["stiffness"], friction=info0["friction"], steps=int(base._t), return_=total,
               reward_terms=terms, success=bool(info.get("success")), failure=info.get("failure", ""),
               final_observation=np.asarray(obs, dtype=float))
    return out


@dataclass
class PolicyController:
    """An SB3 policy (``model.predict``) in the runner's controller interface."""

    model: Any
    joint_space = False

    def reset(self, env: _Env) -> None:
        pass

    def act_obs(self, obs: NDArray[np.float32]) -> FloatArray:
        a, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(a, dtype=float)
