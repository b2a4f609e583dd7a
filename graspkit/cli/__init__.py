"""The graspkit command line: one thin Typer module per subcommand over the library."""

from __future__ import annotations

from graspkit.cli._signals import STOP, on_stop_signal, stop_code


def entry() -> None:
    """Console-script entry point (``graspkit``, ``python -m graspkit``). An interrupt while the command is still
    starting up (importing its modules) ends it with one line and exit 130 (143 for SIGTERM), not a traceback or a run
    that goes on; inside a batch the batch handles it (summary, finished outputs kept)."""
    import signal
    import sys

    STOP.update(sig=None, entry=True, count=0, reported=False)
    signal.signal(signal.SIGINT, on_stop_signal)
    signal.signal(signal.SIGTERM, on_stop_signal)
    code = 0
    try:
        from graspkit.cli.main import run

        try:
            run()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except KeyboardInterrupt:
        code = -1
    if STOP["sig"] is not None or code == -1:
        if not STOP.get("reported"):  # a batch says it itself, with what it kept; Typer turns an interrupt into a silent 130
            sys.stderr.write("interrupted\n")
        code = stop_code()
        # an interrupt that C code swallowed ("Exception ignored ...") leaves CPython's unhandled-interrupt flag set,
        # and its normal exit would then kill the process with SIGINT (exit -2) whatever the code: leave directly
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    # a normal end: the exit handlers run (logging's flush, temporary folders' finalizers, Ray's), then the process
    # leaves without the interpreter's teardown of torch, open3d and their thread pools, which frees nothing a
    # finished command needs and took 0.6 s of a 5 s `graspkit sample` (measured). Every output is written and
    # closed by now (atomic renames).
    import atexit
    import os

    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
