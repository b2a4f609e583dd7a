"""--executor ray (graspkit.run.cluster) on a local Ray cluster of two workers on this machine: the same outputs as the
local executor, and a worker killed mid-task costs nothing (Ray retries the task; no missing, duplicate or
half-written output)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES, run_cli

pytest.importorskip("ray", reason="graspkit[cluster] is not installed (scripts/install.sh installs it)")


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster on 127.0.0.1 with two worker CPUs, for the module (starting one costs seconds)."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    yield ray
    ray.shutdown()


def _objects(tmp_path: Path, n: int) -> Path:
    d = tmp_path / "objects"
    d.mkdir()
    for i in range(n):
        shutil.copy(SAMPLES / "mug.obj", d / f"mug{i}.obj")
    return d


def _task_pids() -> list[int]:
    """Processes running a batch item as a Ray task (Ray titles a worker after the task it runs)."""
    pids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if b"ray::_with_threads" in (p / "cmdline").read_bytes():
                    pids.append(int(p.name))
            except OSError:
                continue
    return pids


def test_ray_gives_the_local_executor_outputs(tmp_path, ray_cluster):
    objs = _objects(tmp_path, 3)
    assert run_cli(["voxelize", objs, "-o", tmp_path / "local", "-q"]).exit_code == 0
    assert run_cli(["voxelize", objs, "--executor", "ray", "-o", tmp_path / "ray", "-q"]).exit_code == 0
    for i in range(3):
        a, b = np.load(tmp_path / "local" / f"mug{i}.voxels.npz"), np.load(tmp_path / "ray" / f"mug{i}.voxels.npz")
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    s_local = json.loads((tmp_path / "local" / "summary.json").read_text())
    s_ray = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert [(i["input"], i["status"], len(i["outputs"])) for i in s_local["items"]] == [(i["input"], i["status"], len(i["outputs"])) for i in s_ray["items"]]


def test_a_worker_killed_mid_task_is_retried(tmp_path, ray_cluster):
    objs = _objects(tmp_path, 4)
    killed = []

    def kill_one():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            pids = _task_pids()
            if pids:
                time.sleep(1.0)  # well inside the task (imports, model loading, sampling)
                try:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                except ProcessLookupError:
                    continue
            time.sleep(0.2)

    t = threading.Thread(target=kill_one)
    t.start()
    r = run_cli(["sample", objs, "-n", "2", "--no-refine", "--executor", "ray", "-o", tmp_path / "ray", "-q"])
    t.join()
    assert killed, "no Ray task was seen running"
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert summary["counts"] == {"ok": 4, "failed": 0, "skipped": 0}
    names = sorted(p.name for p in (tmp_path / "ray").iterdir())
    assert names == sorted([f"mug{i}.grasps.json" for i in range(4)] + [f"mug{i}.grasps.json.prov.json" for i in range(4)] + ["summary.json"])
    # identical to the local executor's (seeded), the retried item included
    assert run_cli(["sample", objs, "-n", "2", "--no-refine", "-o", tmp_path / "local", "-q"]).exit_code == 0
    for i in range(4):
        a = json.loads((tmp_path / "local" / f"mug{i}.grasps.json").read_text())["grasps"]
        b = json.loads((tmp_path / "ray" / f"mug{i}.grasps.json").read_text())["grasps"]
        assert [g["params"] for g in a] == [g["params"] for g in b]


def test_address_needs_the_ray_executor(tmp_path):
    r = run_cli(["voxelize", SAMPLES / "mug.obj", "--address", "auto", "-o", tmp_path])
    assert r.exit_code == 2 and "--executor ray" in r.output


def test_synth_dataset_on_ray_builds_the_local_shards(tmp_path, ray_cluster):
    from graspkit.grasp.synth.dataset import read_shards

    args = ["--objects", "4", "--per-object", "1", "--shard-size", "2", "--iterations", "3", "--no-hold", "-q"]
    assert run_cli(["synth-dataset", tmp_path / "local", *args]).exit_code == 0
    assert run_cli(["synth-dataset", tmp_path / "ray", *args, "--executor", "ray"]).exit_code == 0
    local, ray = list(read_shards(tmp_path / "local")), list(read_shards(tmp_path / "ray"))
    assert len(local) == len(ray) == 2
    for a, b in zip(local, ray):
        assert sorted(a) == sorted(b)
        for k in a:
            if np.asarray(a[k]).dtype.kind in "fiub":
                assert np.array_equal(a[k], b[k], equal_nan=np.asarray(a[k]).dtype.kind == "f"), k
    assert json.loads((tmp_path / "ray" / "dataset_card.json").read_text())["shards_done"] == 2
