"""provenance
==========

The sidecar written beside every output (``<output>.prov.json``): graspkit version, command line, the
sha256 of every input, the seed, the configuration and the wall time, so that any file can be traced
back and rebuilt.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

from graspkit import __version__
from graspkit.geometry.meshio import write_bytes_atomic

SIDECAR_SUFFIX = ".prov.json"


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def sidecar_path(output: str | os.PathLike) -> Path:
    """The sidecar path of an output file: ``mug.voxels.npz`` -> ``mug.voxels.npz.prov.json``."""
    output = Path(output)
    return output.with_name(output.name + SIDECAR_SUFFIX)


def recorded_inputs(output: str | os.PathLike) -> list[dict] | None:
    """The inputs ({"path", "sha256"}) the sidecar of ``output`` records, or None without a readable sidecar."""
    try:
        record = json.loads(sidecar_path(output).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    inputs = record.get("inputs") if isinstance(record, dict) else None
    if not isinstance(inputs, list):
        return None
    return [i for i in inputs if isinstance(i, dict) and isinstance(i.get("sha256"), str)]


def _jsonable(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {k: _jsonable(v) for k, v in dataclasses.asdict(value).items()}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "tolist"):
        return value.tolist()
    return str(value)


def write_sidecar(
    output: str | os.PathLike,
    inputs: list[str | os.PathLike],
    config: Any = None,
    seed: int | None = None,
    wall_time_s: float | None = None,
    command: list[str] | None = None,
    extra: dict | None = None,
) -> Path:
    """Write the provenance sidecar of ``output`` atomically and return its path."""
    record = {
        "graspkit_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": command if command is not None else sys.argv,
        "python": platform.python_version(),
        "output": Path(output).name,
        "inputs": [{"path": str(p), "sha256": sha256_file(p)} for p in inputs],
        "seed": seed,
        "config": _jsonable(config),
        "wall_time_s": wall_time_s,
    }
    if extra:
        record.update(_jsonable(extra))
    return write_bytes_atomic(sidecar_path(output), (json.dumps(record, indent=2) + "\n").encode())
