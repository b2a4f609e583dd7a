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
    names = [_hand_name(h) for h in opts["hands"]]
    names = names if len(set(names)) == len(names) else []
    rigs, depth, soft = [], [], []
    if opts["grasps"]:
        gs, model = _load_grasps(opts["grasps"])
        names = [f"grasp_{i:03d}" for i in range(len(gs))]
        if opts["animate"]:
            rigs, depth, soft = _animate(gs, model, names, item.path, obj, opts)
        else:
            hands, rigs = _grasp_hands(gs, model, names, opts["rig"], opts.get("bones", "mano"))
    scene = ExportScene(object=obj, hands=hands, deformed=deformed, up=opts["up"], hand_names=names, rigs=rigs, source_units=units,
                        object_name=item.path.stem, soft_frames=soft)
    import re
    from dataclasses import replace

    for out in outputs:
        one = re.search(r"\.grasp_(\d+)\.(rig|anim)\.glb$", out.name)  # one grasp's own file
        k = int(one.group(1)) if one else None
        export_scene(replace(scene, rigs=[scene.rigs[k]], hand_names=[scene.names()[k]], soft_frames=scene.soft_frames[k:k + 1]) if one else scene, out)
    wall = time.perf_counter() - t0
    inputs = [item.path, *opts["hands"], *([opts["grasps"]] if opts["grasps"] else []), *([opts["deformed"]] if opts["deformed"] else [])]
    for out in outputs:
        write_sidecar(out, inputs, config={"up": opts["up"], "formats": opts["formats"], "rig": opts["rig"], "animate": opts["animate"],
                                           **({"frames": opts["frames"], "fps": opts["fps"], "soft": opts["soft"]} if opts["animate"] else {})},
                      wall_time_s=wall, command=opts["command"],
                      extra={"input_units": units})
    out = {"hands": scene.n_hands, "rigged": bool(rigs), "formats": ",".join(opts["formats"])}
    if depth:
        out["frames"] = opts["frames"]
        out["deepest_mm"] = round(max(depth), 2)
    return out


def _hand_name(path: str) -> str:
    """A hand mesh's variant name: ``grasp_NNN`` for ``NAME.hand_NNN.ply`` (what ``sample --meshes`` and ``hand``
    write: the same names as hands posed from the grasp file), else the file's stem."""
    import re

    m = re.search(r"\.hand_(\d+)$", Path(path).stem)
    return f"grasp_{int(m.group(1)):03d}" if m else Path(path).stem


def _load_grasps(path: str):
    """(GraspSet, HandModel) of a grasp file: its grasps and its own hand model (its recorded side), float64."""
    import torch

    from graspkit.hand import hand_for_grasps
    from graspkit.hand.params import GraspSet

    gs = GraspSet.load(path)
    return gs, hand_for_grasps(gs.hand_model, "bundled", path, dtype=torch.float64)  # export poses the bundled hand


def _animate(gs, model, names: list[str], obj_path: Path, obj, opts: dict) -> tuple[list, list[float], list]:
    """Rigs of the grasps, each carrying its reach-and-close (``graspkit.grasp.motion``), each motion's deepest
    frame, mm, and with ``opts["soft"]`` the object's shape at each frame (``soft_frames``)."""
    from graspkit.deform.api import soft_frames
    from graspkit.errors import MeshError
    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.grasp.motion import MotionConfig, reach_and_close
    from graspkit.io.rig import rig_motion

    try:
        solid = load_closed_mesh(obj_path, opts["units"]).mesh  # the frames are kept out of the closed object
    except MeshError as exc:
        raise MeshError(f"{exc} (--animate keeps every frame out of the object, which needs it closed)") from None
    cfg = MotionConfig(frames=opts["frames"], fps=opts["fps"])
    rigs, depth, soft = [], [], []
    for name, p in zip(names, gs.params):
        m = reach_and_close(model, p, solid, cfg)
        rigs.append(rig_motion(model, m.frames, m.times, name, opts.get("bones", "mano")))
        depth.append(float(m.depth_mm.max()))
        if opts.get("soft"):
            soft.append(soft_frames(model, m, obj))
    return rigs, depth, soft


