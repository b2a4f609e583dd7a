"""graspkit info: summarise meshes, graspkit .npz files and provenance sidecars."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer

from graspkit.cli._console import err_console


def command(
    files: Annotated[list[str], typer.Argument(help="Files, folders (recursive) or globs to describe.", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON on stdout.")] = False,
) -> None:
    """Describe any graspkit file: schema and arrays of an .npz, geometry of a mesh, the record of a .prov.json."""
    from rich.table import Table

    from graspkit.errors import GraspkitError
    from graspkit.geometry.meshio import MESH_SUFFIXES
    from graspkit.io.info import describe
    from graspkit.run.inputs import collect_inputs

    results, failed = [], 0
    paths = []
    for f in files:  # each spec on its own, so one that matches nothing is reported and the rest still described
        try:
            paths += [str(i.path) for i in collect_inputs([f], (*MESH_SUFFIXES, ".npz", ".json"))]
        except GraspkitError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            failed += 1
    paths = list(dict.fromkeys(paths))  # a file named twice (or found again in a folder) is described once
    for f in paths:
        try:
            results.append(describe(f))
        except GraspkitError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            failed += 1
        except Exception as exc:  # noqa: BLE001 - one unreadable file must not hide the others' answers
            err_console.print(f"[bold red]error:[/] {f}: could not be read ({type(exc).__name__}: {exc})")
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
