"""graspkit sample: N grasps per object, each validated (``graspkit synth --want N``, by grasp count instead of candidates)."""

from __future__ import annotations

from typing import Annotated

import typer

from graspkit.cli import _common as c
from graspkit.cli.synth import GraspTypes, Iterations, Meshes, Method, NoHold, run


def command(
    inputs: c.Inputs,
    n: Annotated[int, typer.Option("-n", help="Validated grasps wanted per object.", min=1)] = 20,
    method: Method = "close",
    batch: Annotated[int, typer.Option("--batch", help="Candidates per round.", min=1)] = 24,
    max_rounds: Annotated[int, typer.Option("--max-rounds", help="The most rounds per object (fewer than -n grasps are written when they run out; an object with nothing validated after 10 rounds is given up).", min=1)] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the first round (round r uses seed + r).")] = 0,
    iterations: Iterations = 300,
    grasp_types: GraspTypes = None,
    no_hold: NoHold = False,
    meshes: Meshes = False,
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
    raise typer.Exit(run("sample", inputs, n=batch, want=n, max_rounds=max_rounds, seed=seed, method=method, iterations=iterations, grasp_types=grasp_types,
                         no_hold=no_hold, keep_failed=False, meshes=meshes, units=units, out_dir=out_dir, force=force,
                         skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json))
