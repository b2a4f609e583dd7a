"""graspkit synth-dataset: build (or resume) the sharded grasp dataset over the training object library."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cache import cache_dir
from graspkit.cli import _common as c
from graspkit.cli._batch import open_dataset_folder, worker_spec
from graspkit.cli._console import err_console, usage_error
from graspkit.cli._executors import ray_shards


def command(
    out_dir: Annotated[Path, typer.Argument(help="Dataset folder (shards, dataset_card.json).", show_default=False)],
    n_objects: Annotated[int, typer.Option("--objects", help="Training objects.", min=1)] = 600,
    per_object: Annotated[int, typer.Option("--per-object", help="Candidates per object.", min=1)] = 40,
    shard_size: Annotated[int, typer.Option("--shard-size", help="Objects per shard.", min=1)] = 10,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    method: Annotated[str, typer.Option("--method", help="close (placement, approach, closing) or optimize (the energy optimiser).")] = "close",
    iterations: Annotated[int, typer.Option("--iterations", help="Optimiser iterations (--method optimize).", min=1)] = 300,
    no_hold: Annotated[bool, typer.Option("--no-hold", help="Accept without the strict hold test.")] = False,
    max_shards: Annotated[Optional[int], typer.Option("--max-shards", help="Stop after this many new shards (for slices of a long run).")] = None,
    worker: Annotated[str, typer.Option("--worker", help="I/N: this process builds the shards s with s % N == I (run N of them side by side).")] = "0/1",
    revalidate: Annotated[bool, typer.Option("--revalidate", help="Instead of building: rerun the current strict test on the grasps of shards "
                                             "validated with an older strict hand, drop those that no longer hold (resumable, --worker applies).")] = False,
    executor: c.Executor = c.ExecutorChoice.local,
    address: c.Address = None,
    jobs: Annotated[int, typer.Option("--jobs", "-j", help="With --executor ray and no --address: the local Ray cluster's workers.", min=1)] = 2,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the dataset card on stdout.")] = False,
) -> None:
    """Synthesize grasps shard by shard; rerun the same command to resume (finished shards are kept, none is redone).
    A larger --objects extends a finished or running dataset (its recipes are a prefix of the longer list)."""
    from rich.progress import Progress

    from graspkit.grasp.synth import METHODS
    from graspkit.grasp.synth.dataset import DatasetConfig, build_shard, n_shards, shard_path, write_card

    if method not in METHODS:
        raise usage_error(f"--method {method!r}: use {' or '.join(METHODS)}")
    synth = {"method": method, "require_hold": not no_hold}
    if method == "optimize":
        synth["iterations"] = iterations
    cfg = DatasetConfig(n_objects=n_objects, candidates_per_object=per_object, shard_size=shard_size, seed=seed, synth=synth)
    if revalidate:
        _revalidate(out_dir, worker_spec(worker), quiet or as_json)
        raise typer.Exit(0)
    executor = c.value(executor)
    todo = open_dataset_folder(out_dir, cfg, n_shards(cfg), shard_path, worker_spec(worker), max_shards=max_shards, growable="n_objects")
    with Progress(console=err_console, disable=quiet or as_json) as progress:
        task = progress.add_task("synth-dataset", total=len(todo) * cfg.shard_size)
        if executor == "ray":  # one Ray task per shard
            ray_shards(build_shard, [(s, cfg, out_dir.absolute(), str(cache_dir("vhacd"))) for s in todo], address, jobs,
                       lambda: (progress.update(task, advance=cfg.shard_size), write_card(out_dir, cfg)))
        else:
            for s in todo:
                build_shard(s, cfg, out_dir, cache_dir=str(cache_dir("vhacd")), progress=lambda i, n: progress.update(task, advance=1))
                write_card(out_dir, cfg)
    card = write_card(out_dir, cfg)
    if as_json:
        sys.stdout.write(json.dumps(card, indent=2) + "\n")
    elif not quiet:
        err_console.print(f"{out_dir}: {card['shards_done']}/{card['shards_total']} shards, {card['validated_grasps']} validated grasps from "
                          f"{card['candidates']} candidates")
    raise typer.Exit(0)


def _revalidate(out_dir: Path, worker: tuple[int, int], quiet: bool) -> None:
    """Revalidate the folder's shards of this worker, then rewrite the card with the folder's recorded config."""
    from rich.progress import Progress

    from graspkit.grasp.synth.dataset import DatasetConfig, revalidate_shard, write_card

    cfg_file = out_dir / "dataset_config.json"
    if not cfg_file.is_file():
        raise usage_error(f"{out_dir}: no dataset here ({cfg_file} is missing)")
    wi, wn = worker
    shards = [p for p in sorted(out_dir.glob("shard_*.npz")) if int(p.stem.split("_")[1]) % wn == wi]
    kept = dropped = 0
    with Progress(console=err_console, disable=quiet) as progress:
        task = progress.add_task("revalidate", total=len(shards))
        for p in shards:
            r = revalidate_shard(p, cache_dir=str(cache_dir("vhacd")))
            kept, dropped = kept + r["kept"], dropped + r["dropped"]
            progress.update(task, advance=1)
    write_card(out_dir, DatasetConfig(**json.loads(cfg_file.read_text())))
    if not quiet:
        err_console.print(f"{out_dir}: {len(shards)} shards checked, {kept} grasps hold, {dropped} dropped")
