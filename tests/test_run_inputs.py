from __future__ import annotations

import json
import os

import numpy as np
import pytest
from conftest import run_cli, sphere

from graspkit.errors import InputError
from graspkit.run.inputs import collect_inputs, output_state


def _folder(tmp_path, n=3, broken=True):
    d = tmp_path / "assets"
    (d / "sub").mkdir(parents=True)
    for i in range(n):
        sphere(0.03 + 0.01 * i, subdivisions=2).export(d / ("sub" if i == 0 else ".") / f"ball{i}.obj")
    if broken:
        (d / "broken.obj").write_text("v 0 0 0\nv nan 1 0\nv 0 1 0\nf 1 2 3\n")
    (d / "notes.txt").write_text("not a mesh")
    return d


def test_collect_inputs_folder_glob_file(tmp_path):
    d = _folder(tmp_path)
    items = collect_inputs([d], [".obj"])
    assert sorted(i.rel.as_posix() for i in items) == ["ball1.obj", "ball2.obj", "broken.obj", "sub/ball0.obj"]
    items = collect_inputs([str(d / "*.obj"), d / "ball1.obj"], [".obj"])  # duplicates dropped
    assert len(items) == 3
    with pytest.raises(InputError, match="no such file"):
        collect_inputs([tmp_path / "missing"], [".obj"])
    with pytest.raises(InputError, match="matches no"):
        collect_inputs([str(tmp_path / "*.stl")], [".stl"])