def _grasp_hands(gs, model, names: list[str], rig: bool, bones: str = "mano") -> tuple[list, list]:
    """(hand meshes, rigs) of the grasps posed by their hand model: rigs with ``rig``, else meshes."""
    import torch

    if rig:
        from graspkit.io.rig import rig_grasps

        return [], rig_grasps(model, gs.params, names, bones)
    with torch.no_grad():
        out = model.pose_grasps(torch.as_tensor(gs.params))
    return [model.to_trimesh(out, i) for i in range(len(gs))], []


def command(
    inputs: c.Inputs,
    hands: Annotated[Optional[list[str]], typer.Option("--hand", help="Hand mesh to include; repeat for several grasps (a USD variant set).")] = None,
    grasps: Annotated[Optional[str], typer.Option("--grasps", help="A grasp file (.grasps.json/.npz): its hands, posed by the hand model.")] = None,
    rig: Annotated[bool, typer.Option("--rig", help="With --grasps: rigged hands (skinned to their 16 joints + 5 tips, the grasp as joint "
                                      "rotations; glTF skin, UsdSkel).")] = False,
    bones: c.Bones = c.BonesChoice.mano,
    animate: Annotated[bool, typer.Option("--animate", help="With --grasps: rigged hands that reach in open and close onto each grasp "
                                          "(glTF animation, USD time samples).")] = False,
    frames: Annotated[int, typer.Option("--frames", help="With --animate: frames of each motion.", min=2, metavar="N")] = 24,
    fps: Annotated[float, typer.Option("--fps", help="With --animate: frames per second.", min=1.0, metavar="F")] = 24.0,
    soft: Annotated[bool, typer.Option("--soft", help="With --animate: the object is soft and deforms under each frame's hand (the learned "
                                       "deformation; glTF morph targets, USD time-sampled points).")] = False,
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
    """Export each OBJECT with its hands: OUT/OBJECT.usda, OUT/OBJECT.glb, ... (metres).

    Rigged (--rig): OBJECT.rig.usda and a GLB per grasp, OBJECT.grasp_000.rig.glb, ...; animated (--animate):
    OBJECT.anim.usda, OBJECT.grasp_000.anim.glb, ... (docs/export.md)."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    fmts = [f.lower().lstrip(".") for f in (formats or ["usda", "glb"])]
    bad = [f for f in fmts if f not in FORMATS]
    if bad:
        raise usage_error(f"unknown --format {', '.join(bad)}; use {', '.join(FORMATS)}")
    up = c.value(up)
    if (rig or animate) and not grasps:
        raise usage_error(f"{'--animate' if animate else '--rig'} needs --grasps FILE: a rig is posed by grasp parameters, which a hand mesh "
                          "does not carry")
    if grasps and hands:
        raise usage_error("give hands as --hand meshes or as --grasps FILE, not both")
    for p in [*(hands or []), *([deformed] if deformed else []), *([grasps] if grasps else [])]:
        if not Path(p).is_file():
            raise usage_error(f"{p}: no such file")
    if soft and not animate:
        raise usage_error("--soft deforms the object along an animation: add --animate (a static dent: graspkit deform, then --deformed)")
    n_grasps = 0
    if grasps and (rig or animate):  # a rigged GLB per grasp: the outputs are named before any work
        from graspkit.errors import GraspkitError
        from graspkit.hand.params import GraspSet

        try:
            n_grasps = len(GraspSet.load(grasps))
        except GraspkitError as exc:
            raise usage_error(f"--grasps {exc}") from None
    kind = ".anim" if animate else ".rig" if rig else ""

    def outputs(it: BatchInput) -> list[Path]:
        out = []
        for f in fmts:
            if kind and f == "glb":
                out += [it.output(out_dir, f".grasp_{i:03d}{kind}.glb") for i in range(n_grasps)]
            else:
                out.append(it.output(out_dir, f"{kind}.{f}"))
        return out

    code = run_batch(
        "export", inputs, MESH_SUFFIXES, outputs, _worker,
        {"units": units.value, "hands": list(hands or []), "grasps": grasps, "rig": rig, "bones": c.value(bones), "deformed": deformed, "formats": fmts,
         "up": up, "animate": animate, "frames": frames, "fps": fps, "soft": soft},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
