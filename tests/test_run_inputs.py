from __future__ import annotations

import json
import os
import sys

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


def _two_runs_into_one_folder(cmd: list[str], out, n: int) -> None:
    """Two runs of ``cmd`` at once into ``out`` over ``n`` inputs: each item written by exactly one (ok in its summary,
    skipped in the other's as written by a concurrent run or being written), none failed, both exit 0, the folder's
    summary names every item ok once, no lock or temporary left."""
    import subprocess

    runs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [r.communicate(timeout=300) for r in runs]
    assert [r.returncode for r in runs] == [0, 0], [e[-1500:] for _, e in outs]
    res = [json.loads(o) for o, _ in outs]
    ok = [{it["input"] for it in s["items"] if it["status"] == "ok"} for s in res]
    assert not ok[0] & ok[1] and len(ok[0] | ok[1]) == n  # each item written by exactly one of the two runs
    for s in res:
        assert s["counts"]["failed"] == 0
        assert all("concurrent run" in it["message"] or "another graspkit run" in it["message"] for it in s["items"] if it["status"] == "skipped")
    final = json.loads((out / "summary.json").read_text())
    oks = [it["input"] for it in final["items"] + final["earlier_items"] if it["status"] == "ok"]
    assert len(oks) == len(set(oks)) == n
    assert not list(out.glob(".*"))


def test_two_runs_into_one_folder_never_write_the_same_item_and_both_summaries_are_true(tmp_path):
    import sys

    d = _toy_copies(tmp_path, 10)
    out = tmp_path / "out"
    _two_runs_into_one_folder([sys.executable, "-m", "graspkit", "voxelize", str(d), "-o", str(out), "--json"], out, 10)


def test_two_parallel_smooth_runs_over_300_files_five_times(tmp_path):
    """The issue's protocol: two ``smooth -j 2`` runs over 300 small files into one folder, five times."""
    import shutil
    import sys

    import trimesh

    d = tmp_path / "in"
    d.mkdir()
    for i in range(300):
        trimesh.creation.icosphere(subdivisions=1, radius=0.03 + 1e-4 * i).export(d / f"s{i:03d}.obj")
    for k in range(5):
        out = tmp_path / f"out{k}"
        _two_runs_into_one_folder([sys.executable, "-m", "graspkit", "smooth", str(d), "-o", str(out), "-j", "2", "--json", "-q"], out, 300)
        shutil.rmtree(out)


def test_an_output_written_after_the_run_started_is_never_overwritten_even_with_force(tmp_path):
    """An item whose output appears once the run has begun was written by a concurrent run: skipped, not
    overwritten (--force is for outputs from before the run), and the run exits 0."""
    import time

    from graspkit.cli._batch import run_batch

    d = tmp_path / "in"
    d.mkdir()
    for name in ("a", "b"):
        (d / f"{name}.obj").write_text("v 0 0 0\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.one").write_text("old")  # there from before: --force overwrites it
    past = time.time() - 60
    import os

    os.utime(out / "a.one", (past, past))

    def worker(item, outputs, opts):
        if item.path.stem == "a":
            (out / "b.one").write_text("theirs")  # a concurrent run writes b while this run works on a
        outputs[0].write_text("mine")

    code = run_batch("fake", [str(d)], (".obj",), lambda it: [out / f"{it.path.stem}.one"], worker, {}, out_dir=out, quiet=True, force=True)
    summary = json.loads((out / "summary.json").read_text())
    status = {it["input"].split("/")[-1]: (it["status"], it["message"]) for it in summary["items"]}
    assert code == 0 and status["a.obj"][0] == "ok" and status["b.obj"][0] == "skipped" and "concurrent" in status["b.obj"][1]
    assert (out / "a.one").read_text() == "mine" and (out / "b.one").read_text() == "theirs"


def test_a_rerun_into_its_input_folder_never_takes_its_own_outputs_for_inputs(tmp_path):
    from conftest import SAMPLES, run_cli

    d = tmp_path / "assets"
    d.mkdir()
    import shutil

    shutil.copy(SAMPLES / "toy.obj", d / "toy.obj")
    for extra in ([], ["--force"], ["--skip-existing"]):
        res = run_cli(["smooth", d, "-o", d, "--json", *extra])
        summary = json.loads(res.stdout[res.stdout.index("{"):])
        assert res.exit_code == 0 and [it["input"].split("/")[-1] for it in summary["items"]] == ["toy.obj"], (extra, summary["items"])
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "toy.obj", "toy.smooth.obj", "toy.smooth.obj.prov.json"]
    named = run_cli(["smooth", d / "toy.smooth.obj", "-o", tmp_path / "again", "--json"])  # named one by one: an input
    assert named.exit_code == 0 and (tmp_path / "again" / "toy.smooth.smooth.obj").is_file()


