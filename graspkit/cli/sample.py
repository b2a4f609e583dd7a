"""graspkit sample: N grasps per object, each validated (``graspkit synth --want N``, by grasp count instead of candidates)."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._batch import run_batch, usage_error
from graspkit.cli.synth import SUFFIX, _worker


def command(
    inputs: c.Inputs,
    n: Annotated[int, typer.Option("-n", help="Validated grasps wanted per object.", min=1)] = 20,
    method: Annotated[str, typer.Option("--method", help="close: opposed placement, approach and closing (fast); optimize: the energy optimiser.")] = "close",
    batch: Annotated[int, typer.Option("--batch", help="Candidates per round.", min=1)] = 24,
    max_rounds: Annotated[int, typer.Option("--max-rounds", help="The most rounds per object (fewer than -n grasps are written when they run out; an object with nothing validated after 10 rounds is given up).", min=1)] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first round (round r uses seed + r).")] = 0,
    iterations: Annotated[int, typer.Option("--iterations", help="Optimiser iterations (--method optimize).", min=1)] = 300,
    grasp_types: Annotated[Optional[list[str]], typer.Option("--type", help="Grasp types to draw (default: chosen from the object's size); repeat.")] = None,
    no_hold: Annotated[bool, typer.Option("--no-hold", help="Accept without the six-direction strict hold test.")] = False,
    meshes: Annotated[bool, typer.Option("--meshes", help="Also write a PLY hand mesh per grasp.")] = False,
    units: c.Units = c.UnitsChoice.auto,
    out_dir: c.OutDir = c.DEFAULT_OUT,
    force: c.Force = False,
    skip_existing: c.SkipExisting = False,
    jobs: c.Jobs = 1,
    quiet: c.Quiet = False,
    as_json: c.AsJson = False,
) -> None:
    """Sample -n validated grasps on each object (synthesis in rounds of --batch candidates), write OUT/NAME.grasps.json.

    The learned sampler of the paper is not part of this release; until it is, sampling is synthesis: every written
    grasp passed penetration, contact and the six-direction hold test."""
    from graspkit.meshio import MESH_SUFFIXES
    from graspkit.synth import METHODS
    from graspkit.synth.optimize import TYPE_CONTACTS

    bad = [t for t in grasp_types or [] if t not in TYPE_CONTACTS]
    if bad:
        raise usage_error(f"unknown --type {', '.join(bad)}; use {', '.join(TYPE_CONTACTS)}")
    if method not in METHODS:
        raise usage_error(f"--method {method!r}: use {' or '.join(METHODS)}")
    config = {"method": method, "iterations": iterations, "require_hold": not no_hold, "grasp_types": tuple(grasp_types) if grasp_types else None}
    code = run_batch("sample", inputs, MESH_SUFFIXES, lambda it: [it.output(out_dir, SUFFIX)], _worker,
                     {"units": units.value, "n": batch, "want": n, "max_rounds": max_rounds, "seed": seed, "config": config, "keep_failed": False,
                      "meshes": meshes, "cache_dir": str(out_dir / ".cache")},
                     **c.batch_kwargs(out_dir, force, skip_existing, jobs, quiet, as_json))
    raise typer.Exit(code)
