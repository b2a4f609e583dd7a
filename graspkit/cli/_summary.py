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
    epoch seconds) wrote is removed (a grasp file without its meshes), and the folder holds what the summary says."""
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


def merge_concurrent(results: list[ItemResult], prev: Path, t_wall: float) -> None:
    """Another run into the same folder may have finished items this one found taken or written: where its summary
    (``prev``, written since ``t_wall``) says an item is ok and its outputs exist, its word counts."""
    if not (prev.is_file() and prev.stat().st_mtime >= t_wall):
        return
    try:
        theirs = {it["input"]: it for it in json.loads(prev.read_text()).get("items", []) if it.get("status") == "ok"}
    except (OSError, ValueError):
        theirs = {}
    for k, r in enumerate(results):
        t = theirs.get(r.input)
        if r.status != "ok" and t and t.get("outputs") and all(Path(o).exists() for o in t["outputs"]):
            results[k] = ItemResult(r.input, "ok", outputs=t["outputs"], message="written by a concurrent run", seconds=t.get("seconds", 0.0),
                                    metrics=t.get("metrics", {}))
