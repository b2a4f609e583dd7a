"""The graspkit command line: one thin Typer module per subcommand over the library."""

from __future__ import annotations


def entry() -> None:
    """Console-script entry point (``graspkit``, ``python -m graspkit``). An interrupt while the command is still
    starting up (importing its modules) ends it with one line and exit 130, not a traceback; inside a batch the batch
    handles it (summary, finished outputs kept)."""
    import sys

    try:
        from graspkit.cli.main import run

        run()
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(130) from None
