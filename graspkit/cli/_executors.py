"""Where a batch's items run: in this process, in ``--jobs`` worker processes, or as Ray tasks."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed

from graspkit.cli._console import usage_error
from graspkit.errors import GraspkitError


def ray_map(fn: Callable, args: list[tuple], address: str | None, jobs: int, threads: int = 1):
    """``fn(*a)`` for each argument tuple as a Ray task (``graspkit.run.cluster``), the results as they complete; the
    executor is started (a usage error when Ray is missing or unreachable) and stopped around the iteration."""
    from graspkit.run.cluster import RayExecutor

    try:
        ex = RayExecutor(address, jobs)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    try:
        yield from ex.map_unordered(fn, args, threads)
    finally:
        ex.shutdown()


def ray_shards(build: Callable, args: list[tuple], address: str | None, jobs: int, on_done: Callable[[], None]) -> None:
    """``build(*a)`` for each shard's argument tuple as a Ray task, ``on_done()`` after each (the dataset commands'
    ``--executor ray``: one task per shard; shards are written atomically, so a retried task leaves no partial one)."""
    for _ in ray_map(build, args, address, jobs):
        on_done()


def execute(todo: list, run_one: Callable, worker, options: dict, executor: str, jobs: int, address: str | None, record: Callable,
            started: Callable, stopped: Callable[[], bool], threads: int = 0) -> None:
    """Run ``run_one(worker, item, outputs, options)`` (``graspkit.cli._batch``'s, a picklable function) for each
    (item, outputs) of ``todo`` on the ``executor``, ``record(result)`` as each ends; ``started(item)`` before an item
    runs in this process; ``stopped()``: a stop signal came (raises KeyboardInterrupt between items). ``threads``:
    each worker process's or Ray task's threads (0: the cores split between the ``jobs`` workers; a Ray task 1, as
    it declares one CPU to the scheduler)."""
    from graspkit.run.threads import thread_share

    if executor == "ray" and todo:
        # absolute paths for the cluster's workers (another cwd, another node); the results name the inputs
        # and outputs as this run was given them, as the local executor's do
        from dataclasses import replace

        given = {str(item.path.absolute()): (str(item.path), [str(o) for o in outs]) for item, outs in todo}
        tasks = [(worker, replace(item, path=item.path.absolute()), [o.absolute() for o in outs], options) for item, outs in todo]
        for res in ray_map(run_one, tasks, address, jobs, threads or 1):
            name, outs = given.get(res.input, (res.input, None))
            res.input = name
            if outs is not None and res.outputs:
                res.outputs = outs
            record(res)
            if stopped():
                raise KeyboardInterrupt
    elif jobs == 1 or len(todo) <= 1:
        for item, outs in todo:
            if stopped():
                raise KeyboardInterrupt
            started(item)
            res = run_one(worker, item, outs, options)
            if stopped():  # interrupted inside the item: its answer is not trusted
                raise KeyboardInterrupt
            record(res)
    else:
        _run_pool(todo, run_one, worker, options, jobs, thread_share(jobs, threads), record, stopped)


def _worker_init(threads: int, parent: int) -> None:
    """A ``--jobs`` worker's start: its signals (``worker_signals``), then its share of the cores, set before it
    imports torch, open3d or a BLAS."""
    from graspkit.cli._signals import worker_signals
    from graspkit.run.threads import use_threads

    worker_signals(parent)
    use_threads(threads)


def _run_pool(todo: list, run_one: Callable, worker, options: dict, jobs: int, threads: int, record: Callable,
              stopped: Callable[[], bool]) -> None:
    """``todo`` in ``jobs`` worker processes. On a stop signal (KeyboardInterrupt here, or ``stopped()``) the items
    not started are dropped and the workers are stopped at once (SIGTERM, then SIGKILL after a grace): the batch's
    clean-up (``graspkit.cli._summary.keep_finished``) then keeps the items whose outputs were all written and removes
    the rest. A worker that dies on its own (out of memory, a crash in native code) breaks the pool: the items it left
    unanswered run again in a new one, and an item that breaks a pool twice fails, never the run."""
    from graspkit.run.inputs import ItemResult

    broken_before: set[int] = set()
    while todo:
        broken = _pool_round(todo, run_one, worker, options, jobs, threads, record, stopped)
        again = []
        for k in broken:
            item, outs = todo[k]
            key = id(item)
            if key in broken_before:
                record(ItemResult(str(item.path), "failed", message=f"{item.path}: the worker process running it died (out of memory, "
                                  "or a crash in native code); rerun it alone with --jobs 1"))
            else:
                broken_before.add(key)
                again.append((item, outs))
        todo = again


def _pool_round(todo: list, run_one: Callable, worker, options: dict, jobs: int, threads: int, record: Callable,
                stopped: Callable[[], bool]) -> list[int]:
    """One pool over ``todo``; returns the indices of the items a dying worker left unanswered."""
    import multiprocessing
    import os
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init, initargs=(threads, os.getpid()))
    futures: dict = {}
    broken: list[int] = []
    try:
        futures = {pool.submit(run_one, worker, item, outs, options): k for k, (item, outs) in enumerate(todo)}
        for fut in as_completed(futures):
            try:
                res = fut.result()
            except BrokenProcessPool:
                broken.append(futures[fut])
                continue
            record(res)
            if stopped():
                raise KeyboardInterrupt
        pool.shutdown(wait=True)
    except KeyboardInterrupt:
        # no Future.cancel(): the pool marks every unanswered future broken once its workers are gone, and a
        # cancelled one makes its manager thread fail (CPython 3.11: InvalidStateError in terminate_broken)
        workers = multiprocessing.active_children()
        for p in workers:
            p.terminate()
        for p in workers:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
        pool.shutdown(wait=True)
        raise
    return sorted(broken)
