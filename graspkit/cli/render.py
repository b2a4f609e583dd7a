"""graspkit render: headless PNG previews (several views) of meshes, optionally with hands beside them."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import usage_error
from graspkit.run.inputs import BatchInput


def _vertex_colors(path: Path, n_vertices: int):
    """(V, 4) uint8 colours stored in the file (a contact PLY), or None."""
    import trimesh

    raw = trimesh.load(path, process=False, skip_materials=True) if path.suffix.lower() == ".obj" else trimesh.load(path, process=False)
    if isinstance(raw, trimesh.Trimesh) and raw.visual.kind == "vertex" and len(raw.visual.vertex_colors) == n_vertices:
        return raw.visual.vertex_colors
    return None


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    from graspkit.errors import ResultError
    from graspkit.geometry.meshio import load_mesh, write_bytes_atomic
    from graspkit.io.provenance import write_sidecar
    from graspkit.io.render import RenderConfig, encode_png, render_views

    t0 = time.perf_counter()
    mesh = load_mesh(item.path, units=opts["units"], repair=False).require_mesh()
    meshes = [mesh] + [load_mesh(h, units=opts["units"]).require_mesh() for h in opts["hands"]]
    colors = [_vertex_colors(item.path, len(mesh.vertices))]
    cfg = RenderConfig(size=opts["size"], up=opts["up"], azimuths=tuple(opts["azimuths"]), elevation=opts["elevation"])
    try:
        image = render_views(meshes, cfg, vertex_colors=colors)
    except ResultError as exc:
        raise ResultError(f"{item.path}: {exc}") from None
    write_bytes_atomic(outputs[0], encode_png(image))
    write_sidecar(outputs[0], [item.path, *opts["hands"]], config=cfg, wall_time_s=time.perf_counter() - t0, command=opts["command"])
    return {"width": int(image.shape[1]), "height": int(image.shape[0])}


def command(
    inputs: c.Inputs,
    hands: Annotated[Optional[list[str]], typer.Option("--hand", help="A hand (or any) mesh to draw with each input; repeat.")] = None,
    size: Annotated[int, typer.Option("--size", help="Pixels per view.", min=32, max=4096)] = 384,
    azimuths: Annotated[Optional[list[float]], typer.Option("--azimuth", help="View azimuths in degrees; repeat. Default 30, 150, 270.")] = None,
    elevation: Annotated[float, typer.Option("--elevation", help="Camera elevation in degrees (negative: from below).")] = 25.0,
    up: Annotated[c.AxisChoice, typer.Option("--up", help="Up axis of the data.", case_sensitive=False)] = c.AxisChoice.z,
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
    """Render each mesh (with --hand meshes) to OUT/MESH.png, views tiled left to right; works without a display (OSMesa)."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    up = c.value(up)
    for h in hands or []:
        if not Path(h).is_file():
            raise usage_error(f"{h}: no such file")
    code = run_batch(
        "render", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, ".png")], _worker,
        {"units": units.value, "hands": list(hands or []), "size": size, "up": up, "elevation": elevation, "azimuths": list(azimuths or (30.0, 150.0, 270.0))},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
