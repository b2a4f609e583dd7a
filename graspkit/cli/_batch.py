"""The batch runner every subcommand uses: progress with ETA, per-file failures, summary table and summary.json.

Exit codes: 0 every input ok (or skipped), 1 some failed, 2 usage error (raised by Typer or ``usage_error``),
130 interrupted.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from graspkit.cli._console import err_console, usage_error
from graspkit.cli._executors import execute
from graspkit.cli._summary import keep_finished, print_summary, write_summary
from graspkit.errors import BUG_REPORT, GraspkitError
from graspkit.run.inputs import BatchInput, ItemResult, collect_inputs, output_state

log = logging.getLogger("graspkit")

#: worker(input, outputs, options) -> metrics dict; writes every path in outputs (atomically, with sidecars).
Worker = Callable[[BatchInput, list[Path], dict], dict]


def worker_spec(spec: str) -> tuple[int, int]:
    """``--worker I/N`` as (I, N), or a usage error."""
    try:
        i, n = (int(x) for x in spec.split("/"))
    except ValueError:
        raise usage_error(f"--worker {spec!r}: write I/N, e.g. 0/2") from None
    if not (n >= 1 and 0 <= i < n):
        raise usage_error(f"--worker {spec!r}: need 0 <= I < N")
    return i, n


def open_dataset_folder(out_dir: Path, config, n_shards: int, shard_path: Callable[[Path, int], Path], worker: tuple[int, int] = (0, 1),
                        max_shards: int | None = None, growable: str | None = None) -> list[int]:
    """A resumable dataset folder: record ``config`` (a dataclass) in ``dataset_config.json`` on first use, refuse a
    folder made with another one (usage error), and return the shards still to build (``s % N == I`` for worker
    (I, N)), at most ``max_shards``. A field the recorded config lacks (added to the dataclass since) reads as its
    default.

    ``growable``: the name of a count field that may grow (the new config is then recorded) when nothing else
    differs, for configs where every finished shard keeps its objects when it grows: ``n_objects`` of
    ``graspkit.grasp.synth.dataset`` when the recorded count fills whole shards (its recipes' first n entries do not depend
    on how many are drawn), ``extra_objects`` of ``graspkit.deform.dataset``."""
    from dataclasses import MISSING, fields

    from graspkit.geometry.meshio import write_bytes_atomic

    out_dir.mkdir(parents=True, exist_ok=True)
    cfg_file = out_dir / "dataset_config.json"
    want = json.loads(json.dumps(asdict(config)))
    if cfg_file.exists():
        have = json.loads(cfg_file.read_text())
        defaults = {f.name: f.default for f in fields(config) if f.default is not MISSING}
        have = {**json.loads(json.dumps({k: v for k, v in defaults.items() if k not in have})), **have}
        same_but = {k: v for k, v in have.items() if k != growable} == {k: v for k, v in want.items() if k != growable}
        grows = (growable is not None and same_but and want.get(growable, 0) > have.get(growable, 0)
                 and (growable != "n_objects" or have.get("n_objects", 0) % have.get("shard_size", 1) == 0))
        if grows:
            write_bytes_atomic(cfg_file, (json.dumps(want, indent=2) + "\n").encode())
        elif have != want:
            raise usage_error(f"{out_dir}: holds a dataset with another configuration ({cfg_file}); use a new folder")
    else:
        write_bytes_atomic(cfg_file, (json.dumps(want, indent=2) + "\n").encode())
    wi, wn = worker
    todo = [s for s in range(n_shards) if s % wn == wi and not shard_path(out_dir, s).exists()]
    return todo if max_shards is None else todo[:max_shards]


def split_objects_and_hand(inputs: list[str]) -> tuple[list[str], str]:
    """``OBJECT... HAND`` arguments: the objects and the hand mesh (last), or a usage error."""
    if len(inputs) < 2:
        raise usage_error("give one or more OBJECTs and then the HAND mesh")
    *objects, hand = inputs
    if not Path(hand).is_file():
        raise usage_error(f"{hand}: the HAND mesh (last argument) is not a file")
    return objects, hand


def existing_outputs(item: BatchInput, outputs: list[Path], options: dict) -> ItemResult | None:
    """What an item's outputs on disk mean before it runs: None (run it), or its result: skipped (``--skip-existing``
    and all there; or written by a concurrent run since this run started at ``options["_t_wall"]``, whatever
    ``--force`` says: a run never overwrites another's fresh work), or failed (there from before, without ``--force``;
    or an output that is the input itself)."""
    src = item.path.resolve()
    for o in outputs:
        if o.resolve() == src:
            return ItemResult(str(item.path), "failed", message=f"{o}: the output would overwrite its input; give another -o folder")
    t_wall = options.get("_t_wall")
    if t_wall is not None:
        for o in outputs:
            try:
                fresh = o.stat().st_mtime >= t_wall
            except OSError:
                continue
            if fresh:
                return ItemResult(str(item.path), "skipped", outputs=[str(x) for x in outputs if x.exists()],
                                  message=f"{o}: written by a concurrent run since this one started")
    state = output_state(outputs, options.get("_force", False), options.get("_skip_existing", False))
    if state == "skip":
        return ItemResult(str(item.path), "skipped", outputs=[str(o) for o in outputs], message="outputs exist")
    if state == "exists":
        existing = next(o for o in outputs if o.exists())
        return ItemResult(str(item.path), "failed", message=f"{existing}: exists; pass --force to overwrite or --skip-existing to resume")
    return None


def run_one(worker: Worker, item: BatchInput, outputs: list[Path], options: dict) -> ItemResult:
    """One item under its output lock (``graspkit.run.inputs.acquire_output_lock``); the outputs are checked again once
    locked, as a concurrent run may have written them since this run started."""
    from graspkit.run.inputs import acquire_output_lock, release_output_lock

    if item.error:  # found by a folder scan but not readable: reported, never dropped
        return ItemResult(str(item.path), "failed", message=item.error)
    if not outputs:
        return _run_unlocked(worker, item, outputs, options)
    owner = acquire_output_lock(outputs, options.get("_run", ""))
    if owner is not None:
        return ItemResult(str(item.path), "skipped", message=f"{outputs[0]}: being written by another graspkit run ({owner})")
    try:
        done = existing_outputs(item, outputs, options)
        return done if done is not None else _run_unlocked(worker, item, outputs, options)
    finally:
        release_output_lock(outputs)


def _run_unlocked(worker: Worker, item: BatchInput, outputs: list[Path], options: dict) -> ItemResult:
    t0 = time.perf_counter()
    try:
        metrics = worker(item, outputs, options) or {}
    except GraspkitError as exc:
        return ItemResult(str(item.path), "failed", message=str(exc), seconds=time.perf_counter() - t0)
    except MemoryError:
        return ItemResult(str(item.path), "failed", message=f"{item.path}: out of memory", seconds=time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - one bad asset must never stop a batch; the failure is reported, not hidden
        log.debug("internal error on %s", item.path, exc_info=True)
        return ItemResult(
            str(item.path), "failed", message=f"{item.path}: internal error {type(exc).__name__}: {exc} ({BUG_REPORT})",
            seconds=time.perf_counter() - t0,
        )
    return ItemResult(str(item.path), "ok", outputs=[str(o) for o in outputs], seconds=time.perf_counter() - t0, metrics=metrics)


def run_batch(
    name: str,
    specs: Sequence[str],
    suffixes: Sequence[str],
    outputs_for: Callable[[BatchInput], list[Path]],
    worker: Worker,
    options: dict,
    out_dir: Path,
    force: bool = False,
    skip_existing: bool = False,
    jobs: int = 1,
    quiet: bool = False,
    as_json: bool = False,
    executor: str = "local",
    address: str | None = None,
    threads: int = 0,
) -> int:
    """Run ``worker`` over every input found in ``specs``; print progress and a summary; return the exit code.
    ``executor``: "local" (this process, or ``jobs`` worker processes) or "ray" (``graspkit.run.cluster``).
    ``threads``: threads per process (0: the cores split between the workers, ``graspkit.run.threads``); given, this
    process uses that many too."""
    from graspkit.run.inputs import own_outputs

    try:
        items = collect_inputs(specs, suffixes, own_outputs(name, suffixes, outputs_for))
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    if jobs < 1:
        raise usage_error(f"--jobs must be at least 1, got {jobs}")
    from graspkit.cache import folder_problem

    problem = folder_problem(out_dir)
    if problem:
        raise usage_error(f"-o {out_dir}: the output folder {problem}; give a writable folder for the outputs")
    if address and executor != "ray":
        raise usage_error("--address is the Ray cluster's head: give it with --executor ray")
    if threads < 0:
        raise usage_error(f"--threads must be 0 (the cores split between the workers) or more, got {threads}")
    if threads:
        from graspkit.run.threads import use_threads

        use_threads(threads)
    t_wall = time.time()
    options = {**options, "command": [Path(sys.argv[0]).name, *sys.argv[1:]], "_force": force, "_skip_existing": skip_existing,
               "_t_wall": t_wall}
    if executor == "ray":  # the run's id in its output locks: a retried task takes over its dead attempt's lock
        import uuid

        options["_run"] = uuid.uuid4().hex
    results: list[ItemResult] = []
    todo: list[tuple[BatchInput, list[Path]]] = []
    claimed: dict[Path, BatchInput] = {}  # output -> the input that writes it (mug.json and mug.npz both name mug.eval.json)
    for item in items:
        outs = outputs_for(item)
        clash = next((o for o in outs if o.absolute() in claimed), None)
        done = existing_outputs(item, outs, options) if not item.error else None
        if clash is not None and not item.error:
            results.append(ItemResult(str(item.path), "failed", message=f"{clash}: is also the output of {claimed[clash.absolute()].path}; "
                                      "rename one of the two inputs or run them into separate folders"))
        elif done is not None:
            results.append(done)
        else:
            todo.append((item, outs))
        claimed.update({o.absolute(): item for o in outs})

    t_start = time.perf_counter()
    interrupted = False
    # SIGTERM (a scheduler's stop, `kill`) ends the batch like Ctrl-C: finished outputs kept, a summary written
    import signal
    import threading

    from graspkit.cli._signals import STOP, on_stop_signal, stop_code

    terminated = STOP
    if not STOP["entry"]:  # called in-process (tests, a notebook), not through the console script
        STOP.update(sig=None, count=0)
    main = threading.current_thread() is threading.main_thread()
    old_term = signal.signal(signal.SIGTERM, on_stop_signal) if main else None
    old_int = signal.signal(signal.SIGINT, on_stop_signal) if main else None
    progress = Progress(
        TextColumn(f"[bold]{name}[/]"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("eta"),
        TimeRemainingColumn(), TextColumn("{task.description}"), console=err_console, disable=quiet or as_json, transient=False,
    )
    with progress:
        task = progress.add_task("", total=len(todo))

        def record(res: ItemResult) -> None:
            results.append(res)
            if res.status == "failed":
                progress.console.print(f"[red]failed[/] {res.message}")
            progress.advance(task)

        try:
            execute(todo, run_one, worker, options, executor, jobs, address, record, lambda item: progress.update(task, description=item.rel.as_posix()),
                    lambda: terminated["sig"] is not None, threads)
        except KeyboardInterrupt:
            interrupted = True
    if main:  # from here on a stop signal cannot break the clean-up and the summary
        from graspkit.cli._signals import on_late_signal

        signal.signal(signal.SIGTERM, on_late_signal)
        signal.signal(signal.SIGINT, on_late_signal)
    interrupted = interrupted or terminated["sig"] is not None
    if interrupted:
        keep_finished(todo, results, t_wall)
    summary = {
        "command": name,
        "out_dir": str(out_dir),
        "wall_time_s": round(time.perf_counter() - t_start, 3),
        "counts": {s: sum(r.status == s for r in results) for s in ("ok", "failed", "skipped")},
        "interrupted": interrupted,
        "items": [asdict(r) for r in sorted(results, key=lambda r: r.input)],
    }
    write_summary(out_dir, summary, {r.input for r in results if r.status != "skipped"})
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    elif not quiet:
        print_summary(name, results, summary)
    if old_term is not None:  # the batch's handlers stay until its clean-up and summary are done
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
    if interrupted:
        err_console.print("[yellow]interrupted[/]: finished outputs are kept; rerun with --skip-existing to resume")
        STOP["reported"] = True
        return stop_code()
    return 1 if summary["counts"]["failed"] else 0
