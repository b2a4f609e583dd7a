"""graspkit deform: press a hand into a soft object (the learned Mesh UFormer, Neo-Hookean FEM, Deformation Graph or surface ARAP)."""

from __future__ import annotations

import logging
import time
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch, split_objects_and_hand
from graspkit.cli._console import usage_error
from graspkit.run.inputs import BatchInput

WRITABLE = (".obj", ".ply", ".stl", ".off", ".glb")
log = logging.getLogger("graspkit")


class MethodChoice(str, Enum):
    uformer = "uformer"
    fem = "fem"
    graph = "graph"
    arap = "arap"


class AnchorChoice(str, Enum):
    far = "far"
    pull = "pull"


def _outputs(item: BatchInput, out_dir: Path) -> list[Path]:
    suffix = item.path.suffix.lower() if item.path.suffix.lower() in WRITABLE else ".ply"
    return [item.output(out_dir, ".deformed" + suffix)]


def _worker(item: BatchInput, outputs: list[Path], opts: dict) -> dict:
    import numpy as np
    import trimesh

    from graspkit.deform.api import DeformConfig, check_press, deform_object, fem_unconverged
    from graspkit.errors import InputError, ResultError
    from graspkit.geometry.meshio import load_mesh, save_mesh
    from graspkit.io.provenance import write_sidecar

    t0 = time.perf_counter()
    loaded = load_mesh(item.path, units=opts["units"], repair=False)  # vertex order kept
    obj = loaded.require_mesh()
    units = [loaded.units_record()]
    if Path(opts["hand"]).suffix.lower() in c.GRASP_SUFFIXES:  # a grasp file: pose the hand model
        from graspkit.hand import grasp_hand_mesh

        hv, hf = grasp_hand_mesh(opts["hand"], opts["grasp"], opts["hand_model"])
        hand = trimesh.Trimesh(hv, hf, process=False)
    else:
        loaded_hand = load_mesh(opts["hand"], units=opts["units"])
        hand = loaded_hand.require_mesh()
        units.append(loaded_hand.units_record())
    material = {"poisson": opts["poisson"], "anchor_fraction": opts["held"]}  # the FEM's, and what a conditioned learned model is told
    options = ({"young": opts["young"], "anchor": opts["anchor"], **material} if opts["method"] == "fem"
               else material if opts["method"] == "uformer" else {})
    cfg = DeformConfig(method=opts["method"], model=opts["model"], smooth=opts["smooth"], method_options=options)
    try:
        check_press(np.asarray(obj.vertices), np.asarray(obj.faces), np.asarray(hand.vertices), np.asarray(hand.faces))
    except InputError as exc:
        raise InputError(f"{item.path}: {exc}") from None
    res = deform_object(np.asarray(obj.vertices), np.asarray(obj.faces), np.asarray(hand.vertices), np.asarray(hand.faces), cfg)
    vertices = res.vertices
    unconverged = fem_unconverged(res, np.asarray(hand.vertices), np.asarray(hand.faces)) if opts["method"] == "fem" and res.n_constraints else []
    if unconverged and not opts["accept_unconverged"]:
        raise ResultError(f"{item.path}: the FEM did not converge: {'; '.join(unconverged)}; try a shallower press, a finer mesh, or "
                          "--accept-unconverged to write it marked as such")
    if unconverged:
        log.warning("%s: the FEM did not converge (%s); written as --accept-unconverged asks", item.path, "; ".join(unconverged))
    if res.n_constraints == 0:  # the hand does not reach the object
        if not opts["allow_no_contact"]:
            raise ResultError(f"{item.path}: the hand {opts['hand']} does not press into it (no vertex of the object is inside the hand); "
                              "move the hand onto the object, or pass --allow-no-contact to write the object as it is")
        vertices = np.asarray(obj.vertices, dtype=np.float64)
        log.warning("%s: the hand does not press into it; written as it is (--allow-no-contact)", item.path)
    save_mesh(trimesh.Trimesh(vertices, obj.faces, process=False), outputs[0])
    metrics = {"n_constraints": res.n_constraints, "contact_residual_mm": res.contact_residual_mm,
               "max_displacement_mm": res.max_displacement_mm if res.n_constraints else 0.0, "solve_s": res.seconds, **res.solver}
    if res.n_constraints == 0:
        metrics["no_contact"] = True
    if unconverged:
        metrics["unconverged"] = "; ".join(unconverged)
    write_sidecar(outputs[0], [item.path, opts["hand"]], config=cfg, wall_time_s=time.perf_counter() - t0, command=opts["command"],
                  extra={"metrics": metrics, "input_units": units, "output_units": "m"})
    return metrics


