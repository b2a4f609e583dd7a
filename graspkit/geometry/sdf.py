"""sdf
===

``SDFGrid``: a signed-distance grid of a mesh with trilinear interpolation in torch (differentiable in the query
points, so normals come from autograd of the grid); the closing, the optimiser and the ranking query it. Exact
queries of the mesh itself are ``graspkit.geometry.solid.Solid``'s.

Letters: P query points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspkit.errors import MeshError
from graspkit.geometry.solid import Solid

#: Faces above which ``SDFGrid.from_mesh`` takes distances from ``_dense_distance`` (see there).
DENSE_FACES = 200_000


#: ``_dense_distance``: points closer than this to the coarse surface sample get the fine distance, metres.
DENSE_BAND_M = 0.01


def _dense_distance(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, coarse: int = 4096) -> np.ndarray:
    """(P,) unsigned distance (metres) from (P, 3) points to a dense mesh, from KD-trees (scipy) over its vertices and
    face centroids: a seeded sample of ``coarse`` of them for every point, all of them for the points within
    ``DENSE_BAND_M`` of that sample. Near the surface the error is at most half an edge of the dense mesh; farther
    out at most the coarse sample's spacing, a few millimetres at a centimetre or more from the object. Two levels
    because one tree over a million surface points cannot prune for a point far from a round surface (it is nearly
    as far from all of them): 8 s for a 64^3 grid around an 80 k-face sphere."""
    from scipy.spatial import cKDTree

    surface = np.concatenate([vertices, vertices[faces].mean(1)])
    rng = np.random.default_rng(0)
    sub = surface[rng.choice(len(surface), min(coarse, len(surface)), replace=False)]
    dist = cKDTree(sub).query(points)[0]
    near = dist < DENSE_BAND_M
    if near.any():  # the fine distance is at most the coarse one (inf past the bound: the coarse one stands)
        dist[near] = np.minimum(dist[near], cKDTree(surface).query(points[near], distance_upper_bound=DENSE_BAND_M * 2)[0])
    return dist


def _signs_agree_with_volume(sd: np.ndarray, axes: list[np.ndarray], v: np.ndarray, f: np.ndarray) -> bool:
    """Whether the nodes of a grid (``sd`` (C, C, C) signed distances on the coordinate ``axes``, metres) read as inside
    hold about the mesh's own volume: within half its area times a node spacing (what a node count can be off by at
    the surface) plus 10 %."""
    tri = v[f]
    volume = abs(float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)  # m³
    area = float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()) / 2.0  # m²
    spacing = [float(np.diff(a).mean()) for a in axes]
    counted = float((sd < 0).sum()) * float(np.prod(spacing))
    return abs(counted - volume) <= 0.5 * area * max(spacing) + 0.1 * volume


def _banded_signed_distance(vertices: np.ndarray, faces: np.ndarray, axes: list[np.ndarray], pts: np.ndarray, band_m: float,
                            stride: int = 3) -> np.ndarray:
    """(R, R, R) signed distance (metres, negative inside) of a closed, outward-oriented mesh over the grid ``pts``
    (R, R, R, 3) of ``axes`` (three (R,) coordinate arrays): exact wherever the distance is below ``band_m``, a lower
    bound of the magnitude elsewhere, with the right sign everywhere. The exact signed distance is taken on every
    ``stride``-th node (and the last) first; a node's distance is at least its nearest such node's minus their
    separation (a distance function is 1-Lipschitz), and only nodes whose bound is below ``band_m`` get their own
    query. A node beyond the band lies inside the empty ball around its coarse node, so it has that node's sign.
    Why: far from the surface the closest-point query is slowest and the grid has most of its nodes (64^3 grid:
    1.27 -> 0.17 s on the YCB banana with open3d's query).

    libigl's ``signed_distance`` (AABB tree, sign by pseudonormal: exact for the closed, consistently wound meshes
    ``graspkit sample`` refines on; on 3 of 32 training-library objects it was right at a node or two where open3d's
    ray parity was not, by the winding number; on parts that overlap without a union neither is right: a box and a
    cylinder concatenated, 1,860 and 2,058 wrong nodes of 11,770 inside) rather than open3d's RaycastingScene, which
    the exact grid uses: libigl is a dependency already and imports in no time after trimesh, where importing open3d
    took 0.8 s of a 5 s ``graspkit sample`` (measured, CPU seconds of the import: 0.95 against 0.0). Zero-area faces
    are left out of the query (they have no normal, and one turned the signs of half a box's surroundings)."""
    import igl
    import trimesh

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    f = np.ascontiguousarray(f[trimesh.triangles.nondegenerate(v[f])])  # trimesh's rule, as meshio.repair_mesh drops them
    if not len(f):
        raise MeshError(f"a mesh of {len(faces)} faces, none of them of non-zero area, has no signed distance; check the mesh")

    sign = [igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL]

    def signed(points: np.ndarray) -> np.ndarray:  # (P,) metres
        return igl.signed_distance(np.ascontiguousarray(points, dtype=np.float64), v, f, sign_type=sign[0])[0]

    res = len(axes[0])
    coarse = np.unique(np.r_[np.arange(0, res, stride), res - 1])
    nodes = np.stack(np.meshgrid(*[a[coarse] for a in axes], indexing="ij"), axis=-1)  # (C, C, C, 3)
    s_coarse = signed(nodes.reshape(-1, 3)).reshape(nodes.shape[:3])
    if not _signs_agree_with_volume(s_coarse, [a[coarse] for a in axes], v, f):
        # the pseudonormal's sign fails on noisy, folded surfaces (a scan's: a third of its box read as inside);
        # the (fast) winding number's holds, at up to twice the cost, so only then
        sign[0] = igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER
        s_coarse = signed(nodes.reshape(-1, 3)).reshape(nodes.shape[:3])
    nearest = np.abs(np.arange(res)[:, None] - coarse[None, :]).argmin(1)  # (R,) the closest coarse index per axis
    ix = np.ix_(nearest, nearest, nearest)
    bound = np.abs(s_coarse[ix]) - np.linalg.norm(pts - nodes[ix], axis=-1)  # (R, R, R) metres
    sd = np.where(s_coarse[ix] < 0, -1.0, 1.0) * bound
    near = bound < band_m
    sd[near] = signed(pts[near])
    return sd


@dataclass
class SDFGrid:
    """Signed distance (metres, negative inside) sampled on a regular grid.

    values : (R, R, R) float tensor, indexed [x, y, z]
    lo, hi : (3,) grid corners, metres
    """

    values: torch.Tensor
    lo: torch.Tensor
    hi: torch.Tensor

    def __post_init__(self):
        # the (1, 1, Z, Y, X) volume grid_sample reads, laid out once: a permuted view of ``values`` gives the same
        # values but its lookups cost up to 1.8x (measured: 0.53 against 0.30 ms for 5,000 points on a 64^3 grid)
        self._volume = self.values.permute(2, 1, 0).contiguous()[None, None]

    @classmethod
    def from_mesh(cls, vertices: np.ndarray, faces: np.ndarray, resolution: int = 64, margin: float = 0.04, dtype=torch.float32,
                  band_m: float | None = None) -> "SDFGrid":
        """Grid over the bounding box plus ``margin`` (open3d RaycastingScene signed distance; the mesh must be closed).

        ``band_m``: exact only within that distance of the surface, a lower bound of the magnitude beyond, from
        libigl (``_banded_signed_distance``; the learned sampler's refinement, which moves by clearances and stops on
        contact, so a smaller far value only makes it step more carefully; it never imports open3d). None: exact
        everywhere from open3d (the synthesizer's, whose dataset recipe reproduces with it).

        A mesh of more than ``DENSE_FACES`` faces (a raw scan) gets its distances from ``_dense_distance`` and its
        signs from open3d's ray-parity occupancy: open3d's closest-point query slows down on dense meshes away from
        their surface (5 s per 20,000 grid points on a 1.3 M-face sphere, the whole grid about a minute)."""

        lo = np.asarray(vertices).min(0) - margin
        hi = np.asarray(vertices).max(0) + margin
        axes = [np.linspace(lo[k], hi[k], resolution) for k in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        if len(faces) > DENSE_FACES:
            inside = Solid(vertices, faces).inside(pts)
            sd = np.where(inside, -1.0, 1.0) * _dense_distance(np.asarray(vertices, dtype=np.float64), np.asarray(faces), pts)
            sd = sd.reshape(resolution, resolution, resolution)
        elif band_m is not None:
            sd = _banded_signed_distance(vertices, faces, axes, pts.reshape(resolution, resolution, resolution, 3), band_m)
        else:
            sd = Solid(vertices, faces).signed_distance(pts).reshape(resolution, resolution, resolution)
        return cls(torch.as_tensor(sd, dtype=dtype), torch.as_tensor(lo, dtype=dtype), torch.as_tensor(hi, dtype=dtype))

    def normals(self, points: torch.Tensor, eps: float = 1e-3) -> torch.Tensor:
        """(..., 3) metres -> (..., 3) unit outward normals (the SDF's gradient by central differences of ``eps``
        metres; differentiable in the points)."""
        e = torch.eye(3, dtype=points.dtype) * eps
        g = torch.stack([(self(points + e[k]) - self(points - e[k])) / (2 * eps) for k in range(3)], dim=-1)
        return torch.nn.functional.normalize(g, dim=-1, eps=1e-9)

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) metres -> (...) signed distance by trilinear interpolation; outside the grid, the distance to the box
        is added to the clamped boundary value."""
        shape = points.shape[:-1]
        p = points.reshape(-1, 3)
        q = p.clamp(self.lo, self.hi)  # (P, 3) the nearest point of the grid's box
        if p.requires_grad:
            outside = (p - q).norm(dim=-1)  # norm's gradient is 0, not nan, at 0
        else:  # a third of the query's time for small batches went to norm (the closing loop's)
            d = p - q
            outside = (d * d).sum(-1).sqrt()
        # grid_sample wants (N, C, D, H, W) with coordinates (x->W, y->H, z->D) in [-1, 1]
        grid = ((q - self.lo) / (self.hi - self.lo) * 2 - 1).reshape(1, -1, 1, 1, 3)  # last dim (x, y, z) indexes (W, H, D)
        val = torch.nn.functional.grid_sample(self._volume, grid, align_corners=True, mode="bilinear").reshape(-1)
        return (val + outside).reshape(shape)
