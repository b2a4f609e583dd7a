"""api
===

``deform_object``: one press of a hand into an object with a classical method, the contact re-check loop, and optional
Taubin smoothing of the displaced region. Vertex order and faces of the input are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspkit.errors import InputError

METHODS = ("graph", "arap")


@dataclass
class DeformConfig:
    method: str = "graph"
    #: Contact re-checks: vertices that end inside the hand join the constraints, then solve again.
    recheck: int = 1
    #: Taubin-smooth the displaced region afterwards (the paper smooths its predicted deformation).
    smooth: bool = False
    method_options: dict = field(default_factory=dict)


@dataclass
class DeformResult:
    """vertices (V, 3) metres; n_constraints; contact_residual_mm (max distance of constrained vertices to targets);
    max_displacement_mm; seconds."""

    vertices: np.ndarray
    n_constraints: int
    contact_residual_mm: float
    max_displacement_mm: float
    seconds: float


def deform_object(obj_v, obj_f, hand_v, hand_f, config: DeformConfig | None = None) -> DeformResult:
    import time

    from graspkit.deform.arap import ArapConfig, deform_arap
    from graspkit.deform.graph import GraphConfig, deform_graph
    from graspkit.deform.targets import contact_targets

    cfg = config or DeformConfig()
    if cfg.method not in METHODS:
        raise InputError(f"unknown deformation method {cfg.method!r}; available: {', '.join(METHODS)} (fem: not yet)")
    t0 = time.perf_counter()
    v = np.asarray(obj_v, dtype=np.float64)
    f = np.asarray(obj_f, dtype=np.int64)
    ct = contact_targets(v, f, hand_v, hand_f)
    idx, tgt = ct.indices, ct.targets

    def solve(idx, tgt):
        if cfg.method == "graph":
            return deform_graph(v, idx, tgt, GraphConfig(**cfg.method_options))
        return deform_arap(v, f, idx, tgt, ArapConfig(**cfg.method_options))

    out = solve(idx, tgt)
    for _ in range(cfg.recheck):
        again = contact_targets(out, f, hand_v, hand_f)
        new = np.setdiff1d(again.indices, idx)
        if not len(new):
            break
        # a newly penetrating vertex is sent to where its ray meets the hand, from its rest position
        sel = np.searchsorted(again.indices, new)
        idx = np.concatenate([idx, new])
        tgt = np.concatenate([tgt, v[new] + (again.targets[sel] - out[new])])
        out = solve(idx, tgt)
    if cfg.smooth and len(idx):
        import trimesh

        from graspkit.smooth import displaced_mask, taubin_smooth

        mesh = trimesh.Trimesh(out, f, process=False)
        out = taubin_smooth(mesh, mask=displaced_mask(v, out, 1e-4, 2, mesh)).vertices
    res = float(np.linalg.norm(out[idx] - tgt, axis=1).max() * 1000) if len(idx) else 0.0
    return DeformResult(out, int(len(idx)), res, float(np.linalg.norm(out - v, axis=1).max() * 1000), time.perf_counter() - t0)
