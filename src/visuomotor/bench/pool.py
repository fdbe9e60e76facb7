"""Run benchmark items in a spawn process pool (or in this process for one worker), yielding results as they end."""

from __future__ import annotations

import os
from multiprocessing import get_context
from typing import Any, Callable, Iterator

from visuomotor.jobs import die_with_parent


def _worker_init(parent_pid: int) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    die_with_parent(parent_pid)


def execute_pool(todo: list[Any], workers: int, fn: Callable[[Any], Any]) -> Iterator[Any]:
    """``fn`` of each item of ``todo`` as they finish (in this process for one worker, else a spawn pool of
    ``workers``; an interruption terminates the pool, and the workers end if this process is killed)."""
    if workers <= 1 or len(todo) <= 1:
        for item in todo:
            yield fn(item)
        return
    pool = get_context("spawn").Pool(workers, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        yield from pool.imap_unordered(fn, todo, chunksize=1)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
