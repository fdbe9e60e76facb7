r"""The ``console`` operator of ``visuomotor disassemble``: every handed-over step is flagged on the web console.

A step that an arm's tool can do opens a live simulation of the cell in the run's current state with that arm
under the person's keyboard/gamepad (the console's :class:`~visuomotor.console.live.LiveCell`); a manual step
shows its description only. The person presses **Done** (the run records the step as done by the operator,
with the wall time it took) or **Abort** (the run stops, resumable).
"""

from __future__ import annotations

import time
from typing import Any

from visuomotor.planning.operator import NOT_TELEOPERABLE, TELEOP_SKILLS, Operator, OperatorResult
from visuomotor.planning.plan import Task


class ConsoleOperator(Operator):
    name = "console"

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, fps: float = 25.0,
                 size: tuple[int, int] = (640, 480), timeout_s: float | None = None) -> None:
        self.host, self.port, self.fps, self.size, self.timeout_s = host, port, fps, size, timeout_s
        self.ex: Any = None
        self.server: Any = None
        self.hub: Any = None

    def bind(self, execution: Any) -> None:
        import threading

        from visuomotor.console.app import Hub, serve

        self.ex = execution
        if self.server is None:
            self.hub = Hub()
            self.server = serve(self.hub, host=self.host, port=self.port)
            threading.Thread(target=self.server.run, name="visuomotor-console", daemon=True).start()
            t0 = time.monotonic()
            while not self.server.started and time.monotonic() - t0 < 15:
                time.sleep(0.05)
            print(f"[console] operator console on http://{self.host}:{self.port}/", flush=True)

    def close(self) -> None:
        if self.server is not None:
            self.server.should_exit = True

    def _plan(self, flagged: str) -> list[dict[str, Any]]:
        ex = self.ex
        out = []
        for tid in ex.state.order:
            t = ex.plan.task(tid)
            status = "flagged" if tid == flagged else "done" if tid in ex.state.done else ""
            out.append({"id": tid, "name": f"{t.step_name} — {t.target}", "level": t.level, "status": status})
        return out

    def _ask(self, task: Task, reason: str | None, what: str | None = None) -> OperatorResult:
        from visuomotor.console.live import LiveCell
        from visuomotor.teleop.tasks import TeleopError

        ex = self.ex
        flag = {"task": task.id, "name": what or task.step_name, "level": task.level,
                "reason": f"automatic attempts ended with {reason}" if reason else ("assist" if what else None)}
        live = None
        if what is None and task.skill in TELEOP_SKILLS and reason not in NOT_TELEOPERABLE:
            try:
                live = LiveCell(pack=ex.pack.name, setup=ex.setup.name, task=task.skill, target=task.target,
                                seed=ex.seed, size=self.size, fps=self.fps, plan=self._plan(task.id), flag=flag,
                                state=ex.state.cell_state(), pack_model=ex.pack, setup_spec=ex.setup).start()
                flag["arm"] = live.arm.id
            except TeleopError:
                live = None
        t0 = time.monotonic()
        self.hub.flag(live, {"flag": flag, "plan": self._plan(task.id)})
        print(f"[console] flagged {task.id} ({task.level}) — waiting for done/abort", flush=True)
        decision = self.hub.wait_decision(self.timeout_s)
        if live is not None:
            live.stop()
        self.hub.flag(None, {"flag": None, "plan": self._plan("")})
        took = time.monotonic() - t0
        if decision == "done":
            return OperatorResult(True, took, "done in the console" + (" (teleoperated)" if live else ""))
        return OperatorResult(False, took, "aborted in the console" if decision == "abort" else "no answer")

    def perform(self, task: Task, reason: str | None, seed: int) -> OperatorResult:
        return self._ask(task, reason)

    def assist(self, task: Task, what: str, seed: int) -> OperatorResult:
        return self._ask(task, None, f"{what} {task.target}")
