"""Options shared by every batch subcommand (Annotated types, so each command declares them in one line)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

#: Grasp files (61-D parameters, graspkit.hand.params) by suffix.
GRASP_SUFFIXES = (".json", ".npz")

BATCH = "Batch"


def choices(name: str, values: tuple[str, ...]) -> type[Enum]:
    """A str Enum of an option's choices (Typer lists them in --help and refuses anything else); members are named
    by their values, "-" as "_"."""
    return Enum(name, {v.replace("-", "_"): v for v in values}, type=str)


UnitsChoice = choices("UnitsChoice", ("auto", "m", "cm", "mm"))
UpChoice = choices("UpChoice", ("none", "z", "y"))
AxisChoice = choices("AxisChoice", ("z", "y"))
SideChoice = choices("SideChoice", ("right", "left"))
ExecutorChoice = choices("ExecutorChoice", ("local", "ray"))
BonesChoice = choices("BonesChoice", ("mano", "blender", "unreal", "unity"))  # graspkit.io.rig.BONE_STYLES (a test checks)


Inputs = Annotated[list[str], typer.Argument(help="Files, folders (searched recursively) or globs.", show_default=False, metavar="INPUTS...")]
OutDir = Annotated[Path, typer.Option("--out-dir", "-o", help="Folder for outputs and summary.json.", metavar="DIR", rich_help_panel=BATCH)]
Force = Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.", rich_help_panel=BATCH)]
SkipExisting = Annotated[bool, typer.Option("--skip-existing", help="Skip inputs whose outputs all exist (resume).", rich_help_panel=BATCH)]
Jobs = Annotated[int, typer.Option("--jobs", "-j", help="Worker processes.", min=1, metavar="N", rich_help_panel=BATCH)]
Threads = Annotated[int, typer.Option("--threads", help="Threads per worker (0: the cores split between --jobs).", min=0, metavar="N",
                                      rich_help_panel=BATCH)]
Executor = Annotated[ExecutorChoice, typer.Option("--executor", help="local: --jobs processes here; ray: a Ray task per file (graspkit\\[cluster]; "
                                                 "a local Ray cluster unless --address).", case_sensitive=False, rich_help_panel=BATCH)]
Address = Annotated[Optional[str], typer.Option("--address", help="With --executor ray: the cluster's head (ray://HEAD:10001, auto).",
                                                metavar="HEAD", rich_help_panel=BATCH)]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or table.", rich_help_panel=BATCH)]
AsJson = Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.", rich_help_panel=BATCH)]
Bones = Annotated[BonesChoice, typer.Option("--bones", help="With --rig: bone names, each with the side: mano (wrist_r, index1_r), "
                                            "blender (hand.R, f_index.01.R), unreal (hand_r, index_01_r), unity (RightHand, "
                                            "RightHandIndexProximal).", case_sensitive=False)]
Units = Annotated[UnitsChoice, typer.Option("--units", help="Input units; auto: cm/mm by size.", case_sensitive=False)]
Up = Annotated[UpChoice, typer.Option("--up", help="Up axis: drop grasps from below.", case_sensitive=False)]
Side = Annotated[SideChoice, typer.Option("--side", help="Hand: left mirrors right.",
                                          case_sensitive=False)]
Axis = Annotated[AxisChoice, typer.Option("--up", help="Up axis of the data.", case_sensitive=False)]
Verbose = Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging, tracebacks of internal errors.")]

DEFAULT_OUT = Path("graspkit-out")


def value(choice) -> str:
    """The plain string of an option's Enum choice (or of a string), for the library and the provenance."""
    return choice.value if isinstance(choice, Enum) else choice


def batch_kwargs(out_dir: Path, force: bool, skip_existing: bool, jobs: int, quiet: bool, as_json: bool, executor: str = "local",
                 address: str | None = None, threads: int = 0) -> dict:
    """The batch keyword arguments of ``run_batch`` from the shared options."""
    return dict(out_dir=out_dir, force=force, skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json, executor=value(executor),
                address=address, threads=threads)
