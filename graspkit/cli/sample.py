"""graspkit sample: K grasps per object from the learned sampler (DVQ-VAE-2 by default), or by synthesis."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import usage_error
from graspkit.cli.synth import SUFFIX, Meshes, run
from graspkit.run.inputs import BatchInput

LEARNED_PANEL = "Learned sampler"
WHERE_PANEL = "Where and how (learned, refined)"


SampleMethod = c.choices("SampleMethod", ('dvqvae2', 'dvqvae', 'cvae', 'close', 'optimize'))


#: Learned samplers (shipped weights of these names); the others are synthesis methods.
LEARNED = ("dvqvae2", "dvqvae", "cvae")


def _learned_worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np

    from graspkit.errors import InputError, ResultError
    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps, sample_validated
    from graspkit.io.export import write_hand_meshes
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    loaded = load_closed_mesh(item.path, opts["units"])
    mesh, repairs = loaded.mesh, loaded.repairs
    cfg = SampleConfig(n=opts["n"], model=opts["model"], refine=opts["refine"], up=opts["up"], temperature=opts["temperature"], seed=opts["seed"],
                       side=opts["side"], ranker=opts["ranker"], grasp_type=opts.get("grasp_type", ""), approach=opts.get("approach", ""),
                       handles=opts.get("handles", "auto"),
                       **{k: opts[o] for k, o in (("rank_oversample", "draws"), ("rank_hull_weight", "hull_weight"), ("rank_hull_gate", "hull_gate"),
                                                  ("retrieve", "retrieve"), ("region_hold_rounds", "max_rounds"))
                          if opts[o] is not None})
    counts = {}
    region = None
    try:
        if opts.get("near"):
            from graspkit.grasp.region import near_region, parse_near

            region = near_region(mesh, *parse_near(opts["near"]))
        elif opts.get("region"):
            from graspkit.grasp.region import index_region

            region = index_region(opts["region"], item.path, loaded.scale)
        elif opts.get("part"):
            from graspkit.grasp.region import part_region

            region = part_region(item.path, opts["part"], loaded.scale)
        if opts["validate"]:
            res, counts = sample_validated(mesh, cfg, opts["max_rounds"] or 50, test_workers=opts["test_workers"], region=region)
        else:
            res = sample_grasps(mesh, cfg, region=region)
            counts = dict(res.model.get("hold_test", {}))  # a region's hold test: its rounds, tested and held
    except (ResultError, InputError) as exc:  # the library's reason, with the file it is of
        raise type(exc)(f"{item.path}: {exc}") from None
    g = res.grasps
    if not len(g):  # --validate and nothing held: an empty grasp file is not an answer
        raise ResultError(f"{item.path}: none of {counts.get('drawn', 0)} refined grasps in {counts.get('rounds', 0)} round(s) held in the "
                          "strict six-direction test; try a larger --max-rounds, sampling without --validate, or check the object's "
                          "size and units with graspkit info")
    g.source = loaded.units_record()
    g.save(outputs[0])
    if opts["meshes"]:
        write_hand_meshes(g, outputs[0], SUFFIX)
    write_sidecar(outputs[0], [item.path], config=cfg, seed=opts["seed"], wall_time_s=time.perf_counter() - t0, command=opts["command"],
                  extra={"mesh_repairs": repairs, "input_units": [loaded.units_record()], "model": res.model, "seconds": res.seconds, **counts,
                         **({"region": {"label": region.label, "area_cm2": round(region.area_m2 * 1e4, 3)}} if region is not None else {})})
    out = {"grasps": len(g), "from_below": int(np.sum(g.metrics.get("from_below", 0))), "s": round(res.seconds["total"], 2)}
    if res.model.get("handle", {}).get("used"):  # the handle found on the object is where the grasps are
        out["handle_cm"] = res.model["handle"]["length_cm"]
    if "in_region" in g.metrics:
        out["in_region"] = int(np.sum(g.metrics["in_region"]))
    if counts:
        out.update(counts)
    if "holds[strict]" in g.metrics:  # --validate, or a region's hold test: how many of those written held
        out["held"] = int(np.sum(np.asarray(g.metrics["holds[strict]"]) == 1))
    return out


def command(
    inputs: c.Inputs,
    n: Annotated[int, typer.Option("-n", help="Grasps per object.", min=1, metavar="K")] = 20,
    method: Annotated[SampleMethod, typer.Option("--method", help="Learned (seconds) or synthesis (minutes).", case_sensitive=False)] = SampleMethod.dvqvae2,
    up: c.Up = c.UpChoice.none,
    side: c.Side = c.SideChoice.right,
    seed: Annotated[int, typer.Option("--seed", help="Seed (round r: seed + r).", metavar="S")] = 0,
    meshes: Meshes = False,
    model: Annotated[Optional[str], typer.Option("--model", help="Your own weights (graspkit train grasp).", metavar="FILE", rich_help_panel=LEARNED_PANEL)] = None,
    refine: Annotated[bool, typer.Option("--refine/--no-refine", help="Close each hand on the object.", rich_help_panel=LEARNED_PANEL)] = True,
    validate: Annotated[bool, typer.Option("--validate", help="Keep only grasps that hold in physics.", rich_help_panel=LEARNED_PANEL)] = False,
    draws: Annotated[Optional[int], typer.Option("--draws", metavar="N", help="Learned draws per grasp \\[12].", min=1, rich_help_panel=LEARNED_PANEL)] = None,
    retrieve: Annotated[Optional[int], typer.Option("--retrieve", metavar="K", help="Grasps of the K nearest training objects \\[16].", min=0, rich_help_panel=LEARNED_PANEL)] = None,
    ranker: Annotated[str, typer.Option("--ranker", metavar="NAME", help="Hold ranker; none: evenness alone.", rich_help_panel=LEARNED_PANEL)] = "hold_ranker",
    hull_weight: Annotated[Optional[float], typer.Option("--hull-weight", metavar="W", help="Per cm³ inside the convex hull \\[0.1].", min=0.0, hidden=True)] = None,
    hull_gate: Annotated[Optional[bool], typer.Option("--hull-gate/--no-hull-gate", help="Hull term times no-hold chance \\[on].", hidden=True)] = None,
    temperature: Annotated[float, typer.Option("--temperature", metavar="T", help="Sampling temperature.", min=0.0, rich_help_panel=LEARNED_PANEL)] = 1.0,
    max_rounds: Annotated[Optional[int], typer.Option("--max-rounds", help="Physics rounds \\[50; region 3].", min=0, metavar="R")] = None,
    batch: Annotated[int, typer.Option("--batch", help="Synthesis: candidates per round.", min=1, hidden=True)] = 24,
    iterations: Annotated[int, typer.Option("--iterations", min=1, hidden=True)] = 300,
    near: Annotated[Optional[str], typer.Option("--near", metavar="X,Y,Z[:R]", rich_help_panel=WHERE_PANEL,
                                                help="On the surface near a point (metres; R 0.03).")] = None,
    region: Annotated[Optional[Path], typer.Option("--region", metavar="FILE", rich_help_panel=WHERE_PANEL,
                                                   help="Vertex ids file; NAME.faces.txt: face ids.")] = None,
    part: Annotated[Optional[str], typer.Option("--part", metavar="NAME", rich_help_panel=WHERE_PANEL,
                                                help="On an OBJ group/material, glTF node/mesh.")] = None,
    grasp_types: Annotated[Optional[list[str]], typer.Option("--type", metavar="TYPE", rich_help_panel=WHERE_PANEL,
                                                           help="Only this type: wrap, pinch, power, ...")] = None,
    approach: Annotated[Optional[str], typer.Option("--approach", metavar="DIR", rich_help_panel=WHERE_PANEL,
                                                    help="Palm facing +x..-z, top, side, X,Y,Z.")] = None,
    no_handle: Annotated[bool, typer.Option("--no-handle", rich_help_panel=WHERE_PANEL, help="Anywhere, not by a handle it finds.")] = False,
    no_hold: Annotated[bool, typer.Option("--no-hold", hidden=True)] = False,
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
    """Sample -n grasps on each object, write OUT/NAME.grasps.json.

    Learned draws and retrieved grasps, refined and ranked, in seconds (docs/sample.md); --method close|optimize: synthesis, every grasp validated, in minutes (options: graspkit synth --help)."""
    method, up, side = c.value(method), c.value(up), c.value(side)
    if max_rounds == 0 and (validate or method not in LEARNED):
        raise usage_error("--max-rounds 0 turns off a region's hold test; --validate and synthesis need at least 1")
    where = [f"--{k}" for k, v in (("near", near), ("region", region), ("part", part)) if v]
    if method not in LEARNED:
        if where or approach:
            raise usage_error(f"{', '.join(where + (['--approach'] if approach else []))}: options of the learned methods")
        if model or validate or ranker != "hold_ranker" or hull_weight is not None or hull_gate is not None or draws or retrieve is not None:
            raise usage_error("--model, --ranker, --hull-weight, --hull-gate, --draws, --retrieve and --validate are options of the learned methods (synthesis always validates)")
        raise typer.Exit(run("sample", inputs, n=batch, want=n, max_rounds=max_rounds or 50, seed=seed, method=method, iterations=iterations,
                             grasp_types=grasp_types, no_hold=no_hold, keep_failed=False, meshes=meshes, units=units, out_dir=out_dir, force=force,
                             skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json, up=up, side=side,
                             executor=executor, address=address, threads=threads))
    if not refine and ranker != "hold_ranker":
        raise usage_error("--ranker ranks refined grasps: it has no effect with --no-refine")
    from graspkit.errors import InputError

    grasp_type = ""
    if grasp_types:
        from graspkit.grasp.taxonomy import check_type

        try:
            if len(grasp_types) > 1:
                raise InputError(f"one grasp type, not {len(grasp_types)}")
            check_type(grasp_types[0])
        except InputError as exc:
            raise usage_error(f"--type {' '.join(grasp_types)}: {exc}") from None
        if not refine:
            raise usage_error("--type: a grasp's type is known once it is refined; drop --no-refine")
        grasp_type = grasp_types[0]
    if len(where) > 1:
        raise usage_error(f"{' and '.join(where)}: give one region")
    if (where or approach) and not refine:
        raise usage_error(f"{(where + ['--approach'])[0]}: grasps are fitted to it by the refinement; drop --no-refine")
    try:
        if near:
            from graspkit.grasp.region import parse_near

            parse_near(near)
        if region:  # the file's form is checked once here; its indices against each object's vertices or faces
            from graspkit.grasp.region import read_indices

            read_indices(region)
        if approach:
            from graspkit.grasp.region import approach_direction

            approach_direction(approach, up)
    except InputError as exc:
        raise usage_error(str(exc)) from None
    from graspkit.geometry.meshio import MESH_SUFFIXES

    # --validate's strict tests in processes of their own when the objects are not already run in parallel
    test_workers = min(4, os.cpu_count() or 1) if jobs == 1 and c.value(executor) == "local" else 1
    raise typer.Exit(run_batch("sample", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, SUFFIX)], _learned_worker,
                               {"units": units.value, "n": n, "model": model or method, "refine": refine, "validate": validate, "up": up,
                                "temperature": temperature, "max_rounds": max_rounds, "seed": seed, "meshes": meshes, "side": side,
                                "test_workers": test_workers, "ranker": None if ranker.lower() == "none" else ranker, "hull_weight": hull_weight,
                                "hull_gate": hull_gate, "draws": draws, "retrieve": retrieve, "grasp_type": grasp_type,
                                "near": near or "", "region": str(region) if region else "", "part": part or "", "approach": approach or "",
                                "handles": "off" if no_handle else "auto"},
                               **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads)))
