"""batch
=====

What every subcommand shares when it runs over many assets: turning files, folders and globs into a list of
inputs, naming outputs under ``--out-dir``, and deciding what an existing output means. The progress bar and
summary table live in the CLI (``graspkit.cli._batch``); this module does no terminal output.
"""

from __future__ import annotations

import glob
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from graspkit.errors import InputError


@dataclass
class BatchInput:
    """One input file of a batch and where its outputs go.

    Attributes
    ----------
    path : the input file.
    rel : the input's path relative to the folder or glob root it was found under (keeps outputs of
        ``a/mug.obj`` and ``b/mug.obj`` apart).
    error : why a folder scan found this entry but it cannot be read (a dangling link, a FIFO, an unreadable
        folder); the batch reports it as a failed item instead of dropping it.
    """

    path: Path
    rel: Path
    error: str = ""

    def output(self, out_dir: Path, suffix: str) -> Path:
        """Output path for this input: ``out_dir/rel_without_suffix + suffix`` (suffix like ``.voxels.npz``)."""
        return out_dir / self.rel.parent / (self.rel.stem + suffix)


@dataclass
class ItemResult:
    """What happened to one input: status is "ok", "failed" or "skipped"."""

    input: str
    status: str
    outputs: list[str] = field(default_factory=list)
    message: str = ""
    seconds: float = 0.0
    metrics: dict = field(default_factory=dict)


def _has_glob(s: str) -> bool:
    return any(c in s for c in "*?[")


def collect_inputs(specs: Sequence[str | os.PathLike], suffixes: Iterable[str], own: Callable[[Path], bool] | None = None) -> list[BatchInput]:
    """Expand files, folders (recursive) and globs into inputs whose suffix is in ``suffixes``.

    A file named explicitly is kept whatever its suffix (so that the loader reports an unsupported format as a
    per-file failure); files found in folders or by globs are filtered by suffix, and never include graspkit's own
    files (provenance sidecars, summaries, temporaries) or, with ``own``, the outputs of the command itself
    (``own(path)`` true: ``own_outputs``), so a rerun into its input folder does not take its outputs for inputs.
    Order is stable (sorted within each spec) and duplicates are dropped.

    Raises
    ------
    InputError : a spec matches nothing.
    """
    suffixes = tuple(s.lower() for s in suffixes)

    from graspkit.geometry.meshio import is_temporary  # here, not at the top: the CLI's start-up path stays free of numpy

    def wanted(q: Path) -> bool:
        # provenance sidecars, batch summaries and half-written temporaries are graspkit's own, never inputs
        name = q.name.lower()
        return (q.is_file() and q.suffix.lower() in suffixes and not name.endswith(".prov.json") and name != "summary.json"
                and not is_temporary(q) and not (own is not None and own(q)))

    out: list[BatchInput] = []
    seen: set[Path] = set()

    def add(p: Path, rel: Path, error: str = "") -> None:
        key = p.absolute() if error else p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(BatchInput(path=p, rel=rel, error=error))

    for spec in specs:
        s = os.fspath(spec)
        p = Path(s)
        if p.is_dir():
            found, problems = _scan_folder(p, wanted, suffixes)
            if not found and not problems:
                mine = " other than this command's own outputs" if own is not None and _any_own(p, own, suffixes) else ""
                raise InputError(f"{p}: folder holds no {'/'.join(suffixes)} files{mine}")
            for q in found:
                add(q, q.relative_to(p))
            for q, why in problems:
                add(q, q.relative_to(p), why)
        elif p.is_file():
            add(p, Path(p.name))
        elif _has_glob(s):
            matches = sorted(Path(m) for m in glob.glob(s, recursive=True))
            files = [m for m in matches if wanted(m)]
            if not files:
                mine = " other than this command's own outputs" if own is not None and any(m.is_file() and own(m) for m in matches) else ""
                raise InputError(f"{s}: the pattern matches no {'/'.join(suffixes)} files{mine}")
            for m in files:
                add(m, Path(m.name))
        else:
            raise InputError(f"{s}: no such file or folder")
    return out


def _any_own(root: Path, own: Callable[[Path], bool], suffixes: tuple) -> bool:
    return any(q.suffix.lower() in suffixes and q.is_file() and own(q) for q in root.rglob("*"))


def own_outputs(command: str, suffixes: Iterable[str], outputs_for: Callable[[BatchInput], list[Path]]) -> Callable[[Path], bool]:
    """Whether a file is an output of ``command``: its name ends as the command names its outputs (the compound part
    of the suffixes ``outputs_for`` gives an input of each of ``suffixes``: ``.smooth.obj``, ``.deformed.ply``, not a
    plain ``.glb``), or its provenance sidecar says ``command`` made it."""
    tails = set()
    for suf in suffixes:
        for o in outputs_for(BatchInput(path=Path("x" + suf), rel=Path("x" + suf))):
            tail = o.name[1:].lower()
            if tail.count(".") >= 2:
                tails.add(tail)

    def own(q: Path) -> bool:
        name = q.name.lower()
        if any(name.endswith(t) and len(name) > len(t) for t in tails):
            return True
        from graspkit.io.provenance import sidecar_path

        side = sidecar_path(q)
        if not side.is_file():
            return False
        try:
            import json

            made = json.loads(side.read_text()).get("command")
        except (OSError, ValueError, AttributeError):
            return False
        return isinstance(made, list) and len(made) > 1 and made[1] == command

    return own


