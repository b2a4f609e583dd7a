"""targets
=======

Where the hand pushes the object: the penetrated object vertices of the contact quantification (graspkit.contact,
DVQ-VAE-2 section IV.B) and their targets on the hand surface, ``q_i = p_i - D_i n_i`` (the hit of the ray along the
inverted object normal). Deformation methods move each penetrated vertex onto its target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.contact import ContactConfig, quantify_contact
from graspkit.voxel import vertex_normals


@dataclass
class ContactTargets:
    """indices (C,) int64 of penetrated object vertices; targets (C, 3) float64, metres, on the hand surface."""

    indices: np.ndarray
    targets: np.ndarray


def contact_targets(obj_v: np.ndarray, obj_f: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray) -> ContactTargets:
    """Penetrated vertices of the object (V, 3) under the hand and their targets on the hand surface."""
    n = vertex_normals(obj_v, obj_f)
    res = quantify_contact(obj_v, n, hand_v, hand_f, vertex_normals(hand_v, hand_f), ContactConfig())
    idx = np.flatnonzero(res.penetrated)
    return ContactTargets(idx, obj_v[idx] - res.depth[idx, None] * n[idx])
