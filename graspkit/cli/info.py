"""graspkit info: summarise meshes, graspkit .npz files and provenance sidecars."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer

from graspkit.cli._batch import err_console


def command(
    files: Annotated[list[str], typer.Argument(help="Files to describe.", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON on stdout.")] = False,
) -> None:
    """Describe any graspkit file: schema and arrays of an .npz, geometry of a mesh, the record of a .prov.json."""
    from rich.table import Table

    from graspkit.errors import GraspkitError
    from graspkit.info import describe

    results, failed = [], 0
    for f in files:
        try:
            results.append(describe(f))
        except GraspkitError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            failed += 1
    if as_json:
        sys.stdout.write(json.dumps(results, indent=2) + "\n")
    else:
        from rich.console import Console

        console = Console()
        for r in results:
            table = Table(title=r["file"], show_header=False)
            for k, v in r.items():
                if k != "file":
                    table.add_row(k, json.dumps(v) if isinstance(v, (dict, list)) else str(v))
            console.print(table)
    raise typer.Exit(1 if failed else 0)
