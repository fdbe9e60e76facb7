r"""The human side of the fallback: an operator interface with a simulated and a terminal implementation.

The planner hands a task to an :class:`Operator` — an M task directly, an At/S-At task after its automatic
attempts failed — and gets an :class:`OperatorResult`: done (with the time it took) or aborted. An S-At task
with ``assist`` asks the operator for the assisting part first (:meth:`Operator.assist`: lay the module on the
staging fixture), the robot does the rest.

- :class:`SimulatedOperator` — the simulated person of :mod:`visuomotor.teleop.operator`. A handed-over task
  that an arm's tool can do (unbolt, remove a part, sort) is **teleoperated**: the person drives that arm of the
  cell, in the run's current state, through the haptic stylus and the Cartesian mapping, and the referee checks
  the result; the time is the teleoperation's simulated time. Where teleoperation cannot help (an M step, a
  target out of every arm's reach, a payload or tool the arm cannot take) or fails, the person does it by hand:
  ``manual_s`` × a seeded log-normal factor (σ = 0.25) more.
- :class:`PromptOperator` — asks a person at the terminal to do the task on the real cell and to confirm
  (``y``), or abort the run (``a``); the time is the wall time until the answer.
- the web console (a later issue) implements the same two methods.
"""

from __future__ import annotations

import sys
import time
import zlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import IO, Any

import numpy as np

from visuomotor.planning.plan import Task


@dataclass
class OperatorResult:
    done: bool
    duration_s: float
    note: str = ""


def task_rng(seed: int, key: str) -> np.random.Generator:
    """A generator that depends only on the run's seed and ``key`` (a task and attempt): a resumed run draws what
    an uninterrupted one does."""
    return np.random.default_rng([seed, zlib.crc32(key.encode())])


class Operator(ABC):
    name: str = "operator"

    def bind(self, execution: Any) -> None:
        """Called by the executor before the run: an operator that acts in the cell reads the run's pack, set-up
        and state from it."""

    @abstractmethod
    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        """Do ``task`` (``reason``: why it was handed over — ``None`` for an M task)."""

    @abstractmethod
    def assist(self, task: Task, what: str, seed: int) -> OperatorResult:
        """The assisting part of an S-At task (``what``: e.g. ``stage``)."""


#: hand-over reasons after which teleoperating the same arm cannot help (the person works by hand)
NOT_TELEOPERABLE = frozenset({"unreachable", "payload_exceeded", "tool_mismatch", "no_tool", "blocked"})
TELEOP_SKILLS = ("unbolt", "remove_part", "sort")


class SimulatedOperator(Operator):
    name = "simulated"

    def __init__(self, sigma: float = 0.25, assist_s: float = 30.0, teleop: bool = True,
                 mapping: str = "cartesian") -> None:
        self.sigma, self.assist_s, self.teleop, self.mapping = sigma, assist_s, teleop, mapping
        self.ex: Any = None

    def bind(self, execution: Any) -> None:
        self.ex = execution

    def _by_hand(self, task: Task, seed: int) -> float:
        return task.manual_s * float(task_rng(seed, f"operator:{task.id}").lognormal(0.0, self.sigma))

    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        why = f" after {reason}" if reason else ""
        if self.teleop and self.ex is not None and task.skill in TELEOP_SKILLS and reason not in NOT_TELEOPERABLE:
            res = self._teleoperate(task, seed)
            if res is not None:
                ok, t, note = res
                if ok:
                    return OperatorResult(True, t, f"teleoperated ({self.mapping}){why}")
                return OperatorResult(True, t + self._by_hand(task, seed), f"by hand{why} (teleoperation: {note})")
        return OperatorResult(True, self._by_hand(task, seed), "by hand" + why)

    def _teleoperate(self, task: Task, seed: int) -> tuple[bool, float, str] | None:
        """The task teleoperated in the run's current cell state: (success, simulated s, reason) or ``None`` when
        no arm carries the tool."""
        from visuomotor.teleop.tasks import TeleopError, TeleopTaskConfig, run_teleop_task

        ex = self.ex
        decision = ex._operator_sort(task) if task.skill == "sort" else None  # the test bed decides the bin
        cfg = TeleopTaskConfig(task=task.skill, mapping=self.mapping, pack=ex.pack.name, setup=ex.setup.name,
                               target=task.target, seed=int(task_rng(seed, f"teleop:{task.id}").integers(2**31)),
                               record=False, time_budget_s=300.0, bin_category=decision)
        try:
            r = run_teleop_task(cfg, state=ex.state.cell_state(), pack_model=ex.pack, setup_spec=ex.setup)
        except TeleopError:
            return None
        return r.success, r.time_s, r.reason or ""

    def assist(self, task: Task, what: str, seed: int) -> OperatorResult:
        f = float(task_rng(seed, f"assist:{task.id}").lognormal(0.0, self.sigma))
        return OperatorResult(True, self.assist_s * f, f"{what} by hand")


class PromptOperator(Operator):
    """Asks at the terminal (``stdin``/``stdout`` injectable for tests)."""

    name = "prompt"

    def __init__(self, stdin: IO[str] | None = None, stdout: IO[str] | None = None) -> None:
        self.stdin, self.stdout = stdin or sys.stdin, stdout or sys.stdout

    def _ask(self, text: str) -> OperatorResult:
        t0 = time.monotonic()
        while True:
            self.stdout.write(text + " — done? [y = done / a = abort the run] ")
            self.stdout.flush()
            line = self.stdin.readline()
            if not line:
                return OperatorResult(False, time.monotonic() - t0, "no answer (end of input)")
            ans = line.strip().lower()
            if ans in ("y", "yes"):
                return OperatorResult(True, time.monotonic() - t0, "confirmed")
            if ans in ("a", "abort", "n", "no"):
                return OperatorResult(False, time.monotonic() - t0, "aborted by the operator")

    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        why = f" (automatic attempts ended with {reason})" if reason else ""
        return self._ask(f"[operator] step {task.step} '{task.step_name}': {task.skill} {task.target}{why}")

    def assist(self, task: Task, what: str, seed: int) -> OperatorResult:
        return self._ask(f"[operator] assist step {task.step}: {what} {task.target}")


OPERATORS: dict[str, Any] = {"simulated": SimulatedOperator, "prompt": PromptOperator}
#: every operator mode; ``console`` (the web console, :mod:`visuomotor.console.operator`) is constructed by the CLI,
#: which sits above the planner
OPERATOR_NAMES = ("simulated", "prompt", "console")
