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
    from graspkit.run.threads import thread_share, use_threads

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
        # each worker its share of the cores, set in the worker before it imports torch, open3d or a BLAS
        with ProcessPoolExecutor(max_workers=jobs, initializer=use_threads, initargs=(thread_share(jobs, threads),)) as pool:
            futures = [pool.submit(run_one, worker, item, outs, options) for item, outs in todo]
            try:
                for fut in as_completed(futures):
                    record(fut.result())
            except KeyboardInterrupt:
                pool.shutdown(wait=True, cancel_futures=True)  # items not started are dropped, running ones end
                raise
