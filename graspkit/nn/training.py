"""training
========

The bookkeeping every resumable trainer of graspkit shares: atomic checkpoints, the random generators' states, the
CSV log.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import torch


def save_atomic(obj, path: Path) -> None:
    """``torch.save`` of ``obj`` to ``path`` through a temporary file and a rename (a reader never sees half a file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def rng_state(rng: np.random.Generator, gen: torch.Generator) -> dict:
    """The generators' states as a checkpoint stores them (numpy's as JSON, torch's and the global torch one as tensors)."""
    return {"numpy_rng": json.dumps(rng.bit_generator.state), "torch_gen": gen.get_state(), "torch_rng": torch.get_rng_state()}


def restore_rng(ck: dict, gen: torch.Generator) -> np.random.Generator:
    """Put back the states ``rng_state`` stored in ``ck``: sets ``gen`` and torch's global generator, returns numpy's."""
    rng = np.random.default_rng()
    rng.bit_generator.state = json.loads(ck["numpy_rng"])
    gen.set_state(ck["torch_gen"])
    torch.set_rng_state(ck["torch_rng"])
    return rng


def log_rows(path: Path, rows: list[dict]) -> None:
    """Write ``rows`` (dicts) as a CSV log: stage, epoch, split and seconds first, then the rest by name."""
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("stage", "epoch", "split", "seconds"), k))
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)


def machine(device, threads: int = 0) -> str:
    """What trained a model, for its card: the GPU's name, or this machine's cores and torch's threads."""
    import platform

    if torch.device(device).type == "cuda":
        return f"{torch.cuda.get_device_name(device)} ({device})"
    cpu = platform.processor() or platform.machine()
    return f"{os.cpu_count() or 1}-core {cpu} CPU (torch threads {threads or torch.get_num_threads()})"


def plain_config(cfg) -> dict:
    """A training config dataclass as plain JSON (tuples as lists), as checkpoints and weights' metadata hold it."""
    from dataclasses import asdict

    return json.loads(json.dumps(asdict(cfg)))


def trained_model(run_dir: Path, net):
    """``net`` with the final weights of the run in ``run_dir`` (its ``checkpoint.pt``)."""
    net.load_state_dict(torch.load(Path(run_dir) / "checkpoint.pt", weights_only=True, map_location="cpu")["model"])
    return net
