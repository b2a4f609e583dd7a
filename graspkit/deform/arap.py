"""arap
====

libigl's surface ARAP (as-rigid-as-possible, Sorkine and Alexa 2007), the second classical baseline: the penetrated
vertices are fixed at their targets and the vertices farthest from the contact (``anchor_fraction`` of them) stay at
rest, which pins the rigid modes. libigl core only (MPL-2.0), never ``igl.copyleft`` or ``igl.triangle``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ArapConfig:
    #: Fraction of the vertices, farthest from the contact centroid, held at rest.
    anchor_fraction: float = 0.1
    #: Local/global iterations.
    iterations: int = 10


def deform_arap(vertices: np.ndarray, faces: np.ndarray, constraint_idx: np.ndarray, targets: np.ndarray,
                config: ArapConfig | None = None) -> np.ndarray:
    """Deformed (V, 3) vertices with ``vertices[constraint_idx]`` at ``targets``, metres."""
    import igl

    cfg = config or ArapConfig()
    v = np.asarray(vertices, dtype=np.float64)
    if len(constraint_idx) == 0:
        return v.copy()
    centre = targets.mean(axis=0)
    far = np.argsort(-np.linalg.norm(v - centre, axis=1))[: max(1, int(cfg.anchor_fraction * len(v)))]
    far = np.setdiff1d(far, constraint_idx)
    b = np.concatenate([constraint_idx, far]).astype(np.int32)
    bc = np.concatenate([targets, v[far]])
    data = igl.ARAPData()
    data.max_iter = cfg.iterations
    igl.arap_precomputation(v, np.asarray(faces, dtype=np.int64), 3, b, data)
    return igl.arap_solve(bc, data, v.copy())
