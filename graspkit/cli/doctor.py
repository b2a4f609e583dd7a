"""graspkit doctor: versions and which optional parts work."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer


def command(as_json: Annotated[bool, typer.Option("--json", help="Print JSON on stdout.")] = False) -> None:
    """Report versions, whether open3d, pybullet, USD and the headless renderer work, and where assets are looked for."""
    from rich.console import Console
    from rich.table import Table

    from graspkit.io.doctor import run_checks

    facts, checks = run_checks()
    if as_json:
        sys.stdout.write(json.dumps({"facts": facts, "checks": [c.__dict__ for c in checks]}, indent=2) + "\n")
    else:
        console = Console()
        t = Table(title="graspkit doctor", show_header=False)
        for k, v in facts.items():
            t.add_row(k, str(v))
        console.print(t)
        c = Table(title="optional parts")
        c.add_column("part")
        c.add_column("works")
        c.add_column("detail", overflow="fold")
        for ch in checks:
            c.add_row(ch.name, "[green]yes[/]" if ch.ok else "[red]no[/]", ch.detail)
        console.print(c)
    raise typer.Exit(0 if all(ch.ok for ch in checks) else 1)
