"""graspkit eval-deform: the deformation metrics (docs/metrics.md) of deformed meshes, side by side."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli._batch import err_console, usage_error


def command(
    deformed: Annotated[list[str], typer.Argument(help="Deformed meshes (same vertex order as --rest); the rest mesh itself is the 'no deformation' row.", show_default=False)],
    rest: Annotated[str, typer.Option("--rest", help="The undeformed object.", show_default=False)],
    hand: Annotated[str, typer.Option("--hand", help="The hand mesh that pressed it.", show_default=False)],
    gt: Annotated[Optional[str], typer.Option("--gt", help="Ground-truth deformed mesh (e.g. FEM), for per-vertex errors.")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Write the table as JSON here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON on stdout.")] = False,
) -> None:
    """Contact distance, non-contact Chamfer, Laplacian objective, contact ratio and residual penetration of each deformed mesh."""
    from rich.table import Table

    from graspkit.errors import GraspkitError
    from graspkit.meshio import load_mesh, write_bytes_atomic
    from graspkit.metrics.deformation import deformation_metrics

    try:
        r = load_mesh(rest, repair=False).require_mesh()
        h = load_mesh(hand).require_mesh()
        g = load_mesh(gt, repair=False).require_mesh().vertices if gt else None
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    rows, failed = {}, 0
    for d in deformed:
        try:
            m = load_mesh(d, repair=False).require_mesh()
            rows[d] = deformation_metrics(r.vertices, r.faces, m.vertices, h.vertices, h.faces, g)
        except GraspkitError as exc:
            err_console.print(f"[bold red]error:[/] {exc}")
            failed += 1
    if out:
        write_bytes_atomic(out, (json.dumps(rows, indent=2) + "\n").encode())
    if as_json:
        sys.stdout.write(json.dumps(rows, indent=2) + "\n")
    else:
        keys = sorted({k for v in rows.values() for k in v})
        t = Table(title="graspkit eval-deform (mm, %)")
        t.add_column("metric")
        for d in rows:
            t.add_column("/".join(Path(d).parts[-2:]), justify="right", overflow="fold")
        for k in keys:
            t.add_row(k, *["n/a" if rows[d].get(k) is None else f"{rows[d][k]:.3g}" for d in rows])
        err_console.print(t)
    raise typer.Exit(1 if failed else 0)
