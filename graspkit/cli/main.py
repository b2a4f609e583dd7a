"""The ``graspkit`` command: one thin module per subcommand, imported when that command runs (``LazyGroup``). Importing
this module loads no torch, open3d or pxr, and none of the subcommands' modules."""

from __future__ import annotations

from typing import Annotated

import click
import typer

from graspkit import __version__
from graspkit.cli._groups import FlagGroup

#: The subcommands: name -> (module under ``graspkit.cli``, the first line of its help). A command's module is
#: imported when the command runs or shows its own help, so ``graspkit --help`` imports none of them (a test keeps
#: these lines equal to the modules' own help).
COMMANDS = {
    "voxelize": ("voxelize", "Build the voxel hierarchy of each mesh (Mesh UFormer input): MESH -> OUT/MESH.voxels.npz."),
    "contact": ("contact", "Quantify how HAND penetrates each OBJECT: OUT/OBJ.contact.npz (per-vertex depths and masks, every level) and "
                           "OUT/OBJ.contact.ply (coloured by depth)."),
    "smooth": ("smooth", "Taubin-smooth each mesh (vertex order kept): MESH -> OUT/MESH.smooth.EXT; reports the Laplacian objective and volume "
                         "before/after."),
    "deform": ("deform", "Deform each OBJECT where HAND presses into it: OUT/NAME.deformed.EXT (same vertex order and faces as the input)."),
    "render": ("render", "Render each mesh (with --hand meshes) to OUT/MESH.png, views tiled left to right; works without a display (OSMesa)."),
    "export": ("export", "Export each OBJECT with its hands: OUT/OBJECT.usda, OUT/OBJECT.glb, ... (metres)."),
    "hand": ("hand", "Write posed hands: each grasp file -> OUT/NAME.hand.FMT (one file per grasp), each --grasp NAME -> OUT/NAME.FMT."),
    "eval": ("eval", "Evaluate grasps on --object: OUT/NAME.eval.json per input, OUT/eval_grasps.csv and OUT/eval_summary.json for the run."),
    "eval-deform": ("eval_deform", "Contact distance, non-contact Chamfer, Laplacian objective, contact ratio and residual penetration of each "
                                   "deformed mesh."),
    "synth": ("synth", "Synthesize grasps on each object: make -n candidates (closing or optimisation), validate (penetration, contact, physics), "
                       "write OUT/NAME.grasps.json."),
    "sample": ("sample", "Sample -n grasps on each object, write OUT/NAME.grasps.json."),
    "synth-dataset": ("synth_dataset", "Synthesize grasps shard by shard; rerun the same command to resume (finished shards are kept, none is redone)."),
    "synth-deform": ("synth_deform", "Press the bundled hand into soft objects and solve each press with the Neo-Hookean FEM; rerun to resume (no shard "
                                     "is redone)."),
    "train": ("train", "Train the learned models on graspkit's datasets (seeded, resumable: rerun the same command to resume)."),
    "report": ("report", "Write OUT_DIR/report.html: every asset with its status, metrics, preview and a 3D view; failures first."),
    "info": ("info", "Describe any graspkit file: schema and arrays of an .npz, geometry of a mesh, the record of a .prov.json."),
    "doctor": ("doctor", "Report versions, whether open3d, pybullet, USD and the headless renderer work, and where assets are looked for."),
}


#: ``graspkit --help``'s panels, in this order, and the subcommands each groups.
PANELS = {
    "Grasps": ("sample", "synth", "hand", "eval"),
    "Deformation": ("deform", "eval-deform"),
    "Geometry": ("voxelize", "contact", "smooth"),
    "Output": ("export", "render", "report", "info", "doctor"),
    "Data and training": ("synth-dataset", "synth-deform", "train"),
}
PANEL_OF = {name: panel for panel, names in PANELS.items() for name in names}


def load_command(name: str) -> click.Command:
    """The click command of subcommand ``name`` (its module imported now)."""
    import importlib

    mod = importlib.import_module(f"graspkit.cli.{COMMANDS[name][0]}")
    if hasattr(mod, "app"):  # a Typer of its own (train grasp|deform)
        cmd = typer.main.get_command(mod.app)
    else:
        sub = typer.Typer(pretty_exceptions_enable=False, add_completion=False)
        sub.command(name)(mod.command)
        cmd = typer.main.get_command(sub)
    cmd.name = name
    return cmd


class LazyGroup(FlagGroup):
    """The top-level group: lists the subcommands from ``COMMANDS`` and imports one only to run it (or show its
    help). Why not Typer's registration: registering a command imports its module, and importing all of them made
    ``graspkit --help`` take 0.5 s of CPU (their rich and concurrency imports), not the 0.2 s of Typer itself."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [name for names in PANELS.values() for name in names]

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        help_line = COMMANDS[name][1]
        cmd = click.Command(name, help=help_line, short_help=help_line)  # a listing entry; resolve_command runs the real one
        cmd.rich_help_panel = PANEL_OF[name]  # the panel Typer's help lists it in
        return cmd

    def resolve_command(self, ctx: click.Context, args: list[str]):
        if args and args[0] in COMMANDS:
            return args[0], load_command(args[0]), args[1:]
        return super().resolve_command(ctx, args)


app = typer.Typer(
    cls=LazyGroup,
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
    from graspkit.cli._console import setup_logging

    setup_logging(quiet=quiet, verbose=verbose)


def run() -> None:
    """Run the CLI (``graspkit.cli.entry`` is the console script: it also handles an interrupt during start-up).

    Batch commands report each item's failure themselves; what escapes a command ends it here with one line and exit 1:
    a graspkit error as its message, anything else as an internal error, which is a bug (its traceback with --verbose).
    """
    import logging
    import sys

    from graspkit.errors import BUG_REPORT, GraspkitError

    try:
        app()
    except GraspkitError as exc:
        sys.stderr.write(f"error: {exc}\n")
        raise SystemExit(1) from None
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line that says it is a bug, never a bare traceback
        log = logging.getLogger("graspkit")
        log.debug("internal error", exc_info=True)
        sys.stderr.write(f"error: internal error {type(exc).__name__}: {exc} ({BUG_REPORT})\n")
        raise SystemExit(1) from None
