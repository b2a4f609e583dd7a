"""The stop signals of graspkit's commands: which one came, for the batch runner to look at between items."""

from __future__ import annotations

import os

#: The signal that stopped this command (SIGINT or SIGTERM), None while it runs; "entry": set by ``entry``; "count":
#: how many stop signals came; "reported": the batch has told the user what it kept. A batch looks at "sig" between
#: items: C code running when the signal came (an extension module's import) may swallow the KeyboardInterrupt the
#: handler raises ("Exception ignored ..."), and the run must stop all the same.
STOP: dict = {"sig": None, "entry": False, "count": 0, "reported": False}

#: Stop signals after which the command leaves at once, without its clean-up (a user who keeps pressing Ctrl-C).
LEAVE_AFTER = 3


def stop_code() -> int:
    """The exit code of a command stopped by ``STOP["sig"]``: 143 for SIGTERM, else 130 (SIGINT)."""
    import signal

    return 143 if STOP["sig"] == signal.SIGTERM else 130


def _count_stop(signum) -> bool:
    """Count a stop signal, remember the first; whether this is the first. The ``LEAVE_AFTER``-th leaves at once."""
    STOP["count"] = STOP.get("count", 0) + 1
    if STOP["sig"] is None:
        STOP["sig"] = signum
        return True
    if STOP["count"] >= LEAVE_AFTER:
        os._exit(stop_code())
    return False


def on_stop_signal(signum, frame) -> None:
    """SIGINT/SIGTERM handler of graspkit's commands. The first stop signal is remembered and interrupts (raises
    KeyboardInterrupt); later ones are only counted, so a second Ctrl-C cannot break the clean-up the first began
    (stopping workers, removing half-written items, writing the summary); the third leaves at once."""
    if _count_stop(signum):
        raise KeyboardInterrupt


def on_late_signal(signum, frame) -> None:
    """The handler while a batch cleans up and writes its summary: a stop signal is remembered and counted, never
    raised (the third leaves at once, as ``on_stop_signal``)."""
    _count_stop(signum)


def worker_signals(parent: int) -> None:
    """A ``--jobs`` worker process's signals: it ignores SIGINT (a Ctrl-C reaches the whole process group; the parent
    stops the workers itself), dies on SIGTERM (the parent's stop), and on Linux is sent SIGTERM when its parent dies
    (SIGKILL, a crash), so no worker outlives its run. ``parent``: the parent's pid."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if os.uname().sysname == "Linux":
        import ctypes

        pr_set_pdeathsig = 1
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(pr_set_pdeathsig, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl in this libc: the parent's own stop still ends the workers
            return
        if os.getppid() != parent:  # the parent died before the request took effect
            os._exit(143)
