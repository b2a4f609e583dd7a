"""build
=====

Build graspkit's bundled hand asset from anny's artist-made MakeHuman hand (``anny.Anny(rig="anny-hand.R",
topology="hand.R")``). Needs the optional ``anny`` package (``pip install graspkit[anny]``); nothing else in graspkit
imports it. Deterministic for a given anny version and seed.

What happens to anny's rig: its 21 bones are root, wrist, four metacarpals and three phalanges per finger. The
metacarpals (and the root) are merged into the wrist, as MANO does: the palm is one rigid part, and the 16 joints are
the wrist plus the heads of the 15 phalanges (thumb: CMC, MCP, IP; fingers: MCP, PIP, DIP).

Canonical frame (right hand, rest pose): wrist joint at the origin, +x from the wrist to the middle-finger MCP,
+y towards the thumb side (index over little), +z out of the back of the hand (the palm faces -z).
"""

from __future__ import annotations

import logging

import numpy as np

from graspkit.errors import DependencyError
from graspkit.hand.anatomy import angles_to_pose, joint_frames, limits_radians, palm_frame
from graspkit.hand.asset import FINGERS, NUM_BETAS, HandAsset

log = logging.getLogger(__name__)

#: anny bone index (21 bones) -> MANO joint index (16); metacarpals and root go to the wrist.
ANNY_TO_MANO = {0: 0, 1: 0, 5: 0, 9: 0, 13: 0, 17: 0, 2: 13, 3: 14, 4: 15, 6: 1, 7: 2, 8: 3, 10: 4, 11: 5, 12: 6, 14: 10, 15: 11, 16: 12,
                18: 7, 19: 8, 20: 9}
#: MANO joint -> the anny bone whose head it is.
MANO_HEADS = [1, 6, 7, 8, 10, 11, 12, 18, 19, 20, 14, 15, 16, 2, 3, 4]
#: anny's distal bones, FINGERS order (thumb, index, middle, ring, little).
DISTAL_BONES = [4, 8, 12, 16, 20]

#: MakeHuman hand targets that anny exposes as local changes (each in [-1, 1]).
HAND_TARGETS = ("r-hand-fingers-length-incr", "r-hand-scale-incr", "r-hand-fingers-diameter-incr", "r-hand-fingers-distance-incr")


#: Sampling ranges of the shape space. Phenotypes are anny's [0, 1] sliders; age 0.45-0.95 is adult (MakeHuman: 0.5 =
#: 25 years, 1 = 90 years). Heights and hand targets (+-0.3) are narrowed so that beta ~ N(0, I) spans adult hand
#: lengths (wrist joint to middle fingertip about 17-22 cm, 5th-95th percentile); wider ranges give 14-26 cm hands.
PHENOTYPE_RANGES = {"gender": (0.0, 1.0), "age": (0.45, 0.95), "muscle": (0.25, 0.75), "weight": (0.25, 0.75), "height": (0.3, 0.7),
                    "proportions": (0.3, 0.7)}
TARGET_RANGE = (-0.3, 0.3)

#: Canonical grasp poses of the Feix taxonomy, degrees of (twist, spread, bend) per joint; joints not listed stay at 0.
#: Authored for this hand and checked by eye in docs/img/hand/; they seed synthesis and are named in the CLI.
def _fingers(mcp, pip, dip, spread=(0, 0, 0, 0), names=("index", "middle", "ring", "little")):
    out = {}
    for n, s in zip(names, spread):
        out[f"{n}1"] = [0, s, mcp]
        out[f"{n}2"] = [0, 0, pip]
        out[f"{n}3"] = [0, 0, dip]
    return out


CANONICAL_POSES = {
    "flat": {},
    "medium_wrap": {**_fingers(45, 50, 30), "thumb1": [25, 15, 30], "thumb2": [0, 0, 20], "thumb3": [0, 0, 20]},
    "power_sphere": {**_fingers(35, 40, 25, (-12, -3, 6, 14)), "thumb1": [35, 25, 20], "thumb2": [0, 0, 15], "thumb3": [0, 0, 15]},
    "large_diameter": {**_fingers(30, 35, 20), "thumb1": [30, 30, 15], "thumb2": [0, 0, 10], "thumb3": [0, 0, 10]},
    "tripod": {**_fingers(40, 40, 20, names=("index", "middle")), **_fingers(60, 75, 45, names=("ring", "little")),
               "thumb1": [40, 20, 35], "thumb2": [0, 0, 20], "thumb3": [0, 0, 15]},
    "precision": {**_fingers(45, 25, 15), "thumb1": [40, 20, 35], "thumb2": [0, 0, 20], "thumb3": [0, 0, 10]},
    "pinch": {**_fingers(45, 45, 25, names=("index",)), **_fingers(50, 70, 45, names=("middle", "ring", "little")),
              "thumb1": [45, 20, 40], "thumb2": [0, 0, 25], "thumb3": [0, 0, 20]},
    "lateral_pinch": {**_fingers(55, 80, 40), "thumb1": [0, -10, 10], "thumb2": [0, 0, 25], "thumb3": [0, 0, 20]},
    "disk": {**_fingers(30, 20, 10, (-15, -5, 5, 15)), "thumb1": [30, 40, 20], "thumb2": [0, 0, 10], "thumb3": [0, 0, 10]},
}


