"""graspkit voxelize: the voxel hierarchy {0, O/16, O/8} with KD-tree mappings, as a versioned .npz."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch
from graspkit.run.inputs import BatchInput

SUFFIX = ".voxels.npz"


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    from graspkit.geometry.meshio import load_mesh
    from graspkit.geometry.voxel import HierarchyConfig, build_hierarchy
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    mesh = load_mesh(item.path, units=opts["units"]).require_mesh()
    cfg = HierarchyConfig(fractions=tuple(opts["fractions"]))
    hier = build_hierarchy(mesh, cfg)
    hier.save(outputs[0])
    write_sidecar(outputs[0], [item.path], config=cfg, wall_time_s=time.perf_counter() - t0, command=opts["command"])
    return {"object_size_m": hier.object_size, "vertices": "/".join(str(len(lv.vertices)) for lv in hier.levels)}


def command(
    inputs: c.Inputs,
    fractions: Annotated[list[float], typer.Option("--fraction", help="Voxel size as a fraction of the object size O (largest extent); repeat. Default 0, 1/16, 1/8.")] = [0.0, 0.0625, 0.125],  # noqa: B006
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
    """Build the voxel hierarchy of each mesh (Mesh UFormer input): MESH -> OUT/MESH.voxels.npz."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    code = run_batch(
        "voxelize", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, SUFFIX)], _worker,
        {"units": units.value, "fractions": list(fractions)}, **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
