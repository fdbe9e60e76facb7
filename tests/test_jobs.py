"""Pool workers do not outlive a killed parent (visuomotor.jobs.die_with_parent)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from visuomotor.jobs import die_with_parent, execute_jobs

# a parent that starts a pool whose two jobs sleep for a minute, and says when they run
PARENTS = {
    "execute_jobs": """
import time
from visuomotor.jobs import execute_jobs
execute_jobs(time.sleep, {"a": (60,), "b": (60,)}, backend="processes", workers=2, progress=False)
""",
    "execute_pool": """
import time
from visuomotor.bench.pool import execute_pool
for _ in execute_pool([60, 60], 2, time.sleep):
    pass
""",
}


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc to find the pool's workers")
@pytest.mark.parametrize("kind", sorted(PARENTS))
def test_workers_end_when_the_parent_is_killed(kind: str) -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENTS[kind]], env={**os.environ, "MUJOCO_GL": "egl"})
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while time.monotonic() < deadline and len(workers) < 2:  # the two workers (and the resource tracker)
            time.sleep(0.2)
            workers = {p for p in _children(parent.pid) if "spawn_main" in _cmdline(p)}
        assert len(workers) >= 2, "the pool's workers did not start"
        parent.send_signal(signal.SIGKILL)
        parent.wait(10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.2)
        survivors = [p for p in workers if _alive(p)]
        assert not survivors, f"workers {survivors} outlived their killed parent"
    finally:
        if parent.poll() is None:
            parent.kill()


def test_a_bad_poll_period_is_refused() -> None:
    with pytest.raises(ValueError, match="poll_s"):
        die_with_parent(poll_s=0)


def test_every_backend_runs_the_jobs() -> None:
    jobs = {"a": (2, 3), "b": (5, 1)}
    for backend in ("sequential", "processes"):
        assert execute_jobs(pow, jobs, backend=backend, workers=2, progress=False) == {"a": 8, "b": 5}
    with pytest.raises(ValueError, match="backend"):
        execute_jobs(pow, jobs, backend="threads", progress=False)  # type: ignore[arg-type]
