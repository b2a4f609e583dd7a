"""Options shared by every batch subcommand (Annotated types, so each command declares them in one line)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

#: Grasp files (61-D parameters, graspkit.hand.params) by suffix.
GRASP_SUFFIXES = (".json", ".npz")

BATCH = "Batch"


class UnitsChoice(str, Enum):
    auto = "auto"
    m = "m"
    cm = "cm"
    mm = "mm"


Inputs = Annotated[list[str], typer.Argument(help="Files, folders (searched recursively) or globs.", show_default=False)]
OutDir = Annotated[Path, typer.Option("--out-dir", "-o", help="Folder for outputs and summary.json.", rich_help_panel=BATCH)]
Force = Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.", rich_help_panel=BATCH)]
SkipExisting = Annotated[bool, typer.Option("--skip-existing", help="Skip inputs whose outputs all exist (resume).", rich_help_panel=BATCH)]
Jobs = Annotated[int, typer.Option("--jobs", "-j", help="Worker processes.", min=1, rich_help_panel=BATCH)]
Executor = Annotated[str, typer.Option("--executor", help="local (processes on this machine, --jobs of them) or ray (one Ray task per "
                                      "file; needs graspkit[cluster]; a local Ray cluster of --jobs CPUs unless --address).", rich_help_panel=BATCH)]
Address = Annotated[Optional[str], typer.Option("--address", help="With --executor ray: the cluster's head (e.g. ray://HEAD:10001 or auto).",
                                                rich_help_panel=BATCH)]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or table.", rich_help_panel=BATCH)]
AsJson = Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout.", rich_help_panel=BATCH)]
Units = Annotated[UnitsChoice, typer.Option("--units", help="Units of the input files; auto converts cm/mm-sized assets.", case_sensitive=False)]
Verbose = Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging, tracebacks of internal errors.")]

DEFAULT_OUT = Path("graspkit-out")


def batch_kwargs(out_dir: Path, force: bool, skip_existing: bool, jobs: int, quiet: bool, as_json: bool, executor: str = "local",
                 address: str | None = None) -> dict:
    """The batch keyword arguments of ``run_batch`` from the shared options."""
    return dict(out_dir=out_dir, force=force, skip_existing=skip_existing, jobs=jobs, quiet=quiet, as_json=as_json, executor=executor, address=address)
