"""cache
=====

Where graspkit keeps what it can rebuild (training-object point clouds, V-HACD decompositions): ``$GRASPKIT_CACHE_DIR``,
by default ``~/.cache/graspkit``. Never a user's output folder.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir(sub: str | None = None) -> Path:
    """The cache folder (created), or its sub-folder ``sub``."""
    root = Path(os.environ.get("GRASPKIT_CACHE_DIR") or Path.home() / ".cache" / "graspkit")
    path = root / sub if sub else root
    path.mkdir(parents=True, exist_ok=True)
    return path
