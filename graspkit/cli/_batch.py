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
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from graspkit.errors import BUG_REPORT, GraspkitError
from graspkit.run.inputs import BatchInput, ItemResult, collect_inputs, output_state

log = logging.getLogger("graspkit")
# one-line messages stay one line in a log file or a pipe (rich wraps at 80 columns when stderr is not a terminal)
err_console = Console(stderr=True, soft_wrap=not sys.stderr.isatty())

#: worker(input, outputs, options) -> metrics dict; writes every path in outputs (atomically, with sidecars).
Worker = Callable[[BatchInput, list[Path], dict], dict]


def ray_map(fn: Callable, args: list[tuple], address: str | None, jobs: int):
    """``fn(*a)`` for each argument tuple as a Ray task (``graspkit.run.cluster``), the results as they complete; the
    executor is started (a usage error when Ray is missing or unreachable) and stopped around the iteration."""
    from graspkit.run.cluster import RayExecutor

    try:
        ex = RayExecutor(address, jobs)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    try:
        yield from ex.map_unordered(fn, args)
    finally:
        ex.shutdown()


def ray_shards(build: Callable, args: list[tuple], address: str | None, jobs: int, on_done: Callable[[], None]) -> None:
    """``build(*a)`` for each shard's argument tuple as a Ray task, ``on_done()`` after each (the dataset commands'
    ``--executor ray``: one task per shard; shards are written atomically, so a retried task leaves no partial one)."""
    for _ in ray_map(build, args, address, jobs):
        on_done()


def usage_error(message: str) -> typer.Exit:
    """Print a one-line usage error and return the Exit(2) to raise."""
    err_console.print(f"[bold red]error:[/] {message}")
    return typer.Exit(code=2)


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


def setup_logging(quiet: bool, verbose: bool = False) -> None:
    from rich.logging import RichHandler

    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
    root = logging.getLogger("graspkit")
    root.handlers[:] = [RichHandler(console=err_console, show_time=False, show_path=False)]
    root.setLevel(level)
    root.propagate = False
    # trimesh logs what it skips (a texture image it cannot find: "unable to load image!" with a traceback) while the
    # geometry, all graspkit reads, loads fine; shown with --verbose only
    tm = logging.getLogger("trimesh")
    tm.handlers[:] = [RichHandler(console=err_console, show_time=False, show_path=False)] if verbose else [logging.NullHandler()]
    tm.setLevel(logging.DEBUG if verbose else logging.CRITICAL)
    tm.propagate = False


