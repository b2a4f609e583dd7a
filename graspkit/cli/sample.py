"""graspkit sample: K grasps per object from the learned sampler (DVQ-VAE-2 by default), or by synthesis."""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.batch import BatchInput
from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch, usage_error
from graspkit.cli.synth import SUFFIX, GraspTypes, Iterations, Meshes, NoHold, Side, Up, closed_mesh, run, write_hand_meshes

log = logging.getLogger("graspkit")
#: Learned samplers (shipped weights of these names); the others are synthesis methods.
LEARNED = ("dvqvae2", "dvqvae", "cvae")
SYNTHESIS = ("close", "optimize")


def _learned_worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np

    from graspkit.errors import ResultError
    from graspkit.learn.sampler import SampleConfig, sample_grasps, sample_validated
    from graspkit.provenance import write_sidecar

    t0 = time.perf_counter()
    mesh, repairs = closed_mesh(item, opts["units"])
    cfg = SampleConfig(n=opts["n"], model=opts["model"], refine=opts["refine"], up=opts["up"], temperature=opts["temperature"], seed=opts["seed"],
                       side=opts["side"], ranker=opts["ranker"],
                       **{k: opts[o] for k, o in (("rank_oversample", "draws"), ("rank_hull_weight", "hull_weight"), ("rank_hull_gate", "hull_gate"),
                                                             ("retrieve", "retrieve"))
                          if opts[o] is not None})
    counts = {}
    if opts["validate"]:
        res, counts = sample_validated(mesh, cfg, opts["max_rounds"], test_workers=opts["test_workers"])
    else:
        res = sample_grasps(mesh, cfg)
    g = res.grasps
    if not len(g):  # --validate and nothing held: an empty grasp file is not an answer
        raise ResultError(f"{item.path}: none of {counts.get('drawn', 0)} refined grasps in {counts.get('rounds', 0)} round(s) held in the "
                          "strict six-direction test; try a larger --max-rounds, sampling without --validate, or check the object's "
                          "size and units with graspkit info")
    g.save(outputs[0])
    if opts["meshes"]:
        write_hand_meshes(g, outputs[0])
    write_sidecar(outputs[0], [item.path], config=cfg, seed=opts["seed"], wall_time_s=time.perf_counter() - t0, command=opts["command"],
                  extra={"mesh_repairs": repairs, "model": res.model, "seconds": res.seconds, **counts})
    out = {"grasps": len(g), "from_below": int(np.sum(g.metrics.get("from_below", 0))), "s": round(res.seconds["total"], 2)}
    if counts:
        out.update(counts)
    return out


