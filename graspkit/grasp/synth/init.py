"""init
====

Initial hand placements for grasp synthesis: a canonical grasp pose with the palm facing the object's surface, at a
stand-off along the outward normal of its inflated convex hull, with a random roll about that normal
(as DexGraspNet initialises its optimisation: Wang et al. 2023, section 3.2). These are starting points for the optimiser, not grasps: they float or
penetrate, and ``graspkit eval`` measures them as such.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.errors import InputError


@dataclass
class InitConfig:
    """How initial placements are drawn."""

    #: Distance from the hull surface to the palm centre along the outward normal, metres.
    standoff_m: float = 0.03
    #: Canonical grasp types drawn uniformly (names of the hand's canonical poses).
    grasp_types: tuple[str, ...] = ("medium_wrap", "power_sphere", "large_diameter", "precision", "tripod", "pinch")
    #: Shape coefficients of the hand (0: the mean hand).
    betas: tuple[float, ...] = ()
    #: Roll the hand so the fingers run across the object's major axis (they wrap around its girth); random roll when
    #: False or where the approach is along that axis.
    wrap_major_axis: bool = True
    #: Random roll jitter around the wrapping direction, radians (+-25 degrees).
    roll_jitter: float = 0.44


def _rotation_palm_to(normal: np.ndarray, roll: float, ref: np.ndarray | None = None) -> np.ndarray:
    """(3, 3) rotation taking the hand's palm normal (-z) to -normal and its finger axis (+x) to a tangent at ``roll``
    from the tangent ``normal x ref`` (``ref``: the object's major axis, or any axis not along the normal)."""
    n = normal / np.linalg.norm(normal)
    a = ref if ref is not None and np.linalg.norm(np.cross(n, ref)) > 0.3 else (np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0]))
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    x = np.cos(roll) * t1 + np.sin(roll) * t2  # fingers along the surface
    z = n  # back of the hand away from the object: the palm (-z) faces it
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def initial_placements(mesh, model, n: int, rng: np.random.Generator, config: InitConfig | None = None):
    """``n`` initial placements of ``model`` (a HandModel) around ``mesh`` (metres): a GraspSet."""
    import torch
    from scipy.spatial.transform import Rotation

    from graspkit.hand import hand_model_info
    from graspkit.hand.params import GraspSet

    cfg = config or InitConfig()
    unknown = [g for g in cfg.grasp_types if g not in model.canonical_pose_names]
    if unknown:
        raise InputError(f"unknown grasp types {unknown}; the hand has {model.canonical_pose_names}")
    hull = mesh.convex_hull
    hv = np.asarray(hull.vertices)
    major = np.linalg.svd(hv - hv.mean(axis=0), full_matrices=False)[2][0]  # the object's longest principal axis
    pts, fidx = hull.sample(n, return_index=True, seed=int(rng.integers(2**31)))
    normals = hull.face_normals[fidx]
    asset = model.asset
    palm_prior = asset.contact_prior[asset.parts[asset.contact_prior] == 0]
    betas = np.zeros(10)
    betas[: len(cfg.betas)] = cfg.betas
    types = [cfg.grasp_types[i] for i in rng.integers(len(cfg.grasp_types), size=n)]
    params = np.zeros((n, 61))
    with torch.no_grad():
        rest = model(betas=torch.as_tensor(betas, dtype=model.v_template.dtype)[None])
    j0 = rest.joints[0, 0].numpy().astype(np.float64)
    for i in range(n):
        pose = model.canonical_pose(types[i]).numpy().astype(np.float64)
        with torch.no_grad():
            out = model(hand_pose=torch.as_tensor(pose, dtype=model.v_template.dtype)[None],
                        betas=torch.as_tensor(betas, dtype=model.v_template.dtype)[None])
        palm_c = out.vertices[0, palm_prior].numpy().astype(np.float64).mean(axis=0)
        if cfg.wrap_major_axis:
            roll = rng.choice([0.0, np.pi]) + rng.uniform(-cfg.roll_jitter, cfg.roll_jitter)
            R = _rotation_palm_to(normals[i], roll, major)
        else:
            R = _rotation_palm_to(normals[i], rng.uniform(0, 2 * np.pi))
        target = pts[i] + cfg.standoff_m * normals[i]
        transl = target - (R @ (palm_c - j0) + j0)  # global_orient rotates about the rest wrist joint J0
        params[i] = np.concatenate([betas, Rotation.from_matrix(R).as_rotvec(), pose, transl])
    return GraspSet(params, hand_model_info(model), types)
