"""graph
=====

The Deformation Graph of Sumner, Schmid and Pauly 2007 ("Embedded deformation for shape manipulation"), the baseline
of DVQ-VAE-2's deformation experiments. Nodes by farthest-point sampling of the vertices (open3d); each node j carries
an affine map (A_j, t_j); a vertex moves by the blend of its k nearest nodes,
``v' = sum_j w_j(v) [A_j (v - g_j) + g_j + t_j]`` with ``w_j = (1 - d_j / d_max)^2`` normalised (d_max: distance to the
(k+1)-th node). Energy ``w_rot E_rot + w_reg E_reg + w_con E_con (+ w_anchor sum |t_j|^2)`` with the paper's weights
(1, 10, 100), minimised by Gauss-Newton on the sparse Jacobian (written out below; scipy sparse solve).

``w_anchor``, our addition: with contacts on one side only, a rigid translation satisfies every term; a weak pull of
the node translations towards rest pins the rigid modes (``tests/test_deform.py`` presses one side of a sphere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from graspkit.errors import InputError


@dataclass
class GraphConfig:
    """Deformation Graph settings (weights: Sumner et al. 2007)."""

    n_nodes: int = 300
    #: Nodes influencing each vertex.
    k: int = 4
    w_rot: float = 1.0
    w_reg: float = 10.0
    w_con: float = 100.0
    #: Weak pull of node translations to rest (pins the rigid modes), our addition.
    w_anchor: float = 0.01
    #: Gauss-Newton iterations.
    iterations: int = 6


def _fps(vertices: np.ndarray, n: int) -> np.ndarray:
    from graspkit._deps import import_open3d

    o3d = import_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(vertices))
    down = pcd.farthest_point_down_sample(min(n, len(vertices)))
    _, idx = cKDTree(vertices).query(np.asarray(down.points))
    return np.unique(idx)


def _weights(points: np.ndarray, nodes: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    d, idx = cKDTree(nodes).query(points, k=k + 1)
    w = (1 - d[:, :k] / np.maximum(d[:, k:], 1e-12)) ** 2
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    return idx[:, :k], w


def deform_graph(vertices: np.ndarray, constraint_idx: np.ndarray, targets: np.ndarray, config: GraphConfig | None = None) -> np.ndarray:
    """Deformed (V, 3) vertices that move ``vertices[constraint_idx]`` towards ``targets`` (C, 3), metres."""
    cfg = config or GraphConfig()
    v = np.asarray(vertices, dtype=np.float64)
    if len(constraint_idx) != len(targets):
        raise InputError(f"{len(constraint_idx)} constraint vertices for {len(targets)} targets")
    if len(constraint_idx) == 0:
        return v.copy()
    g = v[_fps(v, cfg.n_nodes)]  # (N, 3) node positions
    N = len(g)
    vidx, vw = _weights(v, g, cfg.k)  # (V, k)
    edges = np.unique(np.concatenate([np.stack([vidx[:, a], vidx[:, b]], 1) for a in range(cfg.k) for b in range(cfg.k) if a != b]), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]]
    cidx, cw = vidx[constraint_idx], vw[constraint_idx]
    x = np.concatenate([np.tile(np.eye(3).ravel(), (N, 1)), np.zeros((N, 3))], axis=1)  # (N, 12): A row-major, t
    for _ in range(cfg.iterations):
        A = x[:, :9].reshape(N, 3, 3)
        t = x[:, 9:]
        rows, cols, vals, res = [], [], [], []
        r0 = 0
        # E_rot: column orthonormality, 6 residuals per node (3 dot products of column pairs, 3 squared norms - 1)
        s = np.sqrt(cfg.w_rot)
        nodes = np.arange(N)
        for a, b in ((0, 1), (0, 2), (1, 2)):
            ca, cb = A[:, :, a], A[:, :, b]  # (N, 3)
            ridx = r0 + nodes
            res.append(s * (ca * cb).sum(1))
            for i in range(3):
                rows += [ridx, ridx]
                cols += [12 * nodes + 3 * i + a, 12 * nodes + 3 * i + b]
                vals += [s * cb[:, i], s * ca[:, i]]
            r0 += N
        for a in range(3):
            ca = A[:, :, a]
            ridx = r0 + nodes
            res.append(s * ((ca * ca).sum(1) - 1))
            for i in range(3):
                rows.append(ridx), cols.append(12 * nodes + 3 * i + a), vals.append(2 * s * ca[:, i])
            r0 += N
        # E_reg: neighbours agree, 3 residuals per directed edge
        s = np.sqrt(cfg.w_reg)
        j, kk = edges[:, 0], edges[:, 1]
        d = g[kk] - g[j]  # (E, 3)
        r = np.einsum("eab,eb->ea", A[j], d) + g[j] + t[j] - g[kk] - t[kk]
        for i in range(3):
            ridx = r0 + 3 * np.arange(len(edges)) + i
            for c_ in range(3):
                rows.append(ridx), cols.append(12 * j + 3 * i + c_), vals.append(s * d[:, c_])
            rows.append(ridx), cols.append(12 * j + 9 + i), vals.append(np.full(len(edges), s))
            rows.append(ridx), cols.append(12 * kk + 9 + i), vals.append(np.full(len(edges), -s))
        res.append(s * r.reshape(-1))
        r0 += 3 * len(edges)
        # E_con: constraint vertices onto their targets
        s = np.sqrt(cfg.w_con)
        e = v[constraint_idx][:, None] - g[cidx]  # (C, k, 3)
        pos = (cw[..., None] * (np.einsum("ckab,ckb->cka", A[cidx], e) + g[cidx] + t[cidx])).sum(1)
        rc = pos - targets
        C = len(constraint_idx)
        for i in range(3):
            ridx = np.repeat(r0 + 3 * np.arange(C) + i, cfg.k)
            nj = cidx.reshape(-1)
            for c_ in range(3):
                rows.append(ridx), cols.append(12 * nj + 3 * i + c_), vals.append(s * (cw[..., None] * e)[..., c_].reshape(-1))
            rows.append(ridx), cols.append(12 * nj + 9 + i), vals.append(s * cw.reshape(-1))
        res.append(s * rc.reshape(-1))
        r0 += 3 * C
        # anchor: node translations towards rest
        s = np.sqrt(cfg.w_anchor)
        ridx = r0 + np.arange(3 * N)
        rows.append(ridx), cols.append((12 * np.arange(N)[:, None] + 9 + np.arange(3)).reshape(-1)), vals.append(np.full(3 * N, s))
        res.append(s * t.reshape(-1))
        r0 += 3 * N
        rows_a = np.concatenate([np.atleast_1d(np.asarray(r)) for r in rows])
        cols_a = np.concatenate([np.atleast_1d(np.asarray(c_)) for c_ in cols])
        vals_a = np.concatenate([np.atleast_1d(np.asarray(x_, dtype=np.float64)) for x_ in vals])
        resid = np.concatenate([np.atleast_1d(np.asarray(x_, dtype=np.float64)) for x_ in res])
        J = sp.csr_matrix((vals_a, (rows_a, cols_a)), shape=(r0, 12 * N))
        H = (J.T @ J + 1e-9 * sp.identity(12 * N)).tocsc()
        x = x - spsolve(H, J.T @ resid).reshape(N, 12)
    A = x[:, :9].reshape(N, 3, 3)
    t = x[:, 9:]
    e = v[:, None] - g[vidx]  # (V, k, 3)
    return (vw[..., None] * (np.einsum("vkab,vkb->vka", A[vidx], e) + g[vidx] + t[vidx])).sum(1)
