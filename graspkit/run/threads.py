"""threads
=======

How many threads a batch run's processes use. torch, OpenMP (open3d, libigl), and numpy's BLAS each start one thread
per core by default, so N worker processes ran N x cores busy threads and thrashed (``--jobs 2`` on 2 cores took 21
times as long as ``--jobs 1``). A run owns its threads: each process gets its share of the cores (``thread_share``),
set before the heavy imports where it can be (the environment those libraries read when they load) and on the
libraries already loaded (torch's pools, BLAS through threadpoolctl).
"""

from __future__ import annotations

import os
import sys

#: The environment variables OpenMP, the BLAS libraries and numexpr read for their thread counts when they load.
THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def available_cores() -> int:
    """The cores this process may run on: its CPU affinity (a container's or ``taskset``'s limit), else all."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def thread_share(jobs: int, threads: int = 0, cores: int | None = None) -> int:
    """Threads for each of ``jobs`` worker processes: ``threads`` when given (> 0), else the cores split between the
    workers (``cores // jobs``, at least 1)."""
    if threads > 0:
        return threads
    return max(1, (cores or available_cores()) // max(1, jobs))


def use_threads(n: int):
    """Limit this process to ``n`` threads: the environment read by libraries not loaded yet (``THREAD_ENV``), and
    those loaded already: torch's intra-op pool (and its inter-op pool while it can still be set), the BLAS and
    OpenMP pools of numpy, scipy and open3d (threadpoolctl). Returns threadpoolctl's limiter (its
    ``restore_original_limits()`` undoes the pools' part), or None when no BLAS was loaded."""
    for key in THREAD_ENV:
        os.environ[key] = str(n)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(n)
        try:
            torch.set_num_interop_threads(n)
        except RuntimeError:  # torch allows it once, before any inter-op work: the earlier setting stays
            pass
    if "numpy" in sys.modules:  # a loaded BLAS ignores the environment: limit its pool where it is
        from threadpoolctl import threadpool_limits

        return threadpool_limits(limits=n)
    return None


def thread_report() -> dict:
    """The threads this process would use now: torch's (when loaded), the environment's, the loaded pools'."""
    out = {"cores": available_cores(), "env": {k: os.environ.get(k) for k in THREAD_ENV}}
    if "torch" in sys.modules:
        torch = sys.modules["torch"]
        out["torch"] = {"intra_op": torch.get_num_threads(), "inter_op": torch.get_num_interop_threads()}
    if "numpy" in sys.modules:
        from threadpoolctl import threadpool_info

        out["pools"] = [{"api": p.get("user_api"), "library": p.get("internal_api"), "threads": p.get("num_threads")} for p in threadpool_info()]
    return out
