"""The stop signals of graspkit's commands: which one came, for the batch runner to look at between items."""

from __future__ import annotations

#: The signal that stopped this command (SIGINT or SIGTERM), None while it runs; "entry": set by ``entry``. A batch
#: looks at it between items: C code running when the signal came (an extension module's import) may swallow the
#: KeyboardInterrupt the handler raises ("Exception ignored ..."), and the run must stop all the same.
STOP: dict = {"sig": None, "entry": False}


def on_stop_signal(signum, frame) -> None:
    """SIGINT/SIGTERM handler of graspkit's commands: remember the signal, then interrupt."""
    STOP["sig"] = signum
    raise KeyboardInterrupt