def command(
    inputs: c.Inputs,
    n: Annotated[int, typer.Option("-n", help="Grasps per object.", min=1)] = 20,
    method: Annotated[str, typer.Option("--method", help="dvqvae2 (the learned DVQ-VAE-2, default), dvqvae, cvae (learned); close, optimize (synthesis, each grasp validated, minutes per object).")] = "dvqvae2",
    model: Annotated[Optional[str], typer.Option("--model", help="Learned methods: a .safetensors file of graspkit train grasp instead of the shipped weights.")] = None,
    refine: Annotated[bool, typer.Option("--refine/--no-refine", help="Learned methods: approach and close each hand on the object's SDF (no physics).")] = True,
    validate: Annotated[bool, typer.Option("--validate", help="Learned methods: keep only grasps that hold in the six-direction strict test, in rounds until -n hold.")] = False,
    ranker: Annotated[str, typer.Option("--ranker", help="Learned methods: the hold ranker that orders the refined draws (shipped hold_ranker, or a .safetensors of graspkit train ranker); none: the contacts' evenness alone.")] = "hold_ranker",
    hull_weight: Annotated[Optional[float], typer.Option("--hull-weight", help="Learned methods: rank hands inside the object's convex hull down by this much per cm³ of it (the paper's dvq penetration volume counts them; default 0.1, SampleConfig.rank_hull_weight; 0: off). On YCB 0.05 gated lowered the dvq volume from 2.63 to 1.77 cm³ and Q from 1.86 to 1.75, holding as often.", min=0.0)] = None,
    hull_gate: Annotated[Optional[bool], typer.Option("--hull-gate/--no-hull-gate", help="Learned methods: scale the hull term by the ranker's chance that the hand does not hold (default; needs a ranker), or count it in full (held less: grasps of handles and concave sides hold).")] = None,
    draws: Annotated[Optional[int], typer.Option("--draws", help="Learned methods: draws refined and ranked per grasp kept (default 12, SampleConfig.rank_oversample; with the retrieval 12 held as 24 did on held-out objects, at two thirds of the time; without it fewer is faster and holds less often: 12 held 38 % on YCB against 44 % from 24; 1: no ranking).", min=1)] = None,
    retrieve: Annotated[Optional[int], typer.Option("--retrieve", help="Learned methods: rank, beside the learned draws, the validated grasps of the K most similar training objects of the shipped grasp library, moved onto the object (default 16, SampleConfig.retrieve; 0: the learned draws alone. On 71 held-out training-library objects 16 held 60 % against the learned draws' 47 %, displacement 1.06 against 1.58 cm).", min=0)] = None,
    up: Up = "none",
    side: Side = "right",
    temperature: Annotated[float, typer.Option("--temperature", help="Learned methods: sampling temperature.", min=0.0)] = 1.0,
    batch: Annotated[int, typer.Option("--batch", help="Synthesis: candidates per round.", min=1)] = 24,
    max_rounds: Annotated[int, typer.Option("--max-rounds", help="The most rounds per object (--validate, or synthesis).", min=1)] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Seed (round r uses seed + r).")] = 0,
    iterations: Iterations = 300,
    grasp_types: GraspTypes = None,
    no_hold: NoHold = False,
    meshes: Meshes = False,
    units: c.Units = c.UnitsChoice.auto,
    out_dir: c.OutDir = c.DEFAULT_OUT,
    force: c.Force = False,
    skip_existing: c.SkipExisting = False,
    jobs: c.Jobs = 1,
    executor: c.Executor = "local",
    address: c.Address = None,
    quiet: c.Quiet = False,
    as_json: c.AsJson = False,
) -> None:
    """Sample -n grasps on each object, write OUT/NAME.grasps.json.

    By default the learned DVQ-VAE-2 draws them in one batched pass, the validated grasps of the most similar training
    objects join them (--retrieve), and all are refined by approach and closing and ranked (seconds per object);
    --validate keeps only grasps that hold in physics. --method close|optimize synthesizes validated grasps instead
    (minutes per object)."""
    if up not in ("z", "y", "none"):
        raise usage_error(f"--up {up!r}: use z, y or none")
    if side not in ("right", "left"):
        raise usage_error(f"--side {side!r}: use right or left")
    if method in SYNTHESIS:
        if model or validate or ranker != "hold_ranker" or hull_weight is not None or hull_gate is not None or draws or retrieve is not None:
            raise usage_error("--model, --ranker, --hull-weight, --hull-gate, --draws, --retrieve and --validate are options of the learned methods (synthesis always validates)")
        raise typer.Exit(run("sample", inputs, n=batch, want=n, max_rounds=max_rounds, seed=seed, method=method, iterations=iterations,
                             grasp_types=grasp_types, no_hold=no_hold, keep_failed=False, meshes=meshes, units=units, out_dir=out_dir, force=force,
                             skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json, up=up, side=side,
                         executor=executor, address=address))
    if method not in LEARNED:
        raise usage_error(f"--method {method!r}: use {', '.join(LEARNED + SYNTHESIS)}")
    model = model or method
    from graspkit.meshio import MESH_SUFFIXES

    # --validate's strict tests in processes of their own when the objects are not already run in parallel
    test_workers = min(4, os.cpu_count() or 1) if jobs == 1 and executor == "local" else 1

    raise typer.Exit(run_batch("sample", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, SUFFIX)], _learned_worker,
                               {"units": units.value, "n": n, "model": model, "refine": refine, "validate": validate, "up": up,
                                "temperature": temperature, "max_rounds": max_rounds, "seed": seed, "meshes": meshes, "side": side,
                                "test_workers": test_workers, "ranker": None if ranker.lower() == "none" else ranker, "hull_weight": hull_weight,
                                "hull_gate": hull_gate, "draws": draws, "retrieve": retrieve},
                               **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address)))
