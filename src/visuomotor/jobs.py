"""Run independent jobs sequentially, in a spawned process pool or on Ray (local or a cluster), with a progress bar.

Used by the RL sweeps, the contact benchmark's sweeps and the perception dataset generator; every job is a
module-level function and its arguments (picklable), so the three backends give the same results.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable, Literal

Backend = Literal["sequential", "processes", "ray"]


def die_with_parent(parent_pid: int | None = None, poll_s: float = 0.5) -> None:
    """Make this (worker) process exit when the process that started it dies.

    A pool's workers are separate processes: when the parent is killed outright (``SIGKILL``, an out-of-memory kill,
    a closed terminal) nothing tells them, and a worker would finish its job — a training run, a benchmark trial —
    and keep writing into the run folder that a resumed command is writing too. A daemon thread checks every
    ``poll_s`` seconds that this process's parent is still ``parent_pid`` and ends the process (``os._exit(1)``)
    once it is not (the orphan was re-parented). Give the parent's pid (``initargs=(os.getpid(),)``): a worker
    that is still starting when the parent dies would otherwise take its new parent for the real one. Use it as
    the pool's initializer (or call it from one)."""
    if not poll_s > 0:
        raise ValueError(f"poll_s must be > 0 s, got {poll_s}")
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    if os.getppid() != parent:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def execute_jobs(fn: Any, jobs: dict[str, tuple[Any, ...]], backend: Backend = "sequential", workers: int = 2,
                 ray_address: str | None = None, progress: bool = True, desc: str = "sweep", unit: str = "run",
                 on_result: Callable[[str, Any], None] | None = None) -> dict[str, Any]:
    """``{name: fn(*args)}`` for ``jobs = {name: args}`` on the ``sequential``, ``processes`` (spawned pool of
    ``workers``) or ``ray`` backend (local Ray with ``workers`` CPUs, or the cluster at ``ray_address``; one CPU per
    task). ``fn`` must be importable (a module-level function). ``on_result(name, result)`` is called in this process as
    each job ends (in completion order). Pool workers end when this process dies (:func:`die_with_parent`)."""
    from tqdm import tqdm

    results: dict[str, Any] = {}

    def _done(name: str) -> None:
        bar.update(1)
        if on_result is not None:
            on_result(name, results[name])

    bar = tqdm(total=len(jobs), unit=unit, desc=desc, disable=not progress)
    if backend == "sequential":
        for name, args in jobs.items():
            results[name] = fn(*args)
            _done(name)
    elif backend == "processes":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                 initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
            futs = {pool.submit(fn, *args): name for name, args in jobs.items()}
            for f in as_completed(futs):
                results[futs[f]] = f.result()
                _done(futs[f])
    elif backend == "ray":
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - depends on the optional extra
            raise RuntimeError("backend 'ray' needs the optional extra: pip install 'visuomotor[ray]'") from exc
        if not ray.is_initialized():
            if ray_address:
                ray.init(address=ray_address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(num_cpus=1)(fn)
        refs = {remote.remote(*args): name for name, args in jobs.items()}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                results[refs[r]] = ray.get(r)
                _done(refs[r])
    else:
        raise ValueError(f"backend must be 'sequential', 'processes' or 'ray', got {backend!r}")
    bar.close()
    return {k: results[k] for k in jobs}
