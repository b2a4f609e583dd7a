"""contact
=======

Hand-object deformation quantification of DVQ-VAE-2 (section IV.B), and the traditional object-to-hand baseline.

Paper method, per pair of meshes:

1. For each hand vertex j, the nearest object vertex i gives v_ji = p_i - p_j and d_ji = v_ji . n_j (hand normal);
   d_ji < 0 marks hand vertex j as a contact (penetrating) point.
2. For each object vertex i, the nearest *contact* hand vertex j gives v_ij = p_j - p_i and d_ij = v_ij . n_i
   (object normal); d_ij < 0 marks object vertex i as a penetration candidate.
3. For a candidate, a ray from p_i along -n_i to the hand mesh gives the penetration depth D_i (open3d
   RaycastingScene).

Our additions (the paper is silent on them):

* Step 1 alone marks every hand vertex whose normal faces *away* from the object (the back of the hand) as a contact:
  v_ji . n_j < 0 there too. We also require the object-side sign (p_j - p_i) . n_i < 0, i.e. the hand vertex lies
  below the object surface at its nearest object vertex. ``hand_candidates`` keeps the paper's raw d_ji < 0 mask.
* A candidate counts as penetrated only if p_i lies inside the hand (ray-parity occupancy, majority of 3 rays) and
  the ray along -n_i hits it. Near the rim of a dent, and wherever the nearest contact point happens to lie below
  the object's tangent plane, d_ij < 0 although p_i is outside the hand; without the check those vertices would get
  a spurious depth. ``candidates`` keeps the paper's raw mask. The hand must be closed for the occupancy test.

Letters: V object vertices, H hand vertices.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from graspkit.errors import InputError

Method = Literal["paper", "object-to-hand"]


@dataclass
class ContactConfig:
    """Contact quantification settings."""

    #: "paper": the two-sided normal test above; "object-to-hand": distance from each object vertex to the nearest
    #: hand (prior) vertex, the traditional contact map.
    method: Method = "paper"
    #: object-to-hand only: an object vertex is in contact when its distance is below this, metres (5 mm: the
    #: GraspTTA contact threshold, see docs/metrics.md).
    contact_threshold: float = 0.005


@dataclass
class ContactResult:
    """Per-vertex contact quantities of one object against one hand.

    depth : (V,) float64, metres; penetration depth D_i (paper) or distance to the nearest hand vertex
        (object-to-hand); 0 where not penetrated / not in contact for the paper method.
    penetrated : (V,) bool; object vertices inside the hand (paper) or within contact_threshold (object-to-hand).
    candidates : (V,) bool; the paper's raw d_ij < 0 mask (equal to penetrated for object-to-hand).
    hand_contact : (H,) bool; hand vertices inside the object (d_ji < 0 and below the object surface) or, for
        object-to-hand, within contact_threshold of the object.
    d_ij : (V,) float64, metres; signed object-side test value (nan where no hand contact point exists).
    method : which method produced it.
    """

    depth: np.ndarray
    penetrated: np.ndarray
    candidates: np.ndarray
    hand_contact: np.ndarray
    d_ij: np.ndarray
    method: str

    @property
    def max_depth(self) -> float:
        return float(self.depth[self.penetrated].max()) if self.penetrated.any() else 0.0

    def summary(self) -> dict:
        return {
            "n_penetrated": int(self.penetrated.sum()),
            "n_hand_contact": int(self.hand_contact.sum()),
            "max_depth_mm": round(self.max_depth * 1000, 4),
        }


def _check(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputError(f"{name} must be (N, 3), got {a.shape}")
    return a


class HandScene:
    """Ray queries against one triangle mesh (open3d RaycastingScene, built once).

    vertices (N, 3) float metres, faces (F, 3) int.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        from graspkit._deps import import_open3d

        self._o3d = o3d = import_open3d()
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)), o3d.core.Tensor(np.asarray(faces, np.uint32)))

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(R,) float64 distance to the first hit along each unit direction, metres; inf on a miss."""
        return self.first_hit_and_normal(origins, directions)[0]

    def first_hit_and_normal(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``first_hit`` and (R, 3) float64 unit normal of the triangle hit (its winding's outward side)."""
        rays = np.concatenate([origins, directions], axis=1).astype(np.float32)  # (R, 6)
        ans = self.scene.cast_rays(self._o3d.core.Tensor(rays))
        return ans["t_hit"].numpy().astype(np.float64), ans["primitive_normals"].numpy().astype(np.float64)

    def inside(self, points: np.ndarray, nsamples: int = 3) -> np.ndarray:
        """(P,) bool: points inside the (closed) mesh, by majority vote of ``nsamples`` ray-parity tests."""
        occ = self.scene.compute_occupancy(self._o3d.core.Tensor(np.asarray(points, np.float32)), nsamples=nsamples)
        return occ.numpy().astype(bool)


