"""graspkit synth: optimise and physically validate grasps on each object (the slow, high-quality path)."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cache import cache_dir
from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import usage_error
from graspkit.run.inputs import BatchInput

SUFFIX = ".grasps.json"
log = logging.getLogger("graspkit")


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    from graspkit.errors import ResultError
    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.grasp.synth.api import synthesize, synthesize_rounds
    from graspkit.grasp.synth.config import SynthConfig
    from graspkit.io.export import write_hand_meshes
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    loaded = load_closed_mesh(item.path, opts["units"])
    mesh, repairs = loaded.mesh, loaded.repairs
    cfg = SynthConfig(**opts["config"])
    if opts["want"]:  # rounds of -n candidates until --want are validated
        res = synthesize_rounds(mesh, opts["want"], opts["n"], opts["max_rounds"], seed=opts["seed"], config=cfg, cache_dir=opts["cache_dir"])
    else:
        res = synthesize(mesh, opts["n"], seed=opts["seed"], config=cfg, cache_dir=opts["cache_dir"])
    out = res.all_grasps if opts["keep_failed"] else res.grasps
    if out is None or not len(out):  # an empty grasp file is not an answer: the item fails with why
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(res.reject_reasons.items(), key=lambda kv: -kv[1]) if v) or "none"
        raise ResultError(f"{item.path}: no grasp passed in {res.rounds} round{'s' if res.rounds > 1 else ''} of -n {opts['n']} (turned down: {reasons}); "
                          "try a larger -n or --max-rounds, --no-hold, or check the object's size and units with graspkit info")
    out.source = loaded.units_record()
    out.save(outputs[0])
    if opts["meshes"]:
        write_hand_meshes(out, outputs[0])
    extra = {"mesh_repairs": repairs, "input_units": [loaded.units_record()], "n_candidates": res.n_candidates, "n_accepted": res.n_accepted, "rounds": res.rounds, "reject_reasons": res.reject_reasons,
             "seconds_optimise": res.seconds_optimise, "seconds_validate": res.seconds_validate}
    write_sidecar(outputs[0], [item.path], config=cfg, seed=opts["seed"], wall_time_s=time.perf_counter() - t0, command=opts["command"],
                  extra=extra)
    wanted = {"wanted": opts["want"], "rounds": res.rounds} if opts["want"] else {}  # fewer than wanted: the rounds ran out
    return {"accepted": res.n_accepted, **wanted, "candidates": res.n_candidates, "yield_pct": 100.0 * res.n_validated / max(res.n_candidates, 1),
            "s_per_candidate": (res.seconds_optimise + res.seconds_validate) / max(res.n_candidates, 1)}


SynthMethod = c.choices("SynthMethod", ('close', 'optimize'))


#: Options ``synth`` and ``sample`` share.
SYNTH = "Synthesis"
Method = Annotated[SynthMethod, typer.Option("--method", help="close: opposed placement, approach and closing; optimize: the energy optimiser.", case_sensitive=False)]
Iterations = Annotated[int, typer.Option("--iterations", help="Optimiser iterations (--method optimize).", min=1, rich_help_panel=SYNTH)]
GraspTypes = Annotated[Optional[list[str]], typer.Option("--type", help="Grasp types to draw (default: from the object's size); repeat.", rich_help_panel=SYNTH)]
NoHold = Annotated[bool, typer.Option("--no-hold", help="Accept without the six-direction strict hold test.", rich_help_panel=SYNTH)]
Meshes = Annotated[bool, typer.Option("--meshes", help="Also a PLY hand per grasp.")]


def run(name: str, inputs, *, n: int, want: int | None, max_rounds: int, seed: int, method: str, iterations: int, grasp_types, no_hold: bool,
        keep_failed: bool, meshes: bool, units, out_dir: Path, force: bool, skip_existing: bool, jobs: int, quiet: bool, as_json: bool,
        up: str = "none", side: str = "right", executor: str = "local", address: str | None = None, threads: int = 0) -> int:
    """Check the options and run ``_worker`` over the inputs as the batch ``name``; returns the exit code."""
    from graspkit.geometry.meshio import MESH_SUFFIXES
    from graspkit.grasp.types import TYPE_CONTACTS

    bad = [t for t in grasp_types or [] if t not in TYPE_CONTACTS]
    if bad:
        raise usage_error(f"unknown --type {', '.join(bad)}; use {', '.join(TYPE_CONTACTS)}")
    method, up, side = c.value(method), c.value(up), c.value(side)
    config = {"method": method, "iterations": iterations, "require_hold": not no_hold, "grasp_types": tuple(grasp_types) if grasp_types else None,
              "up": up, "side": side}
    return run_batch(name, inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, SUFFIX)], _worker,
                     {"units": units.value, "n": n, "want": want, "max_rounds": max_rounds, "seed": seed, "config": config, "keep_failed": keep_failed,
                      "meshes": meshes, "cache_dir": str(cache_dir("vhacd"))},
                     **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads))


def command(
    inputs: c.Inputs,
    n: Annotated[int, typer.Option("-n", help="Candidate grasps per object (per round with --want).", min=1)] = 32,
    want: Annotated[Optional[int], typer.Option("--want", help="Make rounds of -n candidates (seeds --seed, --seed + 1, ...) until this many are validated; writes that many.", min=1)] = None,
    max_rounds: Annotated[int, typer.Option("--max-rounds", help="With --want: the most rounds per object (a 10 cm can validates 2 % of its candidates); an object with nothing validated after 10 rounds is given up.", min=1)] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Seed of placements, contacts and noise.")] = 0,
    method: Method = SynthMethod.close,
    iterations: Iterations = 300,
    grasp_types: GraspTypes = None,
    no_hold: NoHold = False,
    keep_failed: Annotated[bool, typer.Option("--keep-failed", help="Write every candidate, with an 'accepted' metric.")] = False,
    meshes: Meshes = False,
    up: c.Up = c.UpChoice.none,
    side: c.Side = c.SideChoice.right,
    units: c.Units = c.UnitsChoice.auto,
    out_dir: c.OutDir = c.DEFAULT_OUT,
    force: c.Force = False,
    skip_existing: c.SkipExisting = False,
    jobs: c.Jobs = 1,
    threads: c.Threads = 0,
    executor: c.Executor = c.ExecutorChoice.local,
    address: c.Address = None,
    quiet: c.Quiet = False,
    as_json: c.AsJson = False,
) -> None:
    """Synthesize grasps on each object: make -n candidates (closing or optimisation), validate (penetration, contact, physics), write OUT/NAME.grasps.json.

    With --want K: rounds of -n candidates until K grasps are validated (or --max-rounds is spent)."""
    raise typer.Exit(run("synth", inputs, n=n, want=want, max_rounds=max_rounds, seed=seed, method=method, iterations=iterations, grasp_types=grasp_types,
                         no_hold=no_hold, keep_failed=keep_failed, meshes=meshes, units=units, out_dir=out_dir, force=force,
                         skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json, up=up, side=side,
                         executor=executor, address=address, threads=threads))
