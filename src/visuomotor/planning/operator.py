r"""The human side of the fallback: an operator interface with a simulated and a terminal implementation.

The planner hands a task to an :class:`Operator` — an M task directly, an At/S-At task after its automatic
attempts failed — and gets an :class:`OperatorResult`: done (with the time it took) or aborted. An S-At task
with ``assist`` asks the operator for the assisting part first (:meth:`Operator.assist`: lay the module on the
staging fixture), the robot does the rest.

- :class:`SimulatedOperator` — does the task by hand in the simulated cell: the part leaves the pack for its
  bin after ``manual_s`` × a seeded log-normal factor (σ = 0.25). It does not drive an arm yet: the
  teleoperation issue replaces the hand-work by an operator who drives the cell's arm through the teleoperation
  interface, so that a taken-over task moves the same simulated robot as an automatic one.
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
from typing import IO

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

    @abstractmethod
    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        """Do ``task`` (``reason``: why it was handed over — ``None`` for an M task)."""

    @abstractmethod
    def assist(self, task: Task, what: str, seed: int) -> OperatorResult:
        """The assisting part of an S-At task (``what``: e.g. ``stage``)."""


class SimulatedOperator(Operator):
    name = "simulated"

    def __init__(self, sigma: float = 0.25, assist_s: float = 30.0) -> None:
        self.sigma, self.assist_s = sigma, assist_s

    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        f = float(task_rng(seed, f"operator:{task.id}").lognormal(0.0, self.sigma))
        return OperatorResult(True, task.manual_s * f, "by hand" + (f" after {reason}" if reason else ""))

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


OPERATORS = {"simulated": SimulatedOperator, "prompt": PromptOperator}