def quantify_contact(
    obj_vertices: np.ndarray,
    obj_normals: np.ndarray,
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    hand_normals: np.ndarray,
    config: ContactConfig | None = None,
    hand_prior: np.ndarray | None = None,
) -> ContactResult:
    """Quantify how a hand penetrates an object.

    Parameters
    ----------
    obj_vertices, obj_normals : (V, 3) float, metres and unit outward normals.
    hand_vertices, hand_normals : (H, 3) float, metres and unit outward normals; hand_faces (F, 3) int.
    hand_prior : optional (K,) int indices of the hand's contact-prior vertices (object-to-hand method only;
        all hand vertices when None).
    """
    from scipy.spatial import cKDTree

    cfg = config or ContactConfig()
    pv, pn = _check("object vertices", obj_vertices), _check("object normals", obj_normals)
    hv, hn = _check("hand vertices", hand_vertices), _check("hand normals", hand_normals)
    if len(pv) != len(pn) or len(hv) != len(hn):
        raise InputError("vertices and normals must have the same length")
    n_obj = len(pv)

    if cfg.method == "object-to-hand":
        prior = np.arange(len(hv)) if hand_prior is None else np.asarray(hand_prior, dtype=np.int64)
        dist, _ = cKDTree(hv[prior]).query(pv)
        inside = dist < cfg.contact_threshold
        hdist, _ = cKDTree(pv).query(hv)
        return ContactResult(dist, inside, inside.copy(), hdist < cfg.contact_threshold, np.full(n_obj, np.nan), cfg.method)
    if cfg.method != "paper":
        raise InputError(f"unknown contact method {cfg.method!r}; use 'paper' or 'object-to-hand'")

    # 1. hand -> object: d_ji = (p_i - p_j) . n_j, plus the object-side sign (p_j - p_i) . n_i
    _, nn_obj = cKDTree(pv).query(hv)  # (H,)
    v_ji = pv[nn_obj] - hv  # (H, 3)
    d_ji = np.einsum("hk,hk->h", v_ji, hn)
    below = np.einsum("hk,hk->h", -v_ji, pn[nn_obj]) < 0
    hand_contact = (d_ji < 0) & below
    depth = np.zeros(n_obj)
    d_ij = np.full(n_obj, np.nan)
    if not hand_contact.any():
        z = np.zeros(n_obj, dtype=bool)
        return ContactResult(depth, z, z.copy(), hand_contact, d_ij, cfg.method)

    # 2. object -> contact hand points: d_ij = (p_j - p_i) . n_i
    contact_idx = np.flatnonzero(hand_contact)
    _, nn_hand = cKDTree(hv[contact_idx]).query(pv)  # (V,)
    d_ij = np.einsum("vk,vk->v", hv[contact_idx[nn_hand]] - pv, pn)
    candidates = d_ij < 0

    # 3. depth by ray casting along -n_i; keep candidates that lie inside the hand.
    penetrated = np.zeros(n_obj, dtype=bool)
    idx = np.flatnonzero(candidates)
    if len(idx):
        scene = HandScene(hv, hand_faces)
        t_hit = scene.first_hit(pv[idx], -pn[idx])
        ok = np.isfinite(t_hit) & scene.inside(pv[idx])
        penetrated[idx[ok]] = True
        depth[idx[ok]] = t_hit[ok]
    return ContactResult(depth, penetrated, candidates, hand_contact, d_ij, cfg.method)


def depth_colors(depth: np.ndarray, penetrated: np.ndarray, max_depth: float | None = None) -> np.ndarray:
    """(V, 4) uint8 RGBA: grey outside contact, yellow to red with increasing depth inside."""
    depth = np.asarray(depth, dtype=np.float64)
    rgba = np.tile(np.array([200, 200, 200, 255], dtype=np.uint8), (len(depth), 1))
    if penetrated.any():
        top = max_depth or float(depth[penetrated].max()) or 1.0
        t = np.clip(depth[penetrated] / top, 0.0, 1.0)
        rgba[penetrated, 0] = 255
        rgba[penetrated, 1] = (230 * (1.0 - t)).astype(np.uint8)
        rgba[penetrated, 2] = 0
    return rgba
