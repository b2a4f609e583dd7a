"""cache
=====

Where graspkit keeps what it can rebuild (training-object point clouds, V-HACD decompositions): ``$GRASPKIT_CACHE_DIR``,
by default ``~/.cache/graspkit``. Never a user's output folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from graspkit.errors import InputError

#: The environment variable naming the cache folder.
CACHE_ENV = "GRASPKIT_CACHE_DIR"


def folder_problem(path: Path) -> str | None:
    """Make the folder ``path`` (and its parents); None when it is then a writable folder, else what is wrong with it
    ("is a file, not a folder", "cannot be made (Not a directory)", "is not writable"), for an error message."""
    if path.exists() and not path.is_dir():
        return "is a file, not a folder"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"cannot be made ({exc.strerror or exc})"
    return None if os.access(path, os.W_OK) else "is not writable"


def cache_dir(sub: str | None = None) -> Path:
    """The cache folder (created), or its sub-folder ``sub``; an ``InputError`` naming ``$GRASPKIT_CACHE_DIR`` when
    it cannot be made (under a file, not writable)."""
    root = Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "graspkit")
    path = root / sub if sub else root
    problem = folder_problem(path)
    if problem:
        raise InputError(f"{path}: the cache folder {problem}; set {CACHE_ENV} to a writable folder")
    return path
