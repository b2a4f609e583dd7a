"""graspkit eval-deform: the deformation metrics (docs/metrics.md) of deformed meshes, side by side."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli._console import err_console, usage_error


def command(
    deformed: Annotated[Optional[list[str]], typer.Argument(help="Deformed meshes (same vertex order as --rest); the rest mesh itself is the 'no deformation' row.", show_default=False)] = None,
    rest: Annotated[Optional[str], typer.Option("--rest", help="The undeformed object.", show_default=False)] = None,
    hand: Annotated[Optional[str], typer.Option("--hand", help="The hand mesh that pressed it.", show_default=False)] = None,
    dataset: Annotated[Optional[Path], typer.Option("--dataset", help="A synth-deform dataset: press its held-back pairs with every method and compare with the FEM ground truth.", show_default=False)] = None,
    pairs: Annotated[int, typer.Option("--pairs", help="--dataset: how many held-back pairs.", min=1)] = 20,
    methods: Annotated[str, typer.Option("--methods", help="--dataset: comma-separated methods (uformer, fem, graph, arap) or LABEL=WEIGHTS.safetensors for a model of one's own.")] = "uformer,graph,arap",
    gt: Annotated[Optional[str], typer.Option("--gt", help="Ground-truth deformed mesh (e.g. FEM), for per-vertex errors.")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Write the table as JSON here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON on stdout.")] = False,
) -> None:
    """Contact distance, non-contact Chamfer, Laplacian objective, contact ratio and residual penetration of each deformed mesh."""
    from rich.table import Table

    from graspkit.errors import GraspkitError
    from graspkit.geometry.meshio import load_mesh, write_bytes_atomic
    from graspkit.metrics.deformation import deformation_metrics

    if dataset is not None:
        if deformed or rest or hand:
            raise usage_error("--dataset replaces DEFORMED, --rest and --hand: give one or the other")
        _dataset_table(dataset, pairs, tuple(m.strip() for m in methods.split(",") if m.strip()), out, as_json)
        return
    if not deformed or rest is None or hand is None:
        raise usage_error("give DEFORMED meshes with --rest and --hand, or --dataset DIR")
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


def _dataset_table(dataset: Path, pairs: int, methods: tuple, out: Optional[Path], as_json: bool) -> None:
    from rich.progress import Progress
    from rich.table import Table

    from graspkit.deform.evaluate import evaluate_dataset, result_json
    from graspkit.errors import GraspkitError
    from graspkit.geometry.meshio import write_bytes_atomic

    try:
        with Progress(console=err_console, disable=as_json) as progress:
            task = progress.add_task("eval-deform", total=pairs)
            res = evaluate_dataset(dataset, pairs, methods, progress=lambda: progress.update(task, advance=1))
    except GraspkitError as exc:
        raise usage_error(str(exc)) from None
    text = result_json(res) + "\n"
    if out:
        write_bytes_atomic(out, text.encode())
    if as_json:
        sys.stdout.write(text)
        raise typer.Exit(0)
    names = list(res.per_method)
    t = Table(title=f"graspkit eval-deform: {len(res.pairs)} held-back pairs of {dataset} (mean; mm, %)")
    t.add_column("metric")
    for n in names:
        t.add_column("fem (ground truth)" if n == "fem" else ("no deformation" if n == "none" else n), justify="right")
    keys = [k for k in ("contact_distance_mm", "chamfer_noncontact_mm", "laplacian_mm", "contact_ratio_pct", "penetration_max_mm",
                        "penetration_mean_mm", "gt_error_mean_mm", "gt_error_max_mm") if any(k in res.per_method[n] for n in names)]
    for k in keys:
        t.add_row(k, *["n/a" if res.per_method[n].get(k) is None else f"{res.per_method[n][k]:.3g}" for n in names])
    t.add_row("seconds per press", *[f"{res.seconds[n]:.2f}" if n in res.seconds else "-" for n in names])
    err_console.print(t)
    raise typer.Exit(0)