def test_output_state(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert output_state([a, b], force=False, skip_existing=True) == "run"
    a.write_text("x")
    assert output_state([a, b], force=False, skip_existing=False) == "exists"
    assert output_state([a, b], force=False, skip_existing=True) == "run"  # an interrupted item resumes
    assert output_state([a, b], force=True, skip_existing=False) == "run"
    b.write_text("x")
    assert output_state([a, b], force=False, skip_existing=True) == "skip"


def test_broken_file_fails_alone_exit_1_and_summary(tmp_path):
    d = _folder(tmp_path)
    out = tmp_path / "out"
    res = run_cli(["voxelize", d, "-o", out, "--quiet"])
    assert res.exit_code == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"] == {"ok": 3, "failed": 1, "skipped": 0}
    failed = [i for i in summary["items"] if i["status"] == "failed"]
    assert "broken.obj" in failed[0]["message"] and "NaN" in failed[0]["message"]
    assert (out / "sub" / "ball0.voxels.npz").is_file() and (out / "ball2.voxels.npz").is_file()
    # each output has its provenance sidecar with the input's hash
    prov = json.loads((out / "ball1.voxels.npz.prov.json").read_text())
    assert prov["inputs"][0]["sha256"] and prov["graspkit_version"] and prov["config"]["fractions"]
    assert not list(out.rglob(".*tmp*"))


def test_existing_outputs_refused_skipped_or_forced(tmp_path):
    d = _folder(tmp_path, n=2, broken=False)
    out = tmp_path / "out"
    assert run_cli(["voxelize", d, "-o", out, "-q"]).exit_code == 0
    before = (out / "ball1.voxels.npz").stat().st_mtime_ns
    res = run_cli(["voxelize", d, "-o", out, "-q"])
    assert res.exit_code == 1  # refuses to overwrite
    assert (out / "ball1.voxels.npz").stat().st_mtime_ns == before
    res = run_cli(["voxelize", d, "-o", out, "--skip-existing", "--json"])
    assert res.exit_code == 0 and json.loads(res.stdout)["counts"]["skipped"] == 2
    res = run_cli(["voxelize", d, "-o", out, "--force", "-q"])
    assert res.exit_code == 0 and (out / "ball1.voxels.npz").stat().st_mtime_ns > before


def test_jobs_in_parallel_same_result(tmp_path):
    d = _folder(tmp_path, n=3, broken=True)
    r1 = run_cli(["voxelize", d, "-o", tmp_path / "o1", "-q"])
    r2 = run_cli(["voxelize", d, "-o", tmp_path / "o2", "-q", "--jobs", "2"])
    assert r1.exit_code == r2.exit_code == 1
    for name in ("ball1.voxels.npz", "sub/ball0.voxels.npz"):
        a, b = np.load(tmp_path / "o1" / name), np.load(tmp_path / "o2" / name)
        assert np.array_equal(a["level2_vertices"], b["level2_vertices"])


def test_usage_errors_exit_2(tmp_path):
    assert run_cli(["voxelize", tmp_path / "missing.obj"]).exit_code == 2
    assert run_cli(["voxelize"]).exit_code == 2
    assert run_cli(["contact", tmp_path]).exit_code == 2


def test_temporaries_of_killed_writers_are_never_inputs_and_are_cleaned_on_the_next_write(tmp_path):
    import subprocess
    import sys

    from graspkit.geometry.meshio import is_temporary, remove_stale_temporaries, write_bytes_atomic

    d = _folder(tmp_path)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout.strip()
    stale = d / f".ball1.voxels.{dead}.tmp.obj"  # what a SIGKILL mid-write leaves
    stale.write_text("v 0 0 0\n")
    live = d / f".ball2.voxels.{os.getppid()}.tmp.obj"  # a writer still running (this test's parent process)
    live.write_text("v 0 0 0\n")
    assert is_temporary(stale) and is_temporary(live) and not is_temporary(d / "ball1.obj")
    items = collect_inputs([d], [".obj"])
    assert not [i for i in items if i.path.name.startswith(".")]
    assert remove_stale_temporaries(d / "ball2.voxels.obj") == 0 and live.exists()  # alive: kept
    write_bytes_atomic(d / "ball1.voxels.obj", b"v 1 1 1\n")
    assert not stale.exists() and (d / "ball1.voxels.obj").read_bytes() == b"v 1 1 1\n"


def test_a_shared_folder_keeps_other_machines_temporaries_and_honours_their_locks(tmp_path):
    """Pids of another machine mean nothing here: its temporaries are kept and its locks honoured (a shared folder
    written by a Ray cluster); a lock left by a dead attempt of the same Ray run is taken over, on any machine."""
    import subprocess
    import sys

    from graspkit.geometry.meshio import host_tag, is_temporary, remove_stale_temporaries
    from graspkit.run.inputs import acquire_output_lock, lock_path, release_output_lock

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout.strip()
    other = "0123abcd" if host_tag() != "0123abcd" else "fedc3210"
    remote = tmp_path / f".toy.voxels.{dead}-{other}.tmp.npz"  # written right now by a node whose pid is dead here
    local = tmp_path / f".toy.voxels.{dead}-{host_tag()}.tmp.npz"
    remote.write_bytes(b"x")
    local.write_bytes(b"x")
    assert is_temporary(remote) and is_temporary(local) and not is_temporary(tmp_path / ".toy.voxels.12-xyz.tmp.npz")
    assert remove_stale_temporaries(tmp_path / "toy.voxels.npz") == 1
    assert remote.exists() and not local.exists()

    outs = [tmp_path / "toy.voxels.npz"]
    lock = lock_path(outs)
    lock.write_text(f"{dead} {other} run-a")
    owner = acquire_output_lock(outs, run="run-b")
    assert owner is not None and "another machine" in owner and str(lock) in owner and lock.read_text().startswith(dead)
    assert acquire_output_lock(outs, run="run-a") is None  # the same run: an earlier attempt of this task died
    assert lock.read_text().split() == [str(os.getpid()), host_tag(), "run-a"]
    release_output_lock(outs)
    lock.write_text(f"{dead} {host_tag()}")  # this machine, dead: taken over without a run id
    assert acquire_output_lock(outs) is None
    release_output_lock(outs)
    lock.write_text(dead)  # an older graspkit's lock (the pid alone, this machine), dead: taken over
    assert acquire_output_lock(outs) is None
    release_output_lock(outs)
    lock.write_text(str(os.getppid()))  # an older graspkit's lock, alive: honoured as this machine's
    assert acquire_output_lock(outs) == f"pid {os.getppid()}"
    release_output_lock(outs)
    lock.write_text(f"{os.getppid()} {host_tag()}")  # this machine, alive
    assert acquire_output_lock(outs) == f"pid {os.getppid()}"


def _toy_copies(tmp_path, n: int):
    """A folder of ``n`` copies of the sample toy (input of the subprocess batch tests)."""
    import shutil

    from conftest import SAMPLES

    d = tmp_path / "in"
    d.mkdir()
    for i in range(n):
        shutil.copy(SAMPLES / "toy.obj", d / f"toy{i:02d}.obj")
    return d


def test_sigterm_ends_a_batch_with_a_summary_and_the_rerun_resumes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    d = _toy_copies(tmp_path, 40)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "graspkit", "voxelize", str(d), "-o", str(out), "-q"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.time()
    while not list(out.glob("*.voxels.npz")) and time.time() - t0 < 120:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=120)
    assert p.returncode == 143
    summary = json.loads((out / "summary.json").read_text())
    done = sorted(x.name for x in out.glob("*.voxels.npz"))
    assert summary["interrupted"] and 1 <= summary["counts"]["ok"] == len(done) < 40
    r = subprocess.run([*cmd, "--skip-existing"], capture_output=True, timeout=300)
    assert r.returncode == 0 and len(list(out.glob("*.voxels.npz"))) == 40
    assert json.loads((out / "summary.json").read_text())["counts"] == {"ok": 40 - len(done), "failed": 0, "skipped": len(done)}


