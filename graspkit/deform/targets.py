"""targets
=======

Where the hand pushes the object: the penetrated object vertices of the contact quantification (graspkit.geometry.contact,
DVQ-VAE-2 section IV.B) and their targets on the hand surface, ``q_i = p_i - D_i n_i`` (the hit of the ray along the
inverted object normal). Deformation methods move each penetrated vertex onto its target.

Robustness rule (ours): where the object's normal runs nearly along the hand's surface (a fingertip pressing on the
side of an ear), that ray travels inside the hand for centimetres before it exits; when the ray's length exceeds
``RAY_SLACK`` times the vertex's distance to the hand surface plus ``RAY_TOL_M``, the target is the closest point
of the hand surface instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.geometry.contact import ContactConfig, quantify_contact
from graspkit.geometry.solid import vertex_normals


@dataclass
class ContactTargets:
    """indices (C,) int64 of penetrated object vertices; targets (C, 3) float64, metres, on the hand surface."""

    indices: np.ndarray
    targets: np.ndarray


#: A contact ray may be this many times longer than the distance to the hand surface (plus RAY_TOL_M) ...
RAY_SLACK = 3.0
#: ... metres.
RAY_TOL_M = 2e-3


def contact_targets(obj_v: np.ndarray, obj_f: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray, contact=None, normals=None,
                    hand_solid=None) -> ContactTargets:
    """Penetrated vertices of the object (V, 3) under the hand and their targets on the hand surface. ``contact`` (the
    ContactResult of ``quantify_contact`` with the default config), ``normals`` (V, 3) and ``hand_solid`` (a Solid of
    the hand) may be given when already computed."""
    from graspkit.geometry.solid import Solid

    n = vertex_normals(obj_v, obj_f) if normals is None else normals
    res = contact if contact is not None else quantify_contact(obj_v, n, hand_v, hand_f, vertex_normals(hand_v, hand_f), ContactConfig())
    idx = np.flatnonzero(res.penetrated)
    tgt = obj_v[idx] - res.depth[idx, None] * n[idx]
    if len(idx):
        hand = hand_solid if hand_solid is not None else Solid(hand_v, hand_f)
        tgt = ray_exit_targets(obj_v[idx], n[idx], res.depth[idx], np.abs(hand.signed_distance(obj_v[idx])), hand)
    return ContactTargets(idx, tgt)


def ray_exit_targets(points: np.ndarray, normals: np.ndarray, t_hit: np.ndarray, dist: np.ndarray, hand, margin: float = 0.0) -> np.ndarray:
    """(P, 3) metres: where each point (P, 3) inside the hand leaves it along its inverted normal (P, 3), ``t_hit``
    (P,) metres away (the ray's first hit), ``margin`` beyond; the closest point of the hand (a Solid) instead where
    the ray missed or is longer than RAY_SLACK times the point's distance ``dist`` (P,) to the hand surface plus
    RAY_TOL_M (it runs along the hand's surface). The rule of the contact targets and of the FEM's active set."""
    ok = np.isfinite(t_hit) & (t_hit <= RAY_SLACK * dist + RAY_TOL_M)
    q = points - (np.where(ok, t_hit, 0.0) + margin)[:, None] * normals
    if (~ok).any():
        q[~ok] = hand.closest_points(points[~ok])
    return q


#: FEM active set: a newly constrained vertex aims this far beyond the hand's surface, metres (the float32 distance
#: queries and the next solve's small moves then leave it outside).
ACTIVE_MARGIN_M = 2e-4


def active_set_targets(points: np.ndarray, normals: np.ndarray, depth: np.ndarray, hand, scene) -> np.ndarray:
    """(P, 3) metres: where the FEM's active set constrains points (P, 3) found ``depth`` (P,) metres inside the hand
    (a Solid; ``scene`` its ``HandScene``): the exit of a ray from each along its inverted rest normal (P, 3),
    ``ACTIVE_MARGIN_M`` beyond (``ray_exit_targets``). Also the learned model's push-out rule
    (``graspkit.deform.learned.uformer.push_out``)."""
    return ray_exit_targets(points, normals, scene.first_hit(points, -normals), depth, hand, ACTIVE_MARGIN_M)


#: untangle_targets releases the vertices of faces whose normal turns by more than this (cosine below) ...
UNTANGLE_MIN_COS = 0.2
#: ... or whose area shrinks below this ratio, when moved to their targets.
UNTANGLE_MIN_AREA = 0.2


def untangle_targets(vertices: np.ndarray, faces: np.ndarray, targets: ContactTargets, tets: np.ndarray | None = None,
                     rounds: int = 5) -> ContactTargets:
    """Drop targets that fold the surface: contact rays of neighbouring vertices can cross (a finger's concave side, a
    thin part pinched), and sticking targets that flip a triangle (or a tet, (T, 4) node indices whose first V are the
    vertices) cannot be met by any solid. The vertices of such faces and tets are released; the re-check pass then
    pushes them out of the hand. Repeats up to ``rounds`` times, as releasing changes which faces are fully fixed."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    idx, tgt = targets.indices, targets.targets
    for _ in range(rounds):
        x = v.copy()
        x[idx] = tgt
        fixed = np.zeros(len(v), bool)
        fixed[idx] = True
        sel = fixed[f].all(1)
        e0 = np.cross(v[f[sel, 1]] - v[f[sel, 0]], v[f[sel, 2]] - v[f[sel, 0]])
        e1 = np.cross(x[f[sel, 1]] - x[f[sel, 0]], x[f[sel, 2]] - x[f[sel, 0]])
        a0, a1 = np.linalg.norm(e0, axis=1), np.linalg.norm(e1, axis=1)
        cos = (e0 * e1).sum(1) / np.maximum(a0 * a1, 1e-30)
        bad = f[sel][(cos < UNTANGLE_MIN_COS) | (a1 < UNTANGLE_MIN_AREA * a0)].ravel()
        if tets is not None:
            t = np.asarray(tets)
            surf_t = t[(t < len(v)).all(1)]
            tsel = surf_t[fixed[surf_t].all(1)]
            if len(tsel):
                from graspkit.deform.tetmesh import tet_volumes

                r = tet_volumes(x[tsel]) / tet_volumes(v[tsel])
                bad = np.concatenate([bad, tsel[r < UNTANGLE_MIN_AREA].ravel()])
        if not len(bad):
            break
        keep = ~np.isin(idx, bad)
        idx, tgt = idx[keep], tgt[keep]
    return ContactTargets(idx, tgt)
