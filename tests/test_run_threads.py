"""A run owns its threads (graspkit.run.threads): each --jobs worker and each Ray task runs its share of the cores,
not one thread per core each."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from graspkit.run.threads import THREAD_ENV, available_cores, thread_share


def test_the_share_splits_the_cores_between_the_workers():
    assert thread_share(1, cores=8) == 8 and thread_share(2, cores=8) == 4 and thread_share(3, cores=8) == 2
    assert thread_share(32, cores=8) == 1  # never none
    assert thread_share(2, threads=3, cores=8) == 3  # --threads overrides
    assert 1 <= available_cores() <= (os.cpu_count() or 1)


def _report(item, outputs, options) -> dict:
    """A batch worker that writes its output and says how many threads its process runs."""
    import torch
    from threadpoolctl import threadpool_info

    Path(outputs[0]).write_text("ok")
    blas = [p["num_threads"] for p in threadpool_info()]
    return {"torch": torch.get_num_threads(), "env": [os.environ.get(k) for k in THREAD_ENV], "pools": max(blas) if blas else 0,
            "pid": os.getpid()}


def _run(tmp_path: Path, n_items: int, **kwargs) -> list[dict]:
    from graspkit.cli._batch import run_batch

    src = tmp_path / "in"
    src.mkdir(exist_ok=True)
    for i in range(n_items):
        (src / f"a{i}.obj").write_text("v 0 0 0\n")
    out = tmp_path / "out"
    code = run_batch("threads", [str(src)], (".obj",), lambda it: [it.output(out, ".done")], _report, {}, out, quiet=True, **kwargs)
    assert code == 0
    return [it["metrics"] for it in json.loads((out / "summary.json").read_text())["items"]]


@pytest.mark.parametrize("threads", [0, 3])
def test_each_worker_runs_its_share(tmp_path, threads):
    import numpy  # noqa: F401 - loaded here, as in a real run before its workers start: their BLAS pools are limited where they are
    import torch

    before = torch.get_num_threads()
    rows = _run(tmp_path, 4, jobs=2, threads=threads)
    share = thread_share(2, threads)
    assert len({r["pid"] for r in rows}) >= 1 and all(r["pid"] != os.getpid() for r in rows)  # run in worker processes
    for r in rows:
        assert r["torch"] == share, r
        assert r["env"] == [str(share)] * len(THREAD_ENV), r
        assert r["pools"] <= share, r
    if not threads:
        assert torch.get_num_threads() == before  # the parent's own threads are left as they were without --threads


def test_threads_given_apply_to_this_process_too(tmp_path, monkeypatch):
    import torch
    from threadpoolctl import threadpool_info, threadpool_limits

    before, pools = torch.get_num_threads(), {p["prefix"]: p["num_threads"] for p in threadpool_info()}
    for key in THREAD_ENV:
        monkeypatch.delenv(key, raising=False)
    try:
        rows = _run(tmp_path, 1, jobs=1, threads=1)
        assert rows[0]["torch"] == 1 and rows[0]["pid"] == os.getpid() and rows[0]["pools"] <= 1
    finally:  # the test process's threads as they were, for the tests after this one
        torch.set_num_threads(before)
        for prefix, n in pools.items():
            threadpool_limits(limits={prefix: n})
