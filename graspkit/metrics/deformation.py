"""deformation
===========

The deformation metrics of DVQ-VAE-2's Table 2, with graspkit's definitions (the paper names them without formulas;
docs/metrics.md). All distances in mm. The *contact region* is the ground-truth contact map: the rest-mesh vertices the
hand penetrates (graspkit.geometry.contact, paper method).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from graspkit.errors import InputError

#: A contact-region vertex "touches" the hand when it lies within this distance of the hand surface, or inside, mm.
TOUCH_MM = 2.0


def deformation_metrics(rest_v, faces, deformed_v, hand_v, hand_f, gt_v=None) -> dict:
    """Metrics of one deformed mesh (same vertex order as the rest mesh), against the hand and optionally a ground truth.

    contact_distance_mm: mean unsigned distance of the deformed contact region to the hand surface (HODistance-style);
    chamfer_noncontact_mm: symmetric mean nearest-neighbour distance between the deformed and the rest non-contact regions;
    laplacian_mm: mean ||x_i - mean of its neighbours|| over the deformed mesh (PyTorch3D's uniform Laplacian loss);
    contact_ratio_pct: share of the contact region within 2 mm of the hand or inside it;
    penetration_max_mm / penetration_mean_mm: depth of deformed vertices still inside the hand (mean over those inside);
    gt_error_mean_mm / gt_error_max_mm: per-vertex distance to the ground-truth deformed mesh, when given.
    """
    import trimesh

    from graspkit.geometry.contact import quantify_contact
    from graspkit.geometry.smooth import laplacian_objective
    from graspkit.geometry.solid import Solid, vertex_normals

    rest_v, deformed_v = np.asarray(rest_v, np.float64), np.asarray(deformed_v, np.float64)
    if rest_v.shape != deformed_v.shape:
        raise InputError(f"deformed mesh has {len(deformed_v)} vertices, the rest mesh {len(rest_v)}: they must share vertex order")
    faces = np.asarray(faces, np.int64)
    hv, hf = np.asarray(hand_v, np.float64), np.asarray(hand_f, np.int64)
    contact = quantify_contact(rest_v, vertex_normals(rest_v, faces), hv, hf, vertex_normals(hv, hf)).penetrated
    hand = Solid(hv, hf)
    sd = hand.signed_distance(deformed_v) * 1000.0  # mm, negative inside the hand
    out: dict = {"n_contact_vertices": int(contact.sum())}
    out["contact_distance_mm"] = float(np.abs(sd[contact]).mean()) if contact.any() else None
    nc = ~contact
    a, b = deformed_v[nc], rest_v[nc]
    out["chamfer_noncontact_mm"] = float(0.5 * (cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean()) * 1000.0)
    out["laplacian_mm"] = laplacian_objective(trimesh.Trimesh(deformed_v, faces, process=False)) * 1000.0
    out["contact_ratio_pct"] = float(100.0 * (sd[contact] <= TOUCH_MM).mean()) if contact.any() else None
    inside = sd < 0
    out["penetration_max_mm"] = float(-sd.min()) if inside.any() else 0.0
    out["penetration_mean_mm"] = float(-sd[inside].mean()) if inside.any() else 0.0
    if gt_v is not None:
        gt_v = np.asarray(gt_v, np.float64)
        if gt_v.shape != rest_v.shape:
            raise InputError("the ground-truth mesh must share the rest mesh's vertex order")
        err = np.linalg.norm(deformed_v - gt_v, axis=1) * 1000.0
        out["gt_error_mean_mm"], out["gt_error_max_mm"] = float(err.mean()), float(err.max())
    return out
