"""graspkit export: object + hands (+ deformed object) to USD (.usda/.usdc/.usdz) and glTF binary (.glb)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.batch import BatchInput
from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch, usage_error

FORMATS = ("usda", "usdc", "usdz", "glb")


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    from graspkit.export import ExportScene, export_scene
    from graspkit.meshio import load_mesh
    from graspkit.provenance import write_sidecar

    t0 = time.perf_counter()
    obj = load_mesh(item.path, units=opts["units"]).require_mesh()
    hands = [load_mesh(h, units=opts["units"]).require_mesh() for h in opts["hands"]]
    deformed = load_mesh(opts["deformed"], units=opts["units"], repair=False).require_mesh() if opts["deformed"] else None
    scene = ExportScene(object=obj, hands=hands, deformed=deformed, up=opts["up"], hand_names=[Path(h).stem for h in opts["hands"]] if len({Path(h).stem for h in opts["hands"]}) == len(opts["hands"]) else [])
    for out in outputs:
        export_scene(scene, out)
    wall = time.perf_counter() - t0
    inputs = [item.path, *opts["hands"], *([opts["deformed"]] if opts["deformed"] else [])]
    for out in outputs:
        write_sidecar(out, inputs, config={"up": opts["up"], "formats": opts["formats"]}, wall_time_s=wall, command=opts["command"])
    return {"hands": len(hands), "formats": ",".join(opts["formats"])}


def command(
    inputs: c.Inputs,
    hands: Annotated[Optional[list[str]], typer.Option("--hand", help="Hand mesh to include; repeat for several grasps (a USD variant set).")] = None,
    deformed: Annotated[Optional[str], typer.Option("--deformed", help="Deformed object mesh to include as /World/ObjectDeformed.")] = None,
    formats: Annotated[Optional[list[str]], typer.Option("--format", "-f", help="usda, usdc, usdz or glb; repeat. Default usda and glb.")] = None,
    up: Annotated[str, typer.Option("--up", help="Up axis of the data: z (default) or y. USD records it; GLB is rotated to glTF's Y-up.")] = "z",
    units: c.Units = c.UnitsChoice.auto,
    out_dir: c.OutDir = c.DEFAULT_OUT,
    force: c.Force = False,
    skip_existing: c.SkipExisting = False,
    jobs: c.Jobs = 1,
    quiet: c.Quiet = False,
    as_json: c.AsJson = False,
) -> None:
    """Export each OBJECT with the --hand meshes: OUT/OBJECT.usda, OUT/OBJECT.glb, ... (metres)."""
    from graspkit.meshio import MESH_SUFFIXES

    fmts = [f.lower().lstrip(".") for f in (formats or ["usda", "glb"])]
    bad = [f for f in fmts if f not in FORMATS]
    if bad:
        raise usage_error(f"unknown --format {', '.join(bad)}; use {', '.join(FORMATS)}")
    if up not in ("z", "y"):
        raise usage_error(f"--up must be z or y, got {up!r}")
    for p in [*(hands or []), *([deformed] if deformed else [])]:
        if not Path(p).is_file():
            raise usage_error(f"{p}: no such file")
    code = run_batch(
        "export", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, "." + f) for f in fmts], _worker,
        {"units": units.value, "hands": list(hands or []), "deformed": deformed, "formats": fmts, "up": up},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json),
    )
    raise typer.Exit(code)