def command(
    inputs: Annotated[list[str], typer.Argument(help="Object meshes (files, folders, globs), then the HAND last: a mesh, or a grasp file (.json/.npz).", show_default=False)],
    method: Annotated[MethodChoice, typer.Option("--method", help="uformer: the learned Mesh UFormer (one forward pass, trained on FEM); fem: Neo-Hookean FEM (needs graspkit[datagen] for TetGen, AGPL); graph: Deformation Graph (Sumner 2007); arap: libigl surface ARAP.")] = MethodChoice.uformer,
    model: Annotated[str, typer.Option("--model", help="uformer: a shipped model's name or a .safetensors file of graspkit train deform.")] = "uformer",
    young: Annotated[float, typer.Option("--young", help="fem: Young's modulus, Pa (only scales forces under displacement loading).", min=1e-6)] = 5.0e4,
    poisson: Annotated[float, typer.Option("--poisson", help="fem, and a uformer model trained with --condition: Poisson's ratio (0.3 foam-like, 0.45 nearly incompressible).", min=0.0, max=0.499)] = 0.3,
    material: Annotated[Optional[str], typer.Option("--material", help="fem: 'E,NU' (Pa, Poisson ratio), e.g. 50e3,0.3; overrides --young/--poisson.")] = None,
    anchor: Annotated[AnchorChoice, typer.Option("--anchor", help="fem: pin rigid modes by holding the far side ('far') or a weak pull to rest ('pull').")] = "far",
    held: Annotated[float, typer.Option("--held", help="fem with --anchor far, and a uformer model trained with --condition: the share of the vertices, farthest from the contact, held still.", min=0.0, max=0.5)] = 0.1,
    grasp: Annotated[int, typer.Option("--grasp", help="HAND is a grasp file: which grasp.", min=0)] = 0,
    hand_model: Annotated[str, typer.Option("--hand-model", help="HAND is a grasp file: 'bundled' or 'mano:PATH'.")] = "bundled",
    smooth: Annotated[bool, typer.Option("--smooth", help="Taubin-smooth the displaced region afterwards.")] = False,
    accept_unconverged: Annotated[bool, typer.Option("--accept-unconverged", help="fem: write a press whose solve did not converge (marked in its metrics, with a warning) instead of failing the item.")] = False,
    allow_no_contact: Annotated[bool, typer.Option("--allow-no-contact", help="A hand that does not reach an object writes the object as it is (said so in its metrics), instead of failing the item.")] = False,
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
    """Deform each OBJECT where HAND presses into it: OUT/NAME.deformed.EXT (same vertex order and faces as the input)."""
    from graspkit.geometry.meshio import MESH_SUFFIXES

    objects, hand = split_objects_and_hand(inputs)
    if material is not None:
        try:
            young, poisson = (float(x) for x in material.split(","))
        except ValueError:
            raise usage_error(f"--material {material!r}: write E,NU, e.g. 50e3,0.3") from None
        if not (young > 0 and 0 <= poisson < 0.5):
            raise usage_error(f"--material {material!r}: need E > 0 and 0 <= NU < 0.5")
    code = run_batch("deform", objects, MESH_SUFFIXES, lambda it: _outputs(it, out_dir), _worker,
                     {"units": units.value, "hand": hand, "method": method.value, "model": model, "smooth": smooth, "young": young, "poisson": poisson, "grasp": grasp, "hand_model": hand_model,
                      "anchor": AnchorChoice(anchor).value, "held": held, "allow_no_contact": allow_no_contact, "accept_unconverged": accept_unconverged},
                     **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json, executor, address, threads=threads))
    raise typer.Exit(code)
