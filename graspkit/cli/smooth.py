"""graspkit smooth: Taubin smoothing, optionally restricted to a mask or to the region displaced from a reference."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.cli._console import usage_error
from graspkit.run.inputs import BatchInput

WRITABLE = (".obj", ".ply", ".stl", ".off", ".glb")


def _outputs(item: BatchInput, out_dir: Path) -> list[Path]:
    suffix = item.path.suffix.lower() if item.path.suffix.lower() in WRITABLE else ".ply"
    return [item.output(out_dir, ".smooth" + suffix)]


def _mask_for(item: BatchInput, mask_dir: Path) -> Path:
    """The contact output of this input in ``mask_dir``: same relative path, suffix .contact.npz."""
    return mask_dir / item.rel.parent / (item.rel.stem + ".contact.npz")


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np
    import trimesh

    from graspkit.errors import InputError
    from graspkit.geometry.meshio import load_mesh, save_mesh
    from graspkit.geometry.smooth import TaubinConfig, displaced_mask, grow_mask, taubin_smooth
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    # Vertex order must survive (UVs, masks): no repair that merges or drops vertices.
    loaded = load_mesh(item.path, units=opts["units"], repair=False)
    mesh = loaded.require_mesh()
    mask = None
    inputs = [item.path]
    if opts["reference"]:
        ref = load_mesh(opts["reference"], units=opts["units"], repair=False).require_mesh()
        mask = displaced_mask(ref.vertices, mesh.vertices, opts["min_displacement"], opts["rings"], mesh)
        inputs.append(Path(opts["reference"]))
    elif opts["mask"] or opts["mask_dir"]:
        mask_file = Path(opts["mask"]) if opts["mask"] else _mask_for(item, Path(opts["mask_dir"]))
        if not mask_file.is_file():
            raise InputError(f"{mask_file}: no mask for {item.path} (expected beside the other outputs of `graspkit contact`)")
        opts = {**opts, "mask": mask_file}
        with np.load(opts["mask"]) as z:
            key = next((k for k in ("mask", "level0_penetrated") if k in z.files), None)
            if key is None:
                raise InputError(f"{opts['mask']}: has no 'mask' or 'level0_penetrated' array")
            mask = z[key].astype(bool)
        if mask.shape != (len(mesh.vertices),):
            raise InputError(f"{opts['mask']}: mask has {mask.shape[0]} entries, {item.path} has {len(mesh.vertices)} vertices")
        if opts["rings"]:
            mask = grow_mask(mask, mesh, opts["rings"])
        inputs.append(Path(opts["mask"]))
    cfg = TaubinConfig(lamb=opts["lamb"], mu=opts["mu"], iterations=opts["iterations"])
    res = taubin_smooth(mesh, cfg, mask)
    save_mesh(trimesh.Trimesh(res.vertices, mesh.faces, process=False), outputs[0])
    metrics = {
        "laplacian_before_mm": res.laplacian_before * 1000, "laplacian_after_mm": res.laplacian_after * 1000,
        "volume_before_cm3": None if res.volume_before is None else res.volume_before * 1e6,
        "volume_after_cm3": None if res.volume_after is None else res.volume_after * 1e6, "n_smoothed": res.n_smoothed,
    }
    write_sidecar(outputs[0], inputs, config=cfg, wall_time_s=time.perf_counter() - t0, command=opts["command"],
                 extra={"metrics": metrics, "input_units": [loaded.units_record()], "output_units": "m"})
    return metrics


def command(
    inputs: c.Inputs,
    lamb: Annotated[float, typer.Option("--lambda", help="Shrink step, 0 < lambda < 1.")] = 0.5,
    mu: Annotated[float, typer.Option("--mu", help="Size of the inflate step (applied as -mu), mu > lambda.")] = 0.53,
    iterations: Annotated[int, typer.Option("--iterations", "-n", help="lambda/mu pairs.", min=0)] = 10,
    reference: Annotated[Optional[str], typer.Option("--reference", help="Rest mesh (same vertex order): smooth only the displaced region.")] = None,
    mask: Annotated[Optional[str], typer.Option("--mask", help=".npz with a boolean 'mask' (or a .contact.npz): smooth only these vertices.")] = None,
    mask_dir: Annotated[Optional[str], typer.Option("--mask-dir", help="Folder of `graspkit contact` outputs: each input uses its own NAME.contact.npz.")] = None,
    min_displacement: Annotated[float, typer.Option("--min-displacement", help="With --reference: displaced means moved more than this, metres.")] = 1e-4,
    rings: Annotated[int, typer.Option("--rings", help="Grow the region by this many rings of neighbours.", min=0)] = 2,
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
    """Taubin-smooth each mesh (vertex order kept): MESH -> OUT/MESH.smooth.EXT; reports the Laplacian objective and volume before/after."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    if sum(x is not None for x in (reference, mask, mask_dir)) > 1:
        raise usage_error("give one of --reference, --mask, --mask-dir")
    if mask_dir and not Path(mask_dir).is_dir():
        raise usage_error(f"{mask_dir}: no such folder")
    for p in (reference, mask):
        if p and not Path(p).is_file():
            raise usage_error(f"{p}: no such file")
    code = run_batch(
        "smooth", inputs, MESH_SUFFIXES, lambda it: _outputs(it, out_dir), _worker,
        {"units": units.value, "lamb": lamb, "mu": mu, "iterations": iterations, "reference": reference, "mask": mask, "mask_dir": mask_dir,
         "min_displacement": min_displacement, "rings": rings},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
