"""graspkit contact: hand-object deformation quantification (DVQ-VAE-2 section IV.B) or the object-to-hand baseline."""

from __future__ import annotations

import time
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch, split_objects_and_hand
from graspkit.run.inputs import BatchInput


class MethodChoice(str, Enum):
    paper = "paper"
    object_to_hand = "object-to-hand"


def _stem(item: BatchInput) -> str:
    name = item.rel.name
    for suf in (".voxels.npz",):
        if name.endswith(suf):
            return name[: -len(suf)]
    return item.rel.stem


def _outputs(item: BatchInput, out_dir: Path) -> list[Path]:
    base = out_dir / item.rel.parent / _stem(item)
    return [base.with_name(base.name + ".contact.npz"), base.with_name(base.name + ".contact.ply")]


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np
    import trimesh

    from graspkit.geometry.contact import ContactConfig, depth_colors, quantify_contact
    from graspkit.geometry.meshio import load_mesh, save_mesh, save_npz_atomic
    from graspkit.geometry.solid import vertex_normals
    from graspkit.geometry.voxel import VoxelHierarchy
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    hand = load_mesh(opts["hand"], units=opts["units"]).require_mesh()
    hv, hf = np.asarray(hand.vertices), np.asarray(hand.faces)
    hn = vertex_normals(hv, hf)
    if item.path.name.endswith(".voxels.npz"):
        hier = VoxelHierarchy.load(item.path)
        levels = [(lv.vertices, lv.faces, lv.normals) for lv in hier.levels]
    else:
        mesh = load_mesh(item.path, units=opts["units"]).require_mesh()
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        levels = [(v, f, vertex_normals(v, f))]
    cfg = ContactConfig(method=opts["method"], contact_threshold=opts["threshold"])
    arrays: dict[str, np.ndarray] = {"schema": np.array("graspkit.contact"), "schema_version": np.array(1), "method": np.array(cfg.method), "n_levels": np.array(len(levels))}
    first = None
    for i, (v, _, n) in enumerate(levels):
        res = quantify_contact(v, n, hv, hf, hn, cfg)
        first = first or res
        arrays[f"level{i}_depth"] = res.depth
        arrays[f"level{i}_penetrated"] = res.penetrated
        arrays[f"level{i}_candidates"] = res.candidates
        arrays[f"level{i}_d_ij"] = res.d_ij
        arrays[f"level{i}_hand_contact"] = res.hand_contact
    save_npz_atomic(outputs[0], arrays)
    v, f, _ = levels[0]
    colored = trimesh.Trimesh(v, f, process=False)
    colored.visual.vertex_colors = depth_colors(first.depth, first.penetrated)
    save_mesh(colored, outputs[1])
    wall = time.perf_counter() - t0
    for o in outputs:
        write_sidecar(o, [item.path, opts["hand"]], config=cfg, wall_time_s=wall, command=opts["command"])
    return first.summary()


def command(
    inputs: Annotated[list[str], typer.Argument(help="Object meshes or .voxels.npz hierarchies (files, folders, globs), then the HAND mesh last.", show_default=False)],
    method: Annotated[MethodChoice, typer.Option("--method", help="paper: two-sided normal test + ray depth; object-to-hand: distance map baseline.")] = MethodChoice.paper,
    threshold: Annotated[float, typer.Option("--threshold", help="object-to-hand contact distance, metres.")] = 0.005,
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
    """Quantify how HAND penetrates each OBJECT: OUT/OBJ.contact.npz (per-vertex depths and masks, every level) and OUT/OBJ.contact.ply (coloured by depth)."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    objects, hand = split_objects_and_hand(inputs)
    code = run_batch(
        "contact", objects, (*MESH_SUFFIXES, ".npz"), lambda it: _outputs(it, out_dir), _worker,
        {"units": units.value, "hand": hand, "method": method.value, "threshold": threshold},
        **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads),
    )
    raise typer.Exit(code)