def test_two_runs_into_one_folder_never_write_the_same_item_and_the_summary_says_all_ok(tmp_path):
    import subprocess
    import sys

    d = _toy_copies(tmp_path, 10)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "graspkit", "voxelize", str(d), "-o", str(out), "--json"]
    runs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    res = [json.loads(r.communicate(timeout=300)[0]) for r in runs]
    written = [sum(1 for it in s["items"] if it["status"] == "ok" and it["message"] != "written by a concurrent run") for s in res]
    assert sum(written) == 10  # each item written by exactly one of the two runs
    for s in res:
        assert all(it["status"] in ("ok", "skipped", "failed") for it in s["items"])
        assert not [it for it in s["items"] if it["status"] == "failed" and "exists" not in it["message"]]
    final = json.loads((out / "summary.json").read_text())
    assert final["counts"]["ok"] == 10 and not list(out.glob(".*"))


def test_folder_scans_report_links_to_nothing_and_fifos_instead_of_dropping_them(tmp_path):
    from conftest import SAMPLES

    d = tmp_path / "in"
    (d / "sub").mkdir(parents=True)
    import shutil

    shutil.copy(SAMPLES / "toy.obj", d / "toy.obj")
    (d / "gone.obj").symlink_to(d / "missing.obj")
    (d / "loop.obj").symlink_to(d / "loop.obj")
    (d / "sub" / "up").symlink_to(d, target_is_directory=True)  # a folder link loop: not followed
    os.mkfifo(d / "pipe.obj")
    items = collect_inputs([d], [".obj"])
    by = {i.rel.as_posix(): i.error for i in items}
    assert set(by) == {"toy.obj", "gone.obj", "loop.obj", "pipe.obj"} and by["toy.obj"] == ""
    assert "dangling" in by["gone.obj"] and "dangling" in by["loop.obj"] and "FIFO" in by["pipe.obj"]
    res = run_cli(["voxelize", d, "-o", tmp_path / "out", "--json"])
    summary = json.loads(res.stdout[res.stdout.index("{"):])
    assert res.exit_code == 1 and summary["counts"] == {"ok": 1, "failed": 3, "skipped": 0}


@pytest.mark.parametrize("delay", [0.3, 1.0, 2.0])
def test_ctrl_c_at_any_moment_stops_the_batch_with_exit_130(tmp_path, delay):
    import signal
    import subprocess
    import sys
    import time

    from conftest import SAMPLES

    d = _toy_copies(tmp_path, 30)
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "graspkit", "contact", str(d), str(SAMPLES / "hand.ply"), "-o", str(out), "-q"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, err[-2000:]
    if (out / "summary.json").exists():  # stopped inside the batch: what is on disk is what the summary says
        summary = json.loads((out / "summary.json").read_text())
        assert summary["interrupted"] and summary["counts"]["ok"] == len(list(out.glob("*.contact.npz"))) < 30


def test_an_item_interrupted_between_its_outputs_leaves_none_of_them(tmp_path):
    """Ctrl-C after an item wrote its first output and before its second (the race the subprocess test above hits
    only sometimes): the part is removed, so the folder holds what the summary says; an item finished earlier stays."""
    from graspkit.cli import STOP
    from graspkit.cli._batch import run_batch
    from graspkit.run.inputs import BatchInput

    d = tmp_path / "in"
    d.mkdir()
    for name in ("a", "b"):
        (d / f"{name}.obj").write_text("v 0 0 0\n")
    out = tmp_path / "out"

    def worker(item: BatchInput, outputs, opts):
        outputs[0].write_text("first")
        if item.path.stem == "b":
            STOP["sig"] = 2  # what the SIGINT handler records before it raises
            raise KeyboardInterrupt
        outputs[1].write_text("second")

    outs = lambda it: [out / f"{it.path.stem}.one", out / f"{it.path.stem}.two"]  # noqa: E731
    try:
        code = run_batch("fake", [str(d)], (".obj",), outs, worker, {}, out_dir=out, quiet=True)
    finally:
        STOP["sig"] = None
    summary = json.loads((out / "summary.json").read_text())
    assert code == 130 and summary["interrupted"] and summary["counts"]["ok"] == 1
    assert sorted(p.name for p in out.iterdir()) == ["a.one", "a.two", "summary.json"]
