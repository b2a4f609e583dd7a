"""smooth
======

Taubin lambda/mu smoothing (Taubin 1995, "Curve and surface smoothing without shrinkage"), optionally restricted
to a vertex mask, and the Laplacian smoothing objective used to measure smoothness.

Our own loop instead of ``trimesh.smoothing.filter_taubin``: trimesh's filter cannot restrict the update to a mask
(the paper smooths a deformed object whose untouched region must stay put). The umbrella operator itself is
trimesh's ``laplacian_calculation``.

Letters: V vertices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspkit.errors import InputError

if TYPE_CHECKING:
    import trimesh


@dataclass
class TaubinConfig:
    """Taubin smoothing parameters (defaults: Taubin 1995, pass-band k_PB = 1/lambda + 1/mu ~ 0.1)."""

    #: Shrinking step weight, 0 < lambda < 1.
    lamb: float = 0.5
    #: Inflating step weight, taken as -mu with mu < -lambda; stored positive (mu = 0.53 -> step -0.53).
    mu: float = 0.53
    #: Number of lambda/mu pairs.
    iterations: int = 10


@dataclass
class SmoothResult:
    """Smoothed vertices and the measurements before and after.

    vertices : (V, 3) float64, metres (same order as the input)
    laplacian_before, laplacian_after : Laplacian smoothing objective, metres (see :func:`laplacian_objective`)
    volume_before, volume_after : m^3, or None when the mesh is not watertight
    n_smoothed : number of vertices allowed to move
    """

    vertices: np.ndarray
    laplacian_before: float
    laplacian_after: float
    volume_before: float | None
    volume_after: float | None
    n_smoothed: int


def uniform_laplacian(mesh: "trimesh.Trimesh"):
    """(V, V) scipy sparse umbrella operator L with (L x)_i = mean of the neighbours of i."""
    import trimesh

    return trimesh.smoothing.laplacian_calculation(mesh, equal_weight=True)


def laplacian_objective(mesh: "trimesh.Trimesh", vertices: np.ndarray | None = None, lap=None) -> float:
    """Mean over vertices of || x_i - mean_{j in N(i)} x_j || (metres); ``lap``: ``uniform_laplacian(mesh)`` when the
    caller has it.

    The uniform-weight Laplacian smoothing loss of PyTorch3D (``mesh_laplacian_smoothing(method="uniform")``).
    """
    x = np.asarray(mesh.vertices if vertices is None else vertices, dtype=np.float64)
    lap = uniform_laplacian(mesh) if lap is None else lap
    return float(np.linalg.norm(lap @ x - x, axis=1).mean())


def grow_mask(mask: np.ndarray, mesh: "trimesh.Trimesh", rings: int) -> np.ndarray:
    """(V,) bool: ``mask`` grown by ``rings`` rings of edge neighbours on ``mesh``."""
    mask = np.asarray(mask, dtype=bool).copy()
    edges = mesh.edges_unique
    for _ in range(rings):
        grow = mask.copy()
        grow[edges[mask[edges[:, 0]], 1]] = True
        grow[edges[mask[edges[:, 1]], 0]] = True
        mask = grow
    return mask


def displaced_mask(rest: np.ndarray, deformed: np.ndarray, threshold: float = 1e-4, rings: int = 2, mesh: "trimesh.Trimesh | None" = None) -> np.ndarray:
    """(V,) bool: vertices displaced by more than ``threshold`` metres, grown by ``rings`` rings (needs ``mesh``)."""
    rest = np.asarray(rest)
    deformed = np.asarray(deformed)
    if rest.shape != deformed.shape:
        raise InputError(f"reference has {rest.shape[0]} vertices, mesh has {deformed.shape[0]}; they must share vertex order")
    mask = np.linalg.norm(deformed - rest, axis=1) > threshold
    return grow_mask(mask, mesh, rings) if mesh is not None and rings > 0 else mask


def taubin_smooth(mesh: "trimesh.Trimesh", config: TaubinConfig | None = None, mask: np.ndarray | None = None, volumes: bool = True) -> SmoothResult:
    """Taubin-smooth a mesh, moving only the vertices in ``mask`` (all when None). The input is not modified.
    ``volumes``: measure the volume before and after (watertight meshes; None otherwise or when False)."""
    cfg = config or TaubinConfig()
    if not (0 < cfg.lamb < 1) or cfg.mu <= cfg.lamb or cfg.iterations < 0:
        raise InputError(f"Taubin needs 0 < lambda < 1 and mu > lambda (mu is the size of the negative step); got lambda={cfg.lamb}, mu={cfg.mu}")
    x = np.array(mesh.vertices, dtype=np.float64)
    n = len(x)
    m = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if m.shape != (n,):
        raise InputError(f"mask has shape {m.shape}, expected ({n},)")
    lap = uniform_laplacian(mesh)
    w = m[:, None].astype(np.float64)
    before = laplacian_objective(mesh, x, lap)
    for _ in range(cfg.iterations):
        x = x + cfg.lamb * w * (lap @ x - x)
        x = x - cfg.mu * w * (lap @ x - x)
    vol_b = float(mesh.volume) if volumes and mesh.is_watertight else None
    vol_a = None
    if vol_b is not None:
        import trimesh

        vol_a = float(trimesh.Trimesh(x, mesh.faces, process=False).volume)
    return SmoothResult(x, before, laplacian_objective(mesh, x, lap), vol_b, vol_a, int(m.sum()))


def smooth_field(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray, pinned: np.ndarray, iterations: int,
                 lamb: float = 0.5) -> np.ndarray:
    """A per-vertex field smoothed over the mesh: ``iterations`` umbrella steps ``x_i += lamb (mean_{j in N(i)} x_j
    - x_i)`` of every vertex not ``pinned``, the pinned ones held. vertices (V, 3) metres, faces (F, 3), values (V, C)
    (a displacement field: metres), pinned (V,) bool; returns (V, C). Vertices at one position (a UV seam's copies) are
    one vertex here, so the field stays continuous across seams: a pinned copy's value is theirs, else their mean.

    For a deformation, smoothing the displacement instead of the positions leaves the object's own shape alone
    (Taubin smoothing of positions rounds its edges and creases too)."""
    import trimesh

    from graspkit.geometry.meshio import weld_vertices

    v = np.asarray(vertices, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    pinned = np.asarray(pinned, dtype=bool)
    if iterations <= 0 or not len(v):
        return x.copy()
    vw, fw, inv = weld_vertices(v, faces)
    n = len(vw)
    xw = np.zeros((n, x.shape[1]))
    np.add.at(xw, inv, x)
    xw /= np.bincount(inv, minlength=n)[:, None]  # seam copies: their mean ...
    pw = np.zeros(n, dtype=bool)
    np.logical_or.at(pw, inv, pinned)
    held = np.flatnonzero(pinned)
    xw[inv[held]] = x[held]  # ... or a pinned copy's value
    lap = uniform_laplacian(trimesh.Trimesh(vw, fw, process=False))
    free = ~pw & (np.bincount(fw.ravel(), minlength=n) > 0)  # a vertex in no face has no neighbours to take
    for _ in range(iterations):
        xw[free] += lamb * (lap @ xw - xw)[free]
    return xw[inv]
