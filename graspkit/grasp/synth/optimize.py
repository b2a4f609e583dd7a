"""optimize
========

The energy optimiser of grasp synthesis (``SynthConfig.method="optimize"``; the entry point is
``graspkit.grasp.synth.api.synthesize``). The optimiser: a differentiable energy (after DexGraspNet, Wang et al. 2023,
section 3, and Liu et al. 2021, "Synthesizing Diverse and Physically Stable Grasps", sized for a CPU).

Energy per grasp (all lengths in mm inside the energy so the weights are comparable):

* ``dis``: SmoothL1 of the object SDF at the chosen contact vertices towards -1.5 mm (slightly inside: a squeeze);
* ``fc``: force closure, ||sum n_i||^2 + ||sum (x_i - c)/L x n_i||^2 with unit object normals n_i at the contacts;
* ``pen``: hand points inside the object (sum of depths, SDF grid); ``opn``: object points inside the hand's capsules;
* ``spen``: self-collision between capsules of different fingers; ``lim``: joint-limit hinge (rad^2);
* ``prior``: squared anatomical distance to the grasp type's canonical pose, sigma ``prior_sigma_rad``.

Schedule: Adam with a cosine learning-rate decay and annealed Gaussian noise on the pose (a Langevin-flavoured
exploration) for the first ``noise_frac`` of the iterations. Contacts are drawn per grasp from the palmar pads of the
fingers the grasp type uses (plus palm pads for power grasps) and kept fixed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from graspkit.grasp.geometry import finger_pads
from graspkit.grasp.types import TYPE_CONTACTS
from graspkit.hand.anatomy import limit_violation, pose_to_angles
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL
from graspkit.nn.schedule import lr_at

if TYPE_CHECKING:
    from graspkit.grasp.synth.config import SynthConfig


def contact_distance(sd_mm: torch.Tensor, mask: torch.Tensor, target_mm: float) -> torch.Tensor:
    """(B,) SmoothL1 (beta 1 mm) of the contacts' SDF (B, K) in mm towards ``target_mm``, masked (B, K)."""
    loss = torch.nn.functional.smooth_l1_loss(sd_mm, torch.full_like(sd_mm, target_mm), reduction="none")
    return (loss * mask.to(sd_mm.dtype)).sum(1)


def force_closure(x: torch.Tensor, n: torch.Tensor, center: torch.Tensor, size: float) -> torch.Tensor:
    """(B,) ||sum n_i||^2 + ||sum ((x_i - c) / L) x n_i||^2 for contacts x (B, K, 3) with unit normals n (B, K, 3); masked
    contacts carry n = 0. Zero when equal normal forces balance in net force and torque."""
    r = (x - center) / size
    return n.sum(1).square().sum(-1) + torch.cross(r, n, dim=-1).sum(1).square().sum(-1)


def inside_depth(sd_m: torch.Tensor) -> torch.Tensor:
    """(B,) summed depth of points inside a solid, mm, from their signed distances (B, P), metres (negative inside):
    the two penetration terms (hand points in the object's SDF, object points in the hand's capsules)."""
    return torch.relu(-sd_m * 1000.0).sum(1)


def self_penetration(spheres: torch.Tensor, radius: torch.Tensor, pairs: torch.Tensor) -> torch.Tensor:
    """(B,) summed overlap, mm, of the spheres (B, C, S, 3) (S per capsule, metres; capsule c has radius (C,)[c])
    between capsule pairs (P, 2): every sphere of one against every sphere of the other."""
    pa, pb = spheres[:, pairs[:, 0]], spheres[:, pairs[:, 1]]  # (B, P, S, 3)
    d = (pa[:, :, :, None] - pb[:, :, None]).norm(dim=-1)  # (B, P, S, S)
    rr = (radius[pairs[:, 0]] + radius[pairs[:, 1]])[None, :, None, None]
    return torch.relu(rr - d).sum((1, 2, 3)) * 1000.0


def pose_prior(ang: torch.Tensor, sigma_rad: float) -> torch.Tensor:
    """(B,) squared Mahalanobis distance of anatomical angle offsets (B, 15, 3), radians, from the grasp type's
    canonical pose under an isotropic Gaussian of std ``sigma_rad``."""
    return (ang / sigma_rad).square().sum((-1, -2))


