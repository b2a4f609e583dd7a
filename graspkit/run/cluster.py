"""cluster
=======

The Ray executor of batch runs (``--executor ray``): one Ray task per input file, for asset libraries beyond one
machine. Optional: ``pip install graspkit[cluster]``.

* Without an address, a local Ray cluster of ``num_cpus`` workers is started for the run and stopped after it;
  with one (``ray://HEAD:10001``, ``auto`` on a node of a running cluster), the tasks go to that cluster, whose nodes
  must have graspkit installed and see the input and output folders at the same paths (a shared file system).
* Each task runs the batch runner's own item function (``graspkit.cli._batch.run_one``: the output lock, the
  resume check, the worker, atomic writes), so results are those of the local executor. A task whose worker
  process dies (a node lost, an OOM kill) is retried by Ray (``max_retries``); since every output is written
  atomically, a retried item leaves no half-written or duplicate file, and its lock, left by the dead attempt, is
  taken over (the lock carries the run's id; ``graspkit.run.inputs.acquire_output_lock``). Locks and temporaries also
  carry their machine: another machine's are never judged by this one's pids, so a concurrent run elsewhere keeps
  its items and its files being written; a lock of another run's lost node is reported with its path (delete it, or
  rerun once that run is over).

Why Ray and not a queue of our own: retries on worker loss, scheduling over nodes and the cluster launchers
(``ray up``, KubeRay) are what a library beyond one machine needs, and Ray is the maintained tool for them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

from graspkit.errors import GraspkitError


class ClusterError(GraspkitError):
    """Ray is missing or its cluster cannot be reached."""


class RayExecutor:
    """``map_unordered(fn, args)``: ``fn(*a)`` for each tuple ``a`` as a Ray task, results as they complete."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None, max_retries: int = 3):
        try:
            import ray
        except ImportError:
            raise ClusterError("--executor ray needs Ray: pip install 'graspkit[cluster]'") from None
        self.ray, self.max_retries, self.started = ray, max_retries, False
        if not ray.is_initialized():
            try:
                if address:
                    ray.init(address=address, log_to_driver=False)
                else:
                    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ClusterError(f"could not start or reach a Ray cluster{f' at {address}' if address else ''}: {exc}") from None
            self.started = True

    def map_unordered(self, fn: Callable, args: Iterable[tuple], threads: int = 1) -> Iterator:
        """``fn(*a)`` as tasks that each declare ``threads`` CPUs to Ray's scheduler and run that many threads."""
        remote = self.ray.remote(num_cpus=threads, max_retries=self.max_retries)(_with_threads)
        pending = [remote.remote(threads, fn, *a) for a in args]
        try:
            while pending:
                done, pending = self.ray.wait(pending, num_returns=1)
                yield self.ray.get(done[0])
        finally:
            for ref in pending:  # an interrupt: the tasks not finished are cancelled
                self.ray.cancel(ref, force=True)

    def shutdown(self) -> None:
        if self.started:
            self.ray.shutdown()
            self.started = False


def _with_threads(threads: int, fn: Callable, *args):
    """A Ray task: this worker process limited to the task's ``threads`` (``graspkit.run.threads.use_threads``), then
    ``fn(*args)``."""
    from graspkit.run.threads import use_threads

    use_threads(threads)
    return fn(*args)
