"""frames
======

An object's principal frame: the axes of its points' covariance, the frame the retrieval aligns objects in and the
ranker measures an object's size in (a rotation does not change the extents along them).
"""

from __future__ import annotations

import numpy as np


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) the principal axes of (N, 3) points as columns, the largest variance first, and (3,) their mean
    (the points' units)."""
    p = np.asarray(points, dtype=np.float64)
    mean = p.mean(0)
    _, axes = np.linalg.eigh(np.cov((p - mean).T))
    return axes[:, ::-1], mean