class _Problem:
    """Per-object, per-hand structures of the energy."""

    def __init__(self, model, mesh, cfg: SynthConfig, rng: np.random.Generator):
        from graspkit.geometry.sdf import SDFGrid
        from graspkit.grasp.geometry import CapsuleProxy

        dt = model.v_template.dtype
        self.model, self.cfg = model, cfg
        self.sdf = SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, cfg.sdf_margin, dtype=dt)
        self.center = torch.as_tensor(mesh.bounds.mean(axis=0), dtype=dt)
        self.size = float(mesh.extents.max())
        pts, _ = mesh.sample(cfg.object_points, return_index=True, seed=int(rng.integers(2**31)))
        self.obj_points = torch.as_tensor(pts, dtype=dt)
        self.caps = CapsuleProxy.from_model(model)
        self.hand_ids = torch.arange(0, model.num_vertices, cfg.hand_stride)
        self.candidates = finger_pads(model)
        # capsule pairs on different fingers (the last four capsules are the palm's, left out)
        finger_of = torch.arange(15) // 3
        self.pairs = torch.tensor([(i, j) for i in range(15) for j in range(i + 1, 15) if finger_of[i] != finger_of[j]])

    def contacts_for(self, types: list[str], rng: np.random.Generator) -> torch.Tensor:
        """(B, 6) vertex ids (repeated when a type has fewer than 6 contacts) and (B, 6) mask."""
        ids, mask = np.zeros((len(types), 6), dtype=np.int64), np.zeros((len(types), 6), dtype=bool)
        for b, t in enumerate(types):
            fingers = TYPE_CONTACTS[t]
            for k, f in enumerate(fingers):
                ids[b, k] = rng.choice(self.candidates[f])
                mask[b, k] = True
        return torch.as_tensor(ids), torch.as_tensor(mask)

    def energy(self, hp, go, tr, contact_ids, contact_mask, type_pose) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        B = hp.shape[0]
        ids = torch.cat([self.hand_ids, contact_ids.reshape(-1).unique()])
        out = self.model(hand_pose=hp, global_orient=go, transl=tr, vertex_ids=ids)
        hv = out.vertices[:, : len(self.hand_ids)]
        lookup = {int(v): i for i, v in enumerate(ids.tolist())}
        cidx = torch.tensor([[lookup[int(v)] for v in row] for row in contact_ids.tolist()])
        x = torch.gather(out.vertices, 1, cidx[..., None].expand(B, cidx.shape[1], 3))  # (B, 6, 3)
        m = contact_mask.to(hp.dtype)
        sd_c = self.sdf(x) * 1000.0  # mm
        e_dis = contact_distance(sd_c, contact_mask, cfg.contact_target_mm)
        e_fc = force_closure(x, self.sdf.normals(x) * m[..., None], self.center, self.size)
        e_pen = inside_depth(self.sdf(hv))
        tips = out.keypoints[:, [4, 8, 12, 16, 20]]
        a, b = self.caps.segments(out.joints, tips)
        e_opn = inside_depth(self.caps.signed_distance(self.obj_points.expand(B, -1, -1), a, b))
        mids = torch.stack([a, 0.5 * (a + b), b], dim=2)[:, :15]  # (B, 15, 3, 3) three spheres per finger capsule
        e_spen = self_penetration(mids, self.caps.radius[:15], self.pairs)
        frames, limits = self.model.asset.joint_frames, self.model.asset.limits
        e_lim = limit_violation(hp, frames, limits)
        e_prior = pose_prior(pose_to_angles(hp - type_pose, frames), cfg.prior_sigma_rad)
        terms = {"dis": e_dis, "fc": e_fc, "pen": e_pen, "opn": e_opn, "spen": e_spen, "lim": e_lim, "prior": e_prior}
        terms["total"] = (cfg.w_dis * e_dis + cfg.w_fc * e_fc + cfg.w_pen * e_pen + cfg.w_opn * e_opn + cfg.w_spen * e_spen
                          + cfg.w_lim * e_lim + cfg.w_prior * e_prior)
        return terms


def optimise(problem: _Problem, grasps, rng: np.random.Generator, log_every: int = 0) -> tuple[np.ndarray, dict]:
    """Optimise a GraspSet of initial placements; returns (N, 61) parameters and the final energy terms (numpy)."""
    cfg = problem.cfg
    model = problem.model
    dt = model.v_template.dtype
    p = torch.as_tensor(grasps.params, dtype=dt)
    hp = (p[:, HAND_POSE] + torch.as_tensor(rng.normal(size=(len(p), 45)) * cfg.init_pose_noise, dtype=dt)).clone().requires_grad_()
    go = p[:, GLOBAL_ORIENT].clone().requires_grad_()
    tr_dm = (p[:, TRANSL] * 10).clone().requires_grad_()  # decimetres: a comparable step size to radians
    type_pose = torch.stack([model.canonical_pose(t) for t in grasps.grasp_type]).to(dt)
    cids, cmask = problem.contacts_for(grasps.grasp_type, rng)
    opt = torch.optim.Adam([hp, go, tr_dm], lr=cfg.lr)
    gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
    for it in range(cfg.iterations):
        for g_ in opt.param_groups:
            g_["lr"] = lr_at(it, cfg.iterations, cfg.lr, 0.1)
        opt.zero_grad()
        terms = problem.energy(hp, go, tr_dm / 10, cids, cmask, type_pose)
        terms["total"].sum().backward()
        opt.step()
        if it < cfg.noise_frac * cfg.iterations:
            scale = cfg.noise_std * (1 - it / (cfg.noise_frac * cfg.iterations))
            with torch.no_grad():
                hp.add_(torch.randn(hp.shape, generator=gen, dtype=dt) * scale)
    with torch.no_grad():
        terms = problem.energy(hp, go, tr_dm / 10, cids, cmask, type_pose)
    params = torch.cat([p[:, BETAS], go.detach(), hp.detach(), tr_dm.detach() / 10], dim=1).numpy().astype(np.float64)
    return params, {k: v.numpy() for k, v in terms.items()}
