"""graspkit hand: write posed hands (from grasp files or canonical grasp names) as PLY/OBJ/GLB/USDA, or rigged (--rig:
GLB/USDA, skinned to the joints, the grasp as joint rotations)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import err_console, usage_error
from graspkit.run.inputs import BatchInput

FORMATS = ("ply", "obj", "glb", "usda")
#: The formats a rig can be written in.
RIG_FORMATS = ("glb", "usda")
#: Part colours (RGBA): palm, thumb, index, middle, ring, little.
PART_COLORS = [(235, 190, 160, 255), (220, 80, 80, 255), (240, 170, 60, 255), (90, 170, 90, 255), (70, 130, 220, 255), (160, 90, 200, 255)]


def _hand(opts: dict):
    from graspkit.hand import load_hand_model

    return load_hand_model(opts["hand"], side=opts["side"])


def _mesh(model, out, i: int, parts: bool, prior: bool = False):
    import numpy as np

    mesh = model.to_trimesh(out, i)
    if parts:
        mesh.visual.vertex_colors = np.array(PART_COLORS, dtype=np.uint8)[model.asset.parts]
    elif prior:
        colors = np.tile(np.array([235, 190, 160, 255], dtype=np.uint8), (len(mesh.vertices), 1))
        colors[model.asset.contact_prior] = (200, 30, 30, 255)
        mesh.visual.vertex_colors = colors
    return mesh


def _save(model, out, params, i: int, path: Path, opts: dict, name: str) -> None:
    """Hand ``i`` of a posed batch to ``path``: a mesh (PLY/OBJ/GLB, part or prior colours), or through
    ``graspkit.io.export`` a USD stage / a rig (``opts["rig"]``)."""
    from graspkit.geometry.meshio import save_mesh
    from graspkit.io.export import ExportScene, export_scene

    if opts["rig"]:
        from graspkit.io.rig import rig_grasps

        export_scene(ExportScene(object=None, rigs=rig_grasps(model, params[i:i + 1], [name], opts["bones"]), up="z"), path)
    elif path.suffix == ".usda":
        export_scene(ExportScene(object=None, hands=[_mesh(model, out, i, False)], hand_names=[name], up="z"), path)
    else:
        save_mesh(_mesh(model, out, i, opts["parts"], opts["prior"]), path)


def _count(path: Path) -> int:
    from graspkit.hand.params import GraspSet

    return len(GraspSet.load(path))


def _outputs(item: BatchInput, out_dir: Path, fmt: str) -> list[Path]:
    from graspkit.errors import GraspkitError

    try:
        n = _count(item.path)
    except GraspkitError:
        n = 1  # the worker reports the error
    if n == 1:
        return [item.output(out_dir, f".hand.{fmt}")]
    return [item.output(out_dir, f".hand_{i:03d}.{fmt}") for i in range(n)]


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import torch

    from graspkit.errors import InputError
    from graspkit.hand.params import GraspSet
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    gs = GraspSet.load(item.path)
    if len(gs) != len(outputs):
        raise InputError(f"{item.path}: changed while running ({len(gs)} grasps)")
    from graspkit.hand import hand_for_grasps

    model = hand_for_grasps({"side": opts["side"], **gs.hand_model}, opts["hand"], item.path)  # the side the file records
    p = torch.as_tensor(gs.params, dtype=torch.float32)
    out = model.pose_grasps(p)
    for i, o in enumerate(outputs):
        _save(model, out, gs.params, i, o, opts, f"grasp_{i:03d}")
        write_sidecar(o, [item.path], config={"hand": opts["hand"], "side": model.side, "grasp": i, "rig": opts["rig"]},
                      wall_time_s=time.perf_counter() - t0, command=opts["command"])
    return {"grasps": len(gs)}


def command(
    params: Annotated[Optional[list[str]], typer.Argument(help="Grasp files (.json/.npz, 61-D layout), folders or globs.", show_default=False)] = None,
    grasps: Annotated[Optional[list[str]], typer.Option("--grasp", "-g", help="A canonical grasp name (see --list); repeat.")] = None,
    betas: Annotated[Optional[str], typer.Option("--betas", help="Comma-separated shape coefficients for --grasp hands (up to 10).")] = None,
    parts: Annotated[bool, typer.Option("--parts", help="Colour the palm and each finger.")] = False,
    prior: Annotated[bool, typer.Option("--prior", help="Colour the contact-prior vertices red.")] = False,
    fmt: Annotated[str, typer.Option("--format", "-f", help="ply, obj, glb or usda.")] = "ply",
    rig: Annotated[bool, typer.Option("--rig", help="A rigged hand (glb or usda): the mesh skinned to its 16 joints + 5 tips, the grasp as "
                                      "joint rotations.")] = False,
    bones: c.Bones = c.BonesChoice.mano,
    hand: Annotated[str, typer.Option("--hand", help="'bundled' or 'mano:PATH' to your own MANO_RIGHT.pkl.")] = "bundled",
    side: Annotated[c.SideChoice, typer.Option("--side", help="Of --grasp hands (left: mirrored); a grasp file's hands are of the side it records.", case_sensitive=False)] = c.SideChoice.right,
    list_grasps: Annotated[bool, typer.Option("--list", help="List the canonical grasp names and exit.")] = False,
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
    """Write posed hands: each grasp file -> OUT/NAME.hand.FMT (one file per grasp), each --grasp NAME -> OUT/NAME.FMT."""
    from graspkit.errors import GraspkitError

    fmt = fmt.lower().lstrip(".")
    if fmt not in FORMATS:
        raise usage_error(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    side = c.value(side)
    if rig and fmt not in RIG_FORMATS:
        raise usage_error(f"--rig writes {' or '.join(RIG_FORMATS)}, not {fmt!r}")
    opts = {"hand": hand, "side": side, "parts": parts, "prior": prior, "rig": rig, "bones": c.value(bones)}
    if list_grasps or grasps:
        try:
            model = _hand(opts)
        except GraspkitError as exc:
            raise usage_error(str(exc)) from None
        if list_grasps:
            typer.echo("\n".join(model.canonical_pose_names))
            raise typer.Exit(0)
        code = _write_canonical(model, grasps or [], betas, opts, out_dir, fmt, force)
        if not params:
            raise typer.Exit(code)
    if not params:
        raise usage_error("give grasp files, or --grasp NAME (see --list)")
    code = run_batch("hand", params, c.GRASP_SUFFIXES, lambda it: _outputs(it, out_dir, fmt), _worker, opts,
                     **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads))
    raise typer.Exit(code)


def _write_canonical(model, names: list[str], betas: str | None, opts: dict, out_dir: Path, fmt: str, force: bool) -> int:
    import sys

    import torch

    from graspkit.errors import GraspkitError
    from graspkit.hand.params import GraspSet
    from graspkit.io.provenance import write_sidecar

    b = torch.zeros(1, 10)
    if betas:
        try:
            vals = [float(x) for x in betas.split(",") if x.strip()]
        except ValueError:
            raise usage_error(f"--betas must be comma-separated numbers, got {betas!r}") from None
        if len(vals) > 10:
            raise usage_error(f"--betas takes at most 10 values, got {len(vals)}")
        b[0, : len(vals)] = torch.tensor(vals)
    failed = 0
    for name in names:
        path = out_dir / f"{name}.{fmt}"
        try:
            if path.exists() and not force:
                raise GraspkitError(f"{path}: exists; pass --force to overwrite")
            pose = model.canonical_pose(name)[None]
            out = model(hand_pose=pose, betas=b)
            params = GraspSet.from_parts({}, pose.double().numpy(), betas=b.double().numpy()).params  # the 61-D layout
            _save(model, out, params, 0, path, opts, name)
            write_sidecar(path, [], config={**opts, "grasp": name, "betas": b[0].tolist()}, command=sys.argv)
        except GraspkitError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            failed += 1
    return 1 if failed else 0
