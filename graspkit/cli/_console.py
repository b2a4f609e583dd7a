"""The command line's console: one-line usage errors and the log on stderr (stdout stays for data)."""

from __future__ import annotations

import logging
import sys

import typer
from rich.console import Console

# one-line messages stay one line in a log file or a pipe (rich wraps at 80 columns when stderr is not a terminal)
err_console = Console(stderr=True, soft_wrap=not sys.stderr.isatty())


def usage_error(message: str) -> typer.Exit:
    """Print a one-line usage error and return the Exit(2) to raise."""
    err_console.print(f"[bold red]error:[/] {message}")
    return typer.Exit(code=2)


def setup_logging(quiet: bool, verbose: bool = False) -> None:
    """graspkit's log through rich on stderr: warnings (errors only with ``quiet``, everything with ``verbose``)."""
    from rich.logging import RichHandler

    level = logging.DEBUG if verbose else (logging.ERROR if quiet else logging.WARNING)
    root = logging.getLogger("graspkit")
    root.handlers[:] = [RichHandler(console=err_console, show_time=False, show_path=False)]
    root.setLevel(level)
    root.propagate = False
    # trimesh logs what it skips (a texture image it cannot find: "unable to load image!" with a traceback) while the
    # geometry, all graspkit reads, loads fine; shown with --verbose only
    tm = logging.getLogger("trimesh")
    tm.handlers[:] = [RichHandler(console=err_console, show_time=False, show_path=False)] if verbose else [logging.NullHandler()]
    tm.setLevel(logging.DEBUG if verbose else logging.CRITICAL)
    tm.propagate = False
