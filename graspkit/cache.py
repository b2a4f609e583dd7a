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


def cache_dir(sub: str | None = None) -> Path:
    """The cache folder (created), or its sub-folder ``sub``; an ``InputError`` naming ``$GRASPKIT_CACHE_DIR`` when
    it cannot be made (under a file, not writable)."""
    root = Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "graspkit")
    path = root / sub if sub else root
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{path}: the cache folder cannot be made ({exc.strerror or exc}); set {CACHE_ENV} to a writable folder") from None
    if not os.access(path, os.W_OK):
        raise InputError(f"{path}: the cache folder is not writable; set {CACHE_ENV} to a writable folder")
    return path
