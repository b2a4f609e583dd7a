"""graspkit export: object + hands (+ deformed object) to USD (.usda/.usdc/.usdz) and glTF binary (.glb); the hands as
meshes (--hand) or posed from a grasp file (--grasps), optionally as rigs (--rig: skinned to their joints)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import usage_error
from graspkit.run.inputs import BatchInput

FORMATS = ("usda", "usdc", "usdz", "glb")


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    from graspkit.geometry.meshio import load_mesh
    from graspkit.io.export import ExportScene, export_scene
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    loaded = [load_mesh(item.path, units=opts["units"]), *(load_mesh(h, units=opts["units"]) for h in opts["hands"]),
              *([load_mesh(opts["deformed"], units=opts["units"], repair=False)] if opts["deformed"] else [])]
    obj = loaded[0].require_mesh()
    hands = [lm.require_mesh() for lm in loaded[1:1 + len(opts["hands"])]]
    deformed = loaded[-1].require_mesh() if opts["deformed"] else None
    units = [lm.units_record() for lm in loaded]
    names = [Path(h).stem for h in opts["hands"]] if len({Path(h).stem for h in opts["hands"]}) == len(opts["hands"]) else []
    rigs = []
    if opts["grasps"]:
        hands, rigs, names = _grasp_hands(opts["grasps"], opts["rig"], opts.get("bones", "mano"))
    scene = ExportScene(object=obj, hands=hands, deformed=deformed, up=opts["up"], hand_names=names, rigs=rigs, source_units=units,
                        object_name=item.path.stem)
    for out in outputs:
        export_scene(scene, out)
    wall = time.perf_counter() - t0
    inputs = [item.path, *opts["hands"], *([opts["grasps"]] if opts["grasps"] else []), *([opts["deformed"]] if opts["deformed"] else [])]
    for out in outputs:
        write_sidecar(out, inputs, config={"up": opts["up"], "formats": opts["formats"], "rig": opts["rig"]}, wall_time_s=wall, command=opts["command"],
                      extra={"input_units": units})
    return {"hands": scene.n_hands, "rigged": bool(rigs), "formats": ",".join(opts["formats"])}


def _grasp_hands(path: str, rig: bool, bones: str = "mano") -> tuple[list, list, list[str]]:
    """(hand meshes, rigs, names) of a grasp file's grasps on its own hand model (its recorded side)."""
    import torch

    from graspkit.hand import hand_for_grasps
    from graspkit.hand.params import GraspSet

    gs = GraspSet.load(path)
    model = hand_for_grasps(gs.hand_model, "bundled", path, dtype=torch.float64)  # export poses the bundled hand
    names = [f"grasp_{i:03d}" for i in range(len(gs))]
    if rig:
        from graspkit.io.rig import rig_grasps

        return [], rig_grasps(model, gs.params, names, bones), names
    with torch.no_grad():
        out = model.pose_grasps(torch.as_tensor(gs.params))
    return [model.to_trimesh(out, i) for i in range(len(gs))], [], names


def command(
    inputs: c.Inputs,
    hands: Annotated[Optional[list[str]], typer.Option("--hand", help="Hand mesh to include; repeat for several grasps (a USD variant set).")] = None,
    grasps: Annotated[Optional[str], typer.Option("--grasps", help="A grasp file (.grasps.json/.npz): its hands, posed by the hand model.")] = None,
    rig: Annotated[bool, typer.Option("--rig", help="With --grasps: rigged hands (skinned to their 16 joints + 5 tips, the grasp as joint "
                                      "rotations; glTF skin, UsdSkel).")] = False,
    bones: c.Bones = c.BonesChoice.mano,
    deformed: Annotated[Optional[str], typer.Option("--deformed", help="Deformed object mesh to include as /World/NAME_deformed.")] = None,
    formats: Annotated[Optional[list[str]], typer.Option("--format", "-f", help="usda, usdc, usdz or glb; repeat. Default usda and glb.")] = None,
    up: Annotated[c.AxisChoice, typer.Option("--up", help="Up axis of the data. USD records it; GLB is rotated to glTF's Y-up.", case_sensitive=False)] = c.AxisChoice.z,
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
    """Export each OBJECT with the --hand meshes: OUT/OBJECT.usda, OUT/OBJECT.glb, ... (metres)."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    fmts = [f.lower().lstrip(".") for f in (formats or ["usda", "glb"])]
    bad = [f for f in fmts if f not in FORMATS]
    if bad:
        raise usage_error(f"unknown --format {', '.join(bad)}; use {', '.join(FORMATS)}")
    up = c.value(up)
    if rig and not grasps:
        raise usage_error("--rig needs --grasps FILE: a rig is posed by grasp parameters, which a hand mesh does not carry")
    if grasps and hands:
        raise usage_error("give hands as --hand meshes or as --grasps FILE, not both")
    for p in [*(hands or []), *([deformed] if deformed else []), *([grasps] if grasps else [])]:
        if not Path(p).is_file():
            raise usage_error(f"{p}: no such file")
    code = run_batch(
        "export", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, "." + f) for f in fmts], _worker,
        {"units": units.value, "hands": list(hands or []), "grasps": grasps, "rig": rig, "bones": c.value(bones), "deformed": deformed, "formats": fmts,
         "up": up},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