def test_an_output_that_is_its_input_fails_that_item(tmp_path):
    from graspkit.cli._batch import run_batch

    d = tmp_path / "in"
    d.mkdir()
    (d / "a.obj").write_text("v 0 0 0\n")
    code = run_batch("fake", [str(d / "a.obj")], (".obj",), lambda it: [d / "a.obj"], lambda *a: {}, {}, out_dir=d, quiet=True, force=True)
    item = json.loads((d / "summary.json").read_text())["items"][0]
    assert code == 1 and item["status"] == "failed" and "overwrite its input" in item["message"]
    assert (d / "a.obj").read_text() == "v 0 0 0\n"


def test_own_outputs_knows_a_commands_output_names_and_its_sidecars(tmp_path):
    from graspkit.run.inputs import own_outputs

    own = own_outputs("smooth", (".obj", ".ply"), lambda it: [it.output(tmp_path, ".smooth" + it.path.suffix)])
    assert own(tmp_path / "a.smooth.obj") and own(tmp_path / "A.SMOOTH.PLY") and not own(tmp_path / "a.obj")
    assert not own(tmp_path / ".smooth.obj")  # a name that is only the suffix is nobody's output
    plain = own_outputs("export", (".obj",), lambda it: [it.output(tmp_path, ".glb")])
    (tmp_path / "b.glb").write_bytes(b"")
    assert not plain(tmp_path / "b.glb")  # a plain .glb is an asset unless its sidecar says export made it
    (tmp_path / "b.glb.prov.json").write_text(json.dumps({"command": ["graspkit", "export", "b.obj"]}))
    assert plain(tmp_path / "b.glb") and not own_outputs("render", (".obj",), lambda it: [])(tmp_path / "b.glb")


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


def _stop_at_random_moments(tmp_path, cmd: list[str], outputs: str, runs: int, longest_s: float, seed: int) -> None:
    """``runs`` runs of ``cmd`` (a ``--jobs 2`` batch writing ``-o OUT``), each stopped at a random moment by SIGTERM to
    the process (as ``timeout`` sends it) or by two SIGINTs 0.1-0.5 s apart to its process group (two Ctrl-Cs): exit
    143 / 130 (or 0/1 when it ended first), no traceback, no process of the run left, no lock or temporary left, and
    the summary (when the batch got to start) equal to the disk."""
    import os
    import random
    import signal
    import subprocess
    import time

    rng = random.Random(seed)
    for k in range(runs):
        out = tmp_path / f"out{k}"
        mode = rng.choice(["term", "int2"])
        p = subprocess.Popen([*cmd, "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        time.sleep(rng.uniform(0.2, longest_s))
        try:
            if mode == "term":
                p.send_signal(signal.SIGTERM)
            else:
                os.killpg(p.pid, signal.SIGINT)
                time.sleep(rng.uniform(0.1, 0.5))
                os.killpg(p.pid, signal.SIGINT)
        except ProcessLookupError:  # it had ended
            pass
        try:
            _, err = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            raise AssertionError(f"run {k} ({mode}) hung") from None
        time.sleep(0.3)
        left = subprocess.run(["pgrep", "-s", str(p.pid)], capture_output=True, text=True).stdout.split()
        for pid in left:
            os.kill(int(pid), signal.SIGKILL)
        assert not left, (k, mode, "processes left", left)
        assert p.returncode in ((143 if mode == "term" else 130), 0, 1), (k, mode, p.returncode, err[-1500:])
        assert "Traceback" not in err, (k, mode, err[-3000:])
        if out.exists():
            assert not [q.name for q in out.iterdir() if q.name.startswith(".")], (k, mode, sorted(q.name for q in out.iterdir()))
        if (out / "summary.json").exists():
            summary = json.loads((out / "summary.json").read_text())
            ok = {os.path.basename(it["input"]).rsplit(".", 1)[0] for it in summary["items"] if it["status"] == "ok"}
            disk = {q.name[: -len(outputs)] for q in out.glob("*" + outputs)}
            assert ok == disk, (k, mode, sorted(ok ^ disk))


@pytest.mark.skipif(sys.platform != "linux", reason="process groups and pgrep -s: Linux")
def test_sigterm_and_double_ctrl_c_at_random_moments_leave_no_process_and_a_true_summary(tmp_path):
    d = _toy_copies(tmp_path, 40)
    _stop_at_random_moments(tmp_path, [sys.executable, "-m", "graspkit", "voxelize", str(d), "-j", "2", "-q"], ".voxels.npz", 20, 3.0, seed=0)


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="process groups and pgrep -s: Linux")
def test_stopping_parallel_sample_runs_at_random_moments(tmp_path):
    import shutil

    from conftest import SAMPLES

    d = tmp_path / "in"
    d.mkdir()
    for i in range(12):
        shutil.copy(SAMPLES / "mug.obj", d / f"m{i:02d}.obj")
    _stop_at_random_moments(tmp_path, [sys.executable, "-m", "graspkit", "sample", str(d), "-n", "20", "-j", "2", "-q"], ".grasps.json", 20, 7.0,
                            seed=1)
