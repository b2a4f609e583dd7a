"""The ``graspkit`` command: registers one thin module per subcommand. Importing it loads no torch, open3d or pxr."""

from __future__ import annotations

from typing import Annotated

import typer

from graspkit import __version__
from graspkit.cli import (
    contact,
    deform,
    doctor,
    eval,
    eval_deform,
    export,
    hand,
    info,
    render,
    report,
    sample,
    smooth,
    synth,
    synth_dataset,
    synth_deform,
    train,
    voxelize,
)
from graspkit.cli._batch import setup_logging

app = typer.Typer(
    name="graspkit",
    help="Human hands for 3D assets: grasps for rigid objects, hand-induced deformation of soft ones. Offline, CPU.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"graspkit {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging (tracebacks of internal errors).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet-log", help="Only errors in the log.")] = False,
) -> None:
    """graspkit: run `graspkit COMMAND --help` for each pipeline."""
    setup_logging(quiet=quiet, verbose=verbose)


app.command("voxelize")(voxelize.command)
app.command("contact")(contact.command)
app.command("smooth")(smooth.command)
app.command("deform")(deform.command)
app.command("render")(render.command)
app.command("export")(export.command)
app.command("hand")(hand.command)
app.command("eval")(eval.command)
app.command("eval-deform")(eval_deform.command)
app.command("synth")(synth.command)
app.command("sample")(sample.command)
app.command("synth-dataset")(synth_dataset.command)
app.command("synth-deform")(synth_deform.command)
app.add_typer(train.app, name="train")
app.command("report")(report.command)
app.command("info")(info.command)
app.command("doctor")(doctor.command)


def run() -> None:
    """Run the CLI (``graspkit.cli.entry`` is the console script: it also handles an interrupt during start-up)."""
    app()