def _boundary_loop(faces: np.ndarray) -> list[tuple[int, int]]:
    """Directed boundary edges (a, b) as they appear in their face, ordered along the loop (one loop expected)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    uniq, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    directed = edges[counts[inv.reshape(-1)] == 1]
    nxt = {int(a): int(b) for a, b in directed}
    start = int(directed[0, 0])
    loop, a = [], start
    while True:
        b = nxt[a]
        loop.append((a, b))
        a = b
        if a == start:
            break
    if len(loop) != len(directed):
        raise ValueError(f"expected one boundary loop, found {len(directed)} boundary edges in loops")
    return loop


def _sample_hands(model, n: int, rng: np.random.Generator):
    import torch

    pk = {k: torch.tensor(rng.uniform(lo, hi, n)) for k, (lo, hi) in PHENOTYPE_RANGES.items()}
    lk = {k: torch.tensor(rng.uniform(*TARGET_RANGE, n)) for k in HAND_TARGETS}
    with torch.no_grad():
        out = model(phenotype_kwargs=pk, local_changes_kwargs=lk)
    return out["rest_vertices"].numpy(), out["rest_bone_heads"].numpy()


def build_hand_asset(n_samples: int = 512, seed: int = 0, cache_dir: str | None = None) -> HandAsset:
    """Build the asset (see the module docstring). About 3 minutes the first time anny builds its cache, then seconds."""
    import os

    if cache_dir:
        os.environ["ANNY_CACHE_DIR"] = cache_dir
    try:
        import anny
        import torch
    except ImportError as exc:
        raise DependencyError(f"building the hand asset needs anny ({exc}); pip install 'graspkit[anny]'") from exc
    import trimesh

    torch.set_default_dtype(torch.float64)
    model = anny.Anny(rig="anny-hand.R", topology="hand.R", local_changes=list(HAND_TARGETS)).double()
    faces = model.get_triangular_faces().numpy().astype(np.int64)
    n_v = int(model.template_vertices.shape[0])
    # skinning weights: (V, 21) dense, then merged to MANO's 16 joints
    w21 = np.zeros((n_v, len(model.bone_labels)))
    np.put_along_axis(w21, model.vertex_bone_indices.numpy().astype(np.int64), model.vertex_bone_weights.numpy(), axis=1)
    w16 = np.zeros((n_v, 16))
    for a, mj in ANNY_TO_MANO.items():
        w16[:, mj] += w21[:, a]
    w16 /= w16.sum(axis=1, keepdims=True)

    rng = np.random.default_rng(seed)
    verts, heads = _sample_hands(model, n_samples, rng)  # (N, V, 3), (N, 21, 3)

    # close the wrist: a centre vertex fanned over the boundary loop, skinned to the wrist
    loop = _boundary_loop(faces)
    ring = np.array([a for a, _ in loop])
    cap = np.array([[b, a, n_v] for a, b in loop], dtype=np.int64)
    faces_closed = np.concatenate([faces, cap])

    def canonical(v: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = h[MANO_HEADS]  # (16, 3)
        R = palm_frame(j)  # columns are the canonical axes in anny's world
        v = np.concatenate([v, v[ring].mean(axis=0, keepdims=True)])
        return (v - j[0]) @ R, (j - j[0]) @ R

    cv, cj = zip(*(canonical(verts[i], heads[i]) for i in range(n_samples)))
    cv, cj = np.stack(cv), np.stack(cj)  # (N, V+1, 3), (N, 16, 3)
    X = np.concatenate([cv.reshape(n_samples, -1), cj.reshape(n_samples, -1)], axis=1)
    mean = X.mean(axis=0)
    U, S, Vt = np.linalg.svd(X - mean, full_matrices=False)
    std = S / np.sqrt(n_samples - 1)
    dirs = (Vt[:NUM_BETAS] * std[:NUM_BETAS, None]).T  # (D, 10): unit beta = one standard deviation
    # a deterministic sign per component: the largest-magnitude entry positive
    sign = np.sign(dirs[np.abs(dirs).argmax(axis=0), np.arange(NUM_BETAS)])
    dirs = dirs * sign
    nv3 = (n_v + 1) * 3
    v_template = mean[:nv3].reshape(-1, 3)
    j_template = mean[nv3:].reshape(16, 3)
    shapedirs = dirs[:nv3].reshape(n_v + 1, 3, NUM_BETAS)
    jointdirs = dirs[nv3:].reshape(16, 3, NUM_BETAS)
    explained = (S[:NUM_BETAS] ** 2).sum() / (S**2).sum()

    weights = np.concatenate([w16, np.eye(16)[:1]])  # the cap vertex follows the wrist
    mesh = trimesh.Trimesh(v_template, faces_closed, process=False)
    if not mesh.is_watertight:
        raise ValueError("closing the wrist did not give a watertight hand")
    if mesh.volume < 0:
        faces_closed = faces_closed[:, ::-1].copy()
        mesh = trimesh.Trimesh(v_template, faces_closed, process=False)

    # fingertip vertices: furthest along the distal phalanx among the vertices it dominates
    dominant = w21.argmax(axis=1)
    tips = []
    for bone in DISTAL_BONES:
        idx = np.flatnonzero(dominant == bone)
        dip = MANO_HEADS.index(bone)
        d = v_template[idx].mean(axis=0) - j_template[dip]
        tips.append(int(idx[np.argmax((v_template[idx] - j_template[dip]) @ d)]))
    tips = np.array(tips, dtype=np.int64)
    frames = joint_frames(j_template, v_template[tips])

    # parts: palm (wrist joint) or the finger whose joints carry most weight
    groups = np.zeros((n_v + 1, 6))
    groups[:, 0] = weights[:, 0]
    for f_idx, finger in enumerate(FINGERS):
        from graspkit.hand.asset import FINGER_JOINTS

        groups[:, f_idx + 1] = weights[:, list(FINGER_JOINTS[finger])].sum(axis=1)
    parts = groups.argmax(axis=1).astype(np.int64)

    # contact prior: palmar-facing pads of every phalanx and the palm
    normals = mesh.vertex_normals
    dom16 = weights.argmax(axis=1)
    pad_dir = frames[dom16][:, :, 1]  # the spread axis of a finger joint is its palmar (pad) direction
    palm_x = (v_template - j_template[0]) @ np.array([1.0, 0, 0])
    mcp_x = j_template[[1, 4, 7, 10], 0].mean()
    on_palm = (parts == 0) & (normals @ np.array([0, 0, -1.0]) > 0.8) & (palm_x > 0.25 * mcp_x) & (palm_x < 0.95 * mcp_x)
    on_pads = (parts > 0) & (np.einsum("vk,vk->v", normals, pad_dir) > 0.75) & (dom16 > 0)
    contact_prior = np.flatnonzero(on_palm | on_pads)

    poses = {name: angles_to_pose(ang, frames).tolist() for name, ang in CANONICAL_POSES.items()}
    meta = {
        "name": "graspkit-hand",
        "version": "1.0",
        "side": "right",
        "units": "metres",
        "frame": "wrist at origin; +x wrist->middle MCP; +y thumb side; +z back of the hand (palm faces -z)",
        "source": f"anny {getattr(anny, '__version__', '?')}: Anny(rig='anny-hand.R', topology='hand.R', local_changes={list(HAND_TARGETS)})",
        "metacarpals": "merged into the wrist (MANO layout): the palm is rigid",
        "wrist_cap": "one centre vertex fanned over the 20-edge wrist loop, skinned to the wrist",
        "shape_space": {"n_samples": n_samples, "seed": seed, "phenotype_ranges": PHENOTYPE_RANGES, "hand_target_range": TARGET_RANGE,
                        "explained_variance_10": float(explained), "component_std_m": std[:NUM_BETAS].tolist()},
        "canonical_poses_deg": CANONICAL_POSES,
        "canonical_poses": poses,
        "limits_deg": {"note": "see graspkit.hand.anatomy.LIMITS_DEG"},
        "license": "CC0-1.0 (MakeHuman assets, through anny); anny's code is Apache-2.0",
    }
    asset = HandAsset(
        v_template=v_template, faces=faces_closed, weights=weights, shapedirs=shapedirs, j_template=j_template, jointdirs=jointdirs,
        tips=tips, parts=parts, contact_prior=contact_prior, joint_frames=frames, limits=limits_radians(), meta=meta,
    )
    asset.validate("built hand asset")
    log.info("hand asset: %d vertices, %d faces, %d contact-prior vertices, 10 betas explain %.1f%%", len(v_template), len(faces_closed),
             len(contact_prior), 100 * explained)
    return asset
