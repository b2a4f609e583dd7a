"""graspkit synth-deform: build (or resume) the sharded dataset of FEM ground-truth presses on soft objects."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import open_dataset_folder, worker_spec
from graspkit.cli._console import err_console, usage_error
from graspkit.cli._executors import ray_shards


def command(
    out_dir: Annotated[Path, typer.Argument(help="Dataset folder (shards, dataset_card.json).", show_default=False)],
    n_objects: Annotated[int, typer.Option("--objects", help="Soft objects (procedural plush shapes; from 12 on, the last is pybullet's soccer ball).", min=1)] = 40,
    extra_objects: Annotated[int, typer.Option("--extra-objects", help="Objects appended after --objects, with recipes of their own: grows a finished folder without changing any of its objects or splits.", min=0)] = 0,
    library: Annotated[int, typer.Option("--library", help="Soft-object library: 2 (fifteen families, the seal family held back whole) or 1 (data/deform's ten).", min=1, max=2)] = 2,
    per_object: Annotated[int, typer.Option("--per-object", help="Presses per object.", min=1)] = 50,
    shard_size: Annotated[int, typer.Option("--shard-size", help="Pairs per shard (divides --per-object).", min=1)] = 10,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    edge_length: Annotated[float, typer.Option("--edge-length", help="Surface edge length of the soft objects, metres (0.006: 2-7k vertices).", min=0.001)] = 0.006,
    worker: Annotated[str, typer.Option("--worker", help="I/N: this process builds the shards s with s % N == I (run N of them side by side).")] = "0/1",
    max_shards: Annotated[Optional[int], typer.Option("--max-shards", help="Stop after this many new shards.")] = None,
    executor: c.Executor = c.ExecutorChoice.local,
    address: c.Address = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="With --executor ray and no --address: the local Ray cluster's workers.", min=1)] = 2,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the dataset card on stdout.")] = False,
) -> None:
    """Press the bundled hand into soft objects and solve each press with the Neo-Hookean FEM; rerun to resume (no shard is redone)."""
    from rich.progress import Progress

    from graspkit.deform.dataset import build_shard, library_config, n_shards, shard_path, validate, write_card
    from graspkit.errors import GraspkitError

    wi, wn = worker_spec(worker)
    cfg = library_config(library, n_objects=n_objects, extra_objects=extra_objects, pairs_per_object=per_object, shard_size=shard_size, seed=seed,
                         edge_length=edge_length)
    try:
        validate(cfg)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    executor = c.value(executor)
    todo = open_dataset_folder(out_dir, cfg, n_shards(cfg), shard_path, (wi, wn), max_shards, growable="extra_objects")
    ctx: dict = {}
    with Progress(console=err_console, disable=quiet or as_json) as progress:
        task = progress.add_task("synth-deform", total=len(todo) * cfg.shard_size)
        if executor == "ray":  # one Ray task per shard
            ray_shards(build_shard, [(s, cfg, out_dir.absolute()) for s in todo], address, jobs,
                       lambda: (progress.update(task, advance=cfg.shard_size), write_card(out_dir, cfg)))
        else:
            for s in todo:
                build_shard(s, cfg, out_dir, cache_dir=None, progress=lambda: progress.update(task, advance=1), _ctx=ctx)
                write_card(out_dir, cfg)
    card = write_card(out_dir, cfg)
    if as_json:
        sys.stdout.write(json.dumps(card, indent=2) + "\n")
    elif not quiet:
        err_console.print(f"{out_dir}: {card['shards_done']}/{card['shards_total']} shards, {card['pairs']} pairs on {card['objects']} objects "
                          f"({card['failed_pairs']} pairs failed)")
    raise typer.Exit(0)
