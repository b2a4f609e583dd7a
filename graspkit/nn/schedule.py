"""schedule
========

What every trainer of graspkit shares: the cosine learning-rate decay and uniform random rotations for augmentation.
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F


def lr_at(step: int, total: int, lr: float, final: float) -> float:
    """The learning rate at ``step`` of ``total``: a cosine decay from ``lr`` to ``lr * final``."""
    return lr * (final + (1 - final) * 0.5 * (1 + math.cos(math.pi * step / max(total, 1))))


def random_rotations(n: int, generator: torch.Generator | None = None, dtype=torch.float32) -> torch.Tensor:
    """(n, 3, 3) rotations uniform on SO(3) (normalised Gaussian quaternions, drawn in float64), as ``dtype``."""
    q = F.normalize(torch.randn(n, 4, generator=generator, dtype=torch.float64), dim=1)
    w, x, y, z = q.unbind(1)
    R = torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1).reshape(n, 3, 3)
    return R.to(dtype)
