r"""The common frame of every skill: a typed config, the run template and the failure signal.

A skill is a class with a pydantic ``Config`` and one method, :meth:`Skill.execute`, written as straight-line
code over the cell's motion primitives. :meth:`Skill.run` wraps it: it picks the arm (the first of the set-up
carrying the tool the skill needs), records the phases and a trace, enforces the time budget, turns a
:class:`SkillFailure` into a failed :class:`~visuomotor.disassembly.outcome.Outcome` with its reason, and always
leaves the arm holding still. A skill reads the world only through the cell's sensors and the
:class:`~visuomotor.disassembly.perception.Perception` it is given.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar, Iterator

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.disassembly.faults import ActiveFaults
from visuomotor.disassembly.outcome import REASONS, Outcome, Phase, SkillError
from visuomotor.disassembly.perception import Perception


class SkillFailure(Exception):
    """Raised inside :meth:`Skill.execute` to end the skill with a failure reason from :data:`REASONS`."""

    def __init__(self, reason: str, message: str = "") -> None:
        if reason not in REASONS:
            raise ValueError(f"unknown failure reason {reason!r}")
        super().__init__(f"{reason}: {message}")
        self.reason = reason
        self.message = message


#: guard results that stop a motion for a contact: the wrist force, or a collision of an arm link
CONTACT_STOPS = ("force_limit", "collision")


def guard_failure(guard: str | None, message: str) -> SkillFailure:
    """The failure a tripped guard means: its own reason where it names one (``force_limit``, ``collision``,
    ``grasp_lost``), ``force_limit`` otherwise."""
    return SkillFailure(guard if guard in REASONS else "force_limit", message)


class SkillConfig(BaseModel):
    """Settings every skill has."""

    model_config = ConfigDict(extra="forbid")
    time_budget_s: float = Field(90.0, gt=0, le=3600)
    force_limit_n: float = Field(40.0, gt=0, le=500)  # the thesis' task force limit
    guard_fraction: float = Field(0.8, gt=0.1, le=1.0)  # guards stop at this fraction of the limit
    trace_hz: float = Field(25.0, gt=0, le=500)


class Timeout(Exception):
    pass


@dataclass
class Context:
    """What :meth:`Skill.execute` works with."""

    cell: Any
    arm: Any  # ArmRuntime
    target: str
    perception: Perception
    faults: ActiveFaults
    outcome: Outcome
    rng: np.random.Generator
    deadline: float
    trace: dict[str, list[Any]] = field(default_factory=dict)
    phase_name: str = "start"

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        t0 = self.cell.t
        self.phase_name = name
        try:
            yield
        except SkillFailure:
            self.outcome.phases.append(Phase(name, t0, self.cell.t, "failed"))
            raise
        self.outcome.phases.append(Phase(name, t0, self.cell.t))

    def recovered(self, what: str) -> None:
        self.outcome.recoveries.append(what)
        if self.outcome.phases:
            self.outcome.phases[-1].status = "recovered"

    def measure(self, **values: Any) -> None:
        self.outcome.measurements.update(values)

    def check_time(self) -> None:
        if self.cell.t > self.deadline:
            raise Timeout()


class Skill(ABC):
    """Base class: ``name``, the tool kind it needs, its ``Config`` and :meth:`execute`."""

    name: ClassVar[str]
    tool_kind: ClassVar[str | tuple[str, ...]]
    Config: ClassVar[type[SkillConfig]] = SkillConfig
    #: component types the skill acts on (``None``: the skill checks its targets itself)
    target_types: ClassVar[tuple[str, ...] | None] = None

    def __init__(self, config: SkillConfig | dict[str, Any] | None = None) -> None:
        if config is None:
            config = self.Config()
        elif isinstance(config, dict):
            config = self.Config(**config)
        self.config = config

    # ------------------------------------------------------------------------------------------------ hooks
    def check_target(self, cell: Any, target: str) -> None:
        """Raise :class:`SkillError` for a target this skill cannot act on (wrong kind of item); by default a
        component whose type is one of :attr:`target_types`."""
        if self.target_types is None:
            return
        comps = cell.pack.components
        if target not in comps or comps[target].type not in self.target_types:
            what = f"a {comps[target].type}" if target in comps else "not a component"
            examples = [c.id for c in comps.values() if c.type in self.target_types][:3]
            raise SkillError(f"{self.name} needs a {' / '.join(self.target_types)}; {target!r} is {what}"
                             + (f" (e.g. {', '.join(examples)})" if examples else ""))

    def tool_for(self, cell: Any, target: str) -> str | tuple[str, ...]:
        return self.tool_kind

    @abstractmethod
    def execute(self, ctx: Context) -> None:
        """The skill itself: return on success, raise :class:`SkillFailure` otherwise."""

    def after(self, ctx: Context) -> None:
        """Called after execute (success or failure) to fill measurements."""

    # ------------------------------------------------------------------------------------------------ template
    def pick_arm(self, cell: Any, target: str) -> Any:
        kinds = self.tool_for(cell, target)
        kinds = (kinds,) if isinstance(kinds, str) else kinds
        for kind in kinds:
            for a in cell.arms.values():
                if a.tool_kind == kind:
                    return a
        return None

    def run(self, cell: Any, target: str, perception: Perception, faults: ActiveFaults | None = None,
            seed: int = 0, arm_id: str | None = None) -> Outcome:
        """Execute the skill on ``target`` and return its outcome (never raises for a failed execution);
        ``arm_id``: the arm a planner allocated (default: the first arm with the tool)."""
        self.check_target(cell, target)
        faults = faults or ActiveFaults()
        if arm_id is not None:
            if arm_id not in cell.arms:
                raise SkillError(f"set-up {cell.setup.name} has no arm {arm_id!r}; arms: {', '.join(cell.arms)}")
            arm = cell.arms[arm_id]
            kinds = self.tool_for(cell, target)
            if arm.tool_kind not in ((kinds,) if isinstance(kinds, str) else kinds):
                arm = None
        else:
            arm = self.pick_arm(cell, target)
        out = Outcome(skill=self.name, target=target, arm=None if arm is None else arm.id, success=False,
                      force_limit_n=self.config.force_limit_n)
        t0, wall0 = cell.t, time.perf_counter()
        sim0_wall = cell.wall_time
        ctx = Context(cell, arm, target, perception, faults, out, np.random.default_rng(seed),
                      deadline=cell.t + self.config.time_budget_s)
        blockers = [b for b in cell.pack.blockers(target) if b not in cell.state.removed]
        hook = self._tracer(ctx)
        cell.step_hooks.append(hook)
        for a in cell.arms.values():
            a.mj.reset_monitor()
        cell.monitor.peak_force_n = {k: 0.0 for k in cell.monitor.peak_force_n}
        try:
            if blockers:
                raise SkillFailure("blocked", f"remove first: {', '.join(blockers[:8])}"
                                   + (" …" if len(blockers) > 8 else ""))
            if arm is None:
                kinds = self.tool_for(cell, target)
                raise SkillFailure("no_tool", f"set-up {cell.setup.name} has no arm with a {kinds}")
            self.execute(ctx)
            out.success = True
        except SkillFailure as exc:
            out.reason, out.message = exc.reason, exc.message
        except Timeout:
            out.reason, out.message = "timeout", f"over the {self.config.time_budget_s:.0f} s budget"
        finally:
            cell.step_hooks.remove(hook)
            if arm is not None:
                arm.hold()
        self.after(ctx)
        out.sim_time_s = cell.t - t0
        out.wall_time_s = time.perf_counter() - wall0
        out.measurements["physics_wall_time_s"] = cell.wall_time - sim0_wall
        if arm is not None:
            out.peak_force_n = cell.monitor.peak_force_n.get(arm.id, 0.0)
        out.limits = cell.limit_counts()
        out.trace = {k: list(v) for k, v in ctx.trace.items()}
        return out

    def _tracer(self, ctx: Context) -> Any:
        every = max(1, int(round(1.0 / (self.config.trace_hz * ctx.cell.dt))))
        tr = ctx.trace
        for k in ("t", "tcp", "force", "phase"):
            tr[k] = []

        def hook(cell: Any) -> None:
            if cell.steps % every:
                return
            if cell.t > ctx.deadline:
                raise Timeout()
            tr["t"].append(cell.t)
            if ctx.arm is not None:
                tr["tcp"].append(ctx.arm.mj.wMt()[:3, 3].tolist())
                tr["force"].append(cell.wrench_ext(ctx.arm.id, noisy=False)[:3].tolist())
            tr["phase"].append(ctx.phase_name)

        return hook


class SkillRegistry(dict[str, type[Skill]]):
    def make(self, name: str, config: dict[str, Any] | None = None) -> Skill:
        if name not in self:
            raise SkillError(f"unknown skill {name!r}; valid skills: {', '.join(sorted(self))}")
        return self[name](config)


SKILLS = SkillRegistry()


def register(cls: type[Skill]) -> type[Skill]:
    SKILLS[cls.name] = cls
    return cls
