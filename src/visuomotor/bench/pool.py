"""Run benchmark items in a spawn process pool (or in this process for one worker), yielding results as they end."""

from __future__ import annotations

import os
from multiprocessing import get_context
from typing import Any, Callable, Iterator


def _worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")


def execute_pool(todo: list[Any], workers: int, fn: Callable[[Any], Any]) -> Iterator[Any]:
    """``fn`` of each item of ``todo`` as they finish (in this process for one worker, else a spawn pool of
    ``workers``; an interruption terminates the pool)."""
    if workers <= 1 or len(todo) <= 1:
        for item in todo:
            yield fn(item)
        return
    pool = get_context("spawn").Pool(workers, initializer=_worker_init)
    try:
        yield from pool.imap_unordered(fn, todo, chunksize=1)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
