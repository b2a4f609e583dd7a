"""geometry
========

What the grasp optimiser queries: a signed-distance grid of the object with trilinear interpolation (differentiable in
the query points, so normals come from autograd of the grid), and a capsule proxy of the hand (one capsule per phalanx
plus four across the palm) for object-to-hand penetration and self-collision.

Letters: B batch, P query points, C capsules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspkit.hand.asset import FINGER_JOINTS, FINGERS


@dataclass
class CapsuleProxy:
    """Capsules rigidly attached to hand joints: endpoints given as (joint index, local offset) pairs; radius in metres.

    a_joint, b_joint : (C,) joint whose rest position starts / ends the segment (b may be a fingertip: index >= 16)
    radius : (C,) metres
    bone : (C,) the joint whose rotation carries the capsule (for self-collision masking of neighbours)
    """

    a_idx: torch.Tensor
    b_idx: torch.Tensor
    radius: torch.Tensor
    bone: torch.Tensor

    @classmethod
    def from_model(cls, model) -> "CapsuleProxy":
        """Fit radii to the rest-pose vertices each capsule's bone dominates (median distance to the segment)."""
        a = model.asset
        kp_joints = np.concatenate([a.j_template, a.v_template[a.tips]])  # (21, 3): 16 joints then 5 tips (FINGERS order)
        dom = a.weights.argmax(1)
        A, Bi, R, bone = [], [], [], []

        def fit(i, j, verts):
            p, q = kp_joints[i], kp_joints[j]
            d = q - p
            t = np.clip((verts - p) @ d / (d @ d), 0, 1)
            return float(np.median(np.linalg.norm(verts - (p + t[:, None] * d), axis=1)))

        for f_idx, finger in enumerate(FINGERS):
            chain = list(FINGER_JOINTS[finger]) + [16 + f_idx]
            for k in range(3):
                j = chain[k]
                A.append(j), Bi.append(chain[k + 1]), bone.append(j), R.append(fit(j, chain[k + 1], a.v_template[dom == j]))
        palm = a.v_template[dom == 0]
        for mcp in (1, 4, 10, 7):  # wrist -> each finger's MCP
            A.append(0), Bi.append(mcp), bone.append(0)
            R.append(0.8 * fit(0, mcp, palm))
        t = lambda x, dt=torch.long: torch.as_tensor(np.asarray(x), dtype=dt)  # noqa: E731
        return cls(t(A), t(Bi), t(R, model.v_template.dtype), t(bone))

    def segments(self, joints: torch.Tensor, tips: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, 3) segment starts and ends from posed (B, 16, 3) joints and (B, 5, 3) tips."""
        kp = torch.cat([joints, tips], dim=1)
        return kp[:, self.a_idx], kp[:, self.b_idx]

    def signed_distance(self, points: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """(B, P) min over capsules of (distance to the segment - radius), metres; points (B, P, 3)."""
        d = b - a  # (B, C, 3)
        ap = points[:, :, None] - a[:, None]  # (B, P, C, 3)
        t = ((ap * d[:, None]).sum(-1) / (d * d).sum(-1).clamp_min(1e-12)[:, None]).clamp(0, 1)
        dist = (ap - t[..., None] * d[:, None]).norm(dim=-1) - self.radius  # (B, P, C)
        return dist.min(dim=-1).values


def finger_pads(model) -> dict[str, np.ndarray]:
    """Contact-prior vertex ids on the distal pad of each finger (FINGERS names; all of a finger's prior vertices
    where its distal phalanx has none), and the palm's under "palm"."""
    a = model.asset
    dom, prior = np.asarray(a.weights).argmax(1), np.asarray(a.contact_prior)
    pads = {}
    for k, f in enumerate(FINGERS):
        own = prior[a.parts[prior] == k + 1]
        distal = own[dom[own] == FINGER_JOINTS[f][2]]
        pads[f] = distal if len(distal) else own
    pads["palm"] = prior[a.parts[prior] == 0]
    return pads
