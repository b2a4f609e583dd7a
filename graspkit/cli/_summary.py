"""A batch's summary: summary.json (with what earlier runs into the folder did) and the table."""

from __future__ import annotations

import json
from pathlib import Path

from rich.table import Table

from graspkit.cli._console import err_console
from graspkit.run.inputs import ItemResult


def earlier_items(prev: Path, name: str, inputs: set[str]) -> list[dict]:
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


#: Above this many items the table lists the failed ones only (the counts are in its title; every item is in
#: summary.json).
FULL_TABLE_ROWS = 40


def print_summary(name: str, results: list[ItemResult], summary: dict) -> None:
    table = Table(title=f"graspkit {name}: {summary['counts']['ok']} ok, {summary['counts']['failed']} failed, "
                  f"{summary['counts']['skipped']} skipped in {summary['wall_time_s']:.1f} s")
    table.add_column("input", overflow="fold")
    table.add_column("status")
    table.add_column("s", justify="right")
    table.add_column("details", overflow="fold")
    style = {"ok": "green", "failed": "red", "skipped": "yellow"}
    rows = sorted(results, key=lambda r: r.input)
    if len(rows) > FULL_TABLE_ROWS:
        rows = [r for r in rows if r.status == "failed"]
        table.caption = f"{len(results)} items: the failed ones listed, every item in summary.json"
    for r in rows:
        detail = r.message or ", ".join(f"{k}={_fmt(v)}" for k, v in list(r.metrics.items())[:4])
        table.add_row(r.input, f"[{style[r.status]}]{r.status}[/]", f"{r.seconds:.2f}", detail)
    err_console.print(table)
    err_console.print(f"summary: {Path(summary['out_dir']) / 'summary.json'}")


def _fmt(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def keep_finished(todo: list, results: list[ItemResult], t_wall: float) -> None:
    """After an interrupt: items of ``todo`` whose every output was written (parallel workers finish theirs) join
    ``results`` as done; an item is all its outputs or none, so the part of one that this run (started at ``t_wall``,
    epoch seconds) wrote is removed (a grasp file without its meshes), with the temporaries and output locks its
    stopped workers left, and the folder holds what the summary says."""
    from graspkit.geometry.meshio import remove_stale_temporaries
    from graspkit.io.provenance import sidecar_path
    from graspkit.run.inputs import release_stale_lock

    finished = {r.input for r in results}
    for item, outs in todo:
        if not outs:
            continue
        for o in outs:
            remove_stale_temporaries(o)
            remove_stale_temporaries(sidecar_path(o))
        release_stale_lock(outs)
        if str(item.path) in finished:
            continue
        if all(o.exists() for o in outs):
            results.append(ItemResult(str(item.path), "ok", outputs=[str(o) for o in outs], message="finished before the interrupt"))
            continue
        for o in [*outs, *(sidecar_path(o) for o in outs)]:
            try:
                if o.stat().st_mtime >= t_wall:
                    o.unlink()
            except FileNotFoundError:
                pass


def write_summary(out_dir: Path, summary: dict, touched: set[str]) -> None:
    """Write the folder's ``summary.json``: this run's ``summary`` with the ``earlier_items`` of the summary there
    (``touched``: the inputs this run ran, whose older records it replaces). Read and written under a lock beside it,
    so two runs that end together into one folder both land in it."""
    import time

    from graspkit.geometry.meshio import write_bytes_atomic
    from graspkit.run.inputs import acquire_output_lock, release_output_lock

    path = out_dir / "summary.json"
    out_dir.mkdir(parents=True, exist_ok=True)  # a folder removed while the run went on
    locked = False
    for _ in range(600):  # a holder writes one JSON file: waits are milliseconds; a 30 s one means a stuck run
        if acquire_output_lock([path]) is None:
            locked = True
            break
        time.sleep(0.05)
    try:
        summary["earlier_items"] = earlier_items(path, summary["command"], touched)
        write_bytes_atomic(path, (json.dumps(summary, indent=2) + "\n").encode())
    finally:
        if locked:
            release_output_lock([path])
