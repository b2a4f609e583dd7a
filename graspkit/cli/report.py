"""graspkit report: a browsable page of a batch run's output folder (OUT_DIR/report.html, offline)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli._console import err_console


def command(
    out_dir: Annotated[Path, typer.Argument(help="The output folder of a graspkit run (with its summary.json files).", show_default=False)],
    title: Annotated[Optional[str], typer.Option("--title", help="The page's title (default: the folder's name).")] = None,
) -> None:
    """Write OUT_DIR/report.html: every asset with its status, metrics, preview and a 3D view; failures first.
    Open it from the folder in any browser (no network, no server)."""
    from graspkit.errors import GraspkitError
    from graspkit.io.report import write_report

    try:
        page = write_report(out_dir, title)
    except GraspkitError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", soft_wrap=True)
        raise typer.Exit(1) from None
    typer.echo(str(page))