def _run_one(worker: Worker, item: BatchInput, outputs: list[Path], options: dict) -> ItemResult:
    """One item under its output lock (``graspkit.run.inputs.acquire_output_lock``); the outputs are checked again once
    locked, as a concurrent run may have written them since this run started."""
    from graspkit.run.inputs import acquire_output_lock, output_state, release_output_lock

    if item.error:  # found by a folder scan but not readable: reported, never dropped
        return ItemResult(str(item.path), "failed", message=item.error)
    if not outputs:
        return _run_unlocked(worker, item, outputs, options)
    owner = acquire_output_lock(outputs, options.get("_run", ""))
    if owner is not None:
        return ItemResult(str(item.path), "skipped", message=f"{outputs[0]}: being written by another graspkit run ({owner})")
    try:
        state = output_state(outputs, options.get("_force", False), options.get("_skip_existing", False))
        if state == "skip":
            return ItemResult(str(item.path), "skipped", outputs=[str(o) for o in outputs], message="outputs exist")
        if state == "exists":
            existing = next(o for o in outputs if o.exists())
            return ItemResult(str(item.path), "failed", message=f"{existing}: exists; pass --force to overwrite or --skip-existing to resume")
        return _run_unlocked(worker, item, outputs, options)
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
) -> int:
    """Run ``worker`` over every input found in ``specs``; print progress and a summary; return the exit code.
    ``executor``: "local" (this process, or ``jobs`` worker processes) or "ray" (``graspkit.run.cluster``)."""
    try:
        items = collect_inputs(specs, suffixes)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    if jobs < 1:
        raise usage_error(f"--jobs must be at least 1, got {jobs}")
    if address and executor != "ray":
        raise usage_error("--address is the Ray cluster's head: give it with --executor ray")
    options = {**options, "command": [Path(sys.argv[0]).name, *sys.argv[1:]], "_force": force, "_skip_existing": skip_existing}
    if executor == "ray":  # the run's id in its output locks: a retried task takes over its dead attempt's lock
        import uuid

        options["_run"] = uuid.uuid4().hex
    t_wall = time.time()
    results: list[ItemResult] = []
    todo: list[tuple[BatchInput, list[Path]]] = []
    for item in items:
        outs = outputs_for(item)
        state = output_state(outs, force, skip_existing)
        if state == "skip":
            results.append(ItemResult(str(item.path), "skipped", outputs=[str(o) for o in outs], message="outputs exist"))
        elif state == "exists":
            existing = next(o for o in outs if o.exists())
            results.append(ItemResult(str(item.path), "failed", message=f"{existing}: exists; pass --force to overwrite or --skip-existing to resume"))
        else:
            todo.append((item, outs))

    t_start = time.perf_counter()
    interrupted = False
    # SIGTERM (a scheduler's stop, `kill`) ends the batch like Ctrl-C: finished outputs kept, a summary written
    import signal
    import threading

    from graspkit.cli._signals import STOP, on_stop_signal

    terminated = STOP
    if not STOP["entry"]:  # called in-process (tests, a notebook), not through the console script
        STOP["sig"] = None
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
            if executor == "ray" and todo:
                # absolute paths for the cluster's workers (another cwd, another node); the results name the inputs
                # and outputs as this run was given them, as the local executor's do
                from dataclasses import replace

                given = {str(item.path.absolute()): (str(item.path), [str(o) for o in outs]) for item, outs in todo}
                tasks = [(worker, replace(item, path=item.path.absolute()), [o.absolute() for o in outs], options) for item, outs in todo]
                for res in ray_map(_run_one, tasks, address, jobs):
                    name, outs = given.get(res.input, (res.input, None))
                    res.input = name
                    if outs is not None and res.outputs:
                        res.outputs = outs
                    record(res)
                    if terminated["sig"] is not None:
                        raise KeyboardInterrupt
            elif jobs == 1 or len(todo) <= 1:
                for item, outs in todo:
                    if terminated["sig"] is not None:
                        raise KeyboardInterrupt
                    progress.update(task, description=item.rel.as_posix())
                    res = _run_one(worker, item, outs, options)
                    if terminated["sig"] is not None:  # interrupted inside the item: its answer is not trusted
                        raise KeyboardInterrupt
                    record(res)
            else:
                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    futures = [pool.submit(_run_one, worker, item, outs, options) for item, outs in todo]
                    try:
                        for fut in as_completed(futures):
                            record(fut.result())
                    except KeyboardInterrupt:
                        pool.shutdown(wait=True, cancel_futures=True)  # items not started are dropped, running ones end
                        raise
        except KeyboardInterrupt:
            interrupted = True
    if old_term is not None:
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
    interrupted = interrupted or terminated["sig"] is not None
    if interrupted:
        # items whose every output was written before the interrupt (parallel workers finish theirs) count as done;
        # an item is all its outputs or none: the part of one that this run wrote before the interrupt is removed (a
        # grasp file without its meshes, a contact map without its PLY), so the folder holds what the summary says
        from graspkit.io.provenance import sidecar_path

        finished = {r.input for r in results}
        for item, outs in todo:
            if str(item.path) in finished or not outs:
                continue
            if all(o.exists() for o in outs):
                results.append(ItemResult(str(item.path), "ok", outputs=[str(o) for o in outs], message="finished before the interrupt"))
                continue
            for o in [*outs, sidecar_path(outs[0])]:
                try:
                    if o.stat().st_mtime >= t_wall:
                        o.unlink()
                except FileNotFoundError:
                    pass

    # another run into the same folder may have finished items this one found taken or written: its word counts
    prev = out_dir / "summary.json"
    if prev.is_file() and prev.stat().st_mtime >= t_wall:
        try:
            theirs = {it["input"]: it for it in json.loads(prev.read_text()).get("items", []) if it.get("status") == "ok"}
        except (OSError, ValueError):
            theirs = {}
        for k, r in enumerate(results):
            t = theirs.get(r.input)
            if r.status != "ok" and t and t.get("outputs") and all(Path(o).exists() for o in t["outputs"]):
                results[k] = ItemResult(r.input, "ok", outputs=t["outputs"], message="written by a concurrent run", seconds=t.get("seconds", 0.0),
                                        metrics=t.get("metrics", {}))

    summary = {
        "command": name,
        "out_dir": str(out_dir),
        "wall_time_s": round(time.perf_counter() - t_start, 3),
        "counts": {s: sum(r.status == s for r in results) for s in ("ok", "failed", "skipped")},
        "interrupted": interrupted,
        "items": [asdict(r) for r in sorted(results, key=lambda r: r.input)],
        "earlier_items": _earlier_items(prev, name, {r.input for r in results if r.status != "skipped"}),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    from graspkit.geometry.meshio import write_bytes_atomic

    write_bytes_atomic(out_dir / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    if as_json:
        sys.stdout.write(json.dumps(summary, indent=2) + "\n")
    elif not quiet:
        _print_summary(name, results, summary)
    if interrupted:
        err_console.print("[yellow]interrupted[/]: finished outputs are kept; rerun with --skip-existing to resume")
        return 143 if terminated["sig"] == signal.SIGTERM else 130
    return 1 if summary["counts"]["failed"] else 0


def _earlier_items(prev: Path, name: str, inputs: set[str]) -> list[dict]:
    """Items of earlier runs of the same command into this folder that this run did not touch (a script that runs
    ``graspkit export OBJ ...`` once per object), or skipped because their outputs exist: kept, so the folder's
    summary describes every output in it (``graspkit report`` reads them). Successful ones only while their outputs
    still exist."""
    try:
        old = json.loads(prev.read_text()) if prev.is_file() else {}
    except (OSError, ValueError):
        return []
    if old.get("command") != name:
        return []
    keep = {}
    for it in [*old.get("earlier_items", []), *old.get("items", [])]:  # the newer record of an input wins
        if it.get("input") in inputs or it.get("status") == "skipped":
            continue
        if it.get("status") == "ok" and not all(Path(o).exists() for o in it.get("outputs", [])):
            continue
        keep[it["input"]] = it
    return [keep[k] for k in sorted(keep)]


def _print_summary(name: str, results: list[ItemResult], summary: dict) -> None:
    table = Table(title=f"graspkit {name}: {summary['counts']['ok']} ok, {summary['counts']['failed']} failed, "
                  f"{summary['counts']['skipped']} skipped in {summary['wall_time_s']:.1f} s")
    table.add_column("input", overflow="fold")
    table.add_column("status")
    table.add_column("s", justify="right")
    table.add_column("details", overflow="fold")
    style = {"ok": "green", "failed": "red", "skipped": "yellow"}
    for r in sorted(results, key=lambda r: r.input):
        detail = r.message or ", ".join(f"{k}={_fmt(v)}" for k, v in list(r.metrics.items())[:4])
        table.add_row(r.input, f"[{style[r.status]}]{r.status}[/]", f"{r.seconds:.2f}", detail)
    err_console.print(table)
    err_console.print(f"summary: {Path(summary['out_dir']) / 'summary.json'}")


def _fmt(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)