def _scan_folder(root: Path, wanted, suffixes: tuple) -> tuple[list[Path], list[tuple[Path, str]]]:
    """(files, problems) under ``root``: the wanted files, and the entries a batch must not drop silently: names with a
    wanted suffix that are not readable regular files (dangling or looping links, FIFOs, sockets), and sub-folders that
    cannot be listed. Symlinked folders are not followed (a link loop cannot recurse)."""
    from graspkit.geometry.meshio import is_temporary

    found: list[Path] = []
    problems: list[tuple[Path, str]] = []

    def onerror(exc: OSError) -> None:
        problems.append((Path(exc.filename), f"{exc.filename}: folder cannot be read ({exc.strerror}); check its permissions"))

    for dirpath, dirnames, filenames in os.walk(root, onerror=onerror):
        d = Path(dirpath)
        dirnames.sort()
        for name in sorted(filenames) + sorted(n for n in dirnames if (d / n).is_symlink()):
            q = d / name
            if wanted(q):
                found.append(q)
            elif q.suffix.lower() in suffixes and not is_temporary(q) and not q.is_file():
                if q.is_symlink() and not q.exists():
                    why = "a symbolic link to nothing (dangling, or a loop)"
                elif q.is_dir():
                    continue
                else:
                    why = "not a regular file (a FIFO, socket or device)"
                problems.append((q, f"{q}: {why}; graspkit reads regular mesh files only"))
    return sorted(found), problems


def output_state(outputs: Sequence[Path], force: bool, skip_existing: bool) -> str:
    """Decide what to do with an item whose outputs may exist: "run", "skip", or "exists" (refuse).

    All outputs present and ``skip_existing`` -> "skip"; some present with ``skip_existing`` -> "run" (an interrupted
    multi-output item resumes: each output is written atomically, so the ones present are whole and are written
    again); any present without ``force`` or ``skip_existing`` -> "exists".
    """
    present = [o.exists() for o in outputs]
    if skip_existing and outputs and all(present):
        return "skip"
    if any(present) and not (force or skip_existing):
        return "exists"
    return "run"


#: A lock file with no pid in it yet younger than this, seconds, is being created by its holder (O_EXCL makes the
#: file, the pid follows): it is honoured; an older empty one is a crashed writer's and is taken over.
LOCK_BIRTH_S = 30.0


def acquire_output_lock(outputs: Sequence[Path], run: str = "") -> str | None:
    """Claim an item's outputs for this process with a lock file beside the first (``.NAME.lock``, holding
    ``PID HOSTTAG RUN``; created with O_EXCL, so two runs into one folder never write the same item at once).
    Returns None when claimed, else who holds it ("pid P", "pid P on another machine (host tag T)").

    Taken over: a lock of a dead process of this machine, and a lock of the same ``run`` (a Ray run's id: each of
    its items is one task, so its lock can only be left by an earlier attempt of that task, whose worker died, on
    whichever node). A lock of another machine's run is honoured: its pid cannot be checked from here."""
    from graspkit.geometry.meshio import _pid_alive, host_tag

    lock = lock_path(outputs)
    lock.parent.mkdir(parents=True, exist_ok=True)
    here = host_tag()
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pid, tag, holder, age = _lock_record(lock, here) or (0, here, "", LOCK_BIRTH_S)
            if not pid and age < LOCK_BIRTH_S:  # its holder created it and has not yet written its pid
                return "a run starting on it"
            if pid and not (run and holder == run):
                if tag != here:
                    return f"pid {pid} on another machine (host tag {tag}; if that run is gone, delete {lock})"
                if pid != os.getpid() and _pid_alive(pid):
                    return f"pid {pid}"
            try:
                lock.unlink()
            except FileNotFoundError:
                pass
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()} {here} {run}".strip())
        return None
    return "a run that keeps taking it"


def lock_path(outputs: Sequence[Path]) -> Path:
    first = Path(outputs[0])
    return first.with_name(f".{first.name}.lock")


def release_output_lock(outputs: Sequence[Path]) -> None:
    try:
        lock_path(outputs).unlink()
    except FileNotFoundError:
        pass


def release_stale_lock(outputs: Sequence[Path]) -> None:
    """Remove an item's output lock when its holder is this process or a dead process of this machine (a stopped
    worker's); a live holder's, one being created (``LOCK_BIRTH_S``), or another machine's, is left."""
    from graspkit.geometry.meshio import _pid_alive, host_tag

    lock, here = lock_path(outputs), host_tag()
    record = _lock_record(lock, here)
    if record is None:  # no lock (the item ended and released it), or an unreadable one: left as it is
        return
    pid, tag, _, age = record
    if not pid and age < LOCK_BIRTH_S:
        return
    if tag == here and (pid == os.getpid() or not pid or not _pid_alive(pid)):
        try:
            lock.unlink()
        except FileNotFoundError:
            pass


def _lock_record(lock: Path, here: str) -> tuple[int, str, str, float] | None:
    """(pid, host tag, run id, age in seconds) of a lock file ("PID HOSTTAG RUN"; an older graspkit wrote "PID"
    alone, on this machine: tag ``here``); pid 0 when none is written yet; None when it cannot be read."""
    try:
        fields = lock.read_text().split()
        age = time.time() - lock.stat().st_mtime
    except OSError:
        return None
    try:
        pid = int(fields[0]) if fields else 0
    except ValueError:
        pid = 0
    return pid, (fields[1] if len(fields) > 1 else here), (fields[2] if len(fields) > 2 else ""), age
