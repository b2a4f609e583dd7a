"""model
=====

``HandModel``: a batched, differentiable torch layer with MANO's interface over a :class:`HandAsset` (graspkit's
bundled hand, or a user's own MANO through :meth:`HandModel.from_mano`).

Conventions (those of MANO / smplx):

* ``hand_pose`` (B, 45): axis-angle of joints 1..15, each relative to its parent, in the rest frame.
* ``global_orient`` (B, 3): axis-angle of the wrist, applied about the *shaped rest wrist joint* J_0(beta);
  ``transl`` (B, 3) is added afterwards. So ``v = R (v_rest - J_0) + J_0 + transl`` for a rigid hand.
* ``betas`` (B, 10): shape coefficients, beta ~ N(0, I) gives plausible adult hands.
* Left hands are mirror images of right hands across the canonical y = 0 plane (the thumb side flips): a left model
  maps its parameters to right-hand ones (axis-angle (x, y, z) -> (-x, y, -z), translation y -> -y), poses the right
  hand and mirrors the result, with faces re-wound so normals stay outward.

Letters: B batch, V vertices, F faces, J = 16 joints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.hand import lbs
from graspkit.hand.asset import KEYPOINT_ORDER, NUM_BETAS, NUM_JOINTS, PARENTS, HandAsset, load_bundled_asset
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL

Side = Literal["right", "left"]
#: Mirror of the canonical frame for left hands (flip the thumb-side axis y).
MIRROR = np.diag([1.0, -1.0, 1.0])
#: What the mirror does to an axis-angle vector: det(S) * S @ omega.
AA_MIRROR = np.array([-1.0, 1.0, -1.0])


@dataclass
class HandOutput:
    """Posed hands, metres.

    vertices : (B, V, 3)
    joints : (B, 16, 3) MANO order
    keypoints : (B, 21, 3) the field's 21-keypoint order (wrist, thumb, index, middle, ring, little; tips last in each)
    faces : (F, 3) long
    vertex_normals : (B, V, 3) unit, outward; computed on first access (differentiable), since most callers
        (keypoint losses, penetration tests on vertices) never need them and they cost more than the skinning
    """

    vertices: torch.Tensor
    joints: torch.Tensor
    keypoints: torch.Tensor
    faces: torch.Tensor
    _normals: torch.Tensor | None = field(default=None, repr=False)

    @property
    def vertex_normals(self) -> torch.Tensor:
        if self._normals is None:
            self._normals = lbs.vertex_normals(self.vertices, self.faces)
        return self._normals


@dataclass
class RestShapes:
    """Hands' shaped rest pose, computed once for hands posed many times with the same shape (the synthesizer's and
    the sampler's closing loop: ``HandModel.forward(rest=...)`` then skips the shape blend and skins each hand's own rest
    vertices, a (V, J) @ (J, B * 12) product instead of the (V, J * 34) @ (J * 34, B * 3) one of a shape per hand).

    betas : (B, 10)
    vertices : (B, K, 3) metres, the rest vertices ``ids`` followed by the 5 fingertips (K = len(ids) + 5), or all V
        vertices when ``ids`` is None
    joints : (B, J, 3) metres, the shaped rest joints
    ids : (K - 5,) long or None
    """

    betas: torch.Tensor
    vertices: torch.Tensor
    joints: torch.Tensor
    ids: torch.Tensor | None = None

    def __getitem__(self, index) -> "RestShapes":
        """The hands ``index`` (a (b,) long tensor, a slice or a boolean mask)."""
        return RestShapes(self.betas[index], self.vertices[index], self.joints[index], self.ids)

    def __len__(self) -> int:
        return int(self.betas.shape[0])


class HandModel(torch.nn.Module):
    """MANO-layout hand layer.

    Parameters
    ----------
    asset : the arrays (default: graspkit's bundled hand).
    side : "right" or "left" (mirrored right hand).
    dtype : torch.float32 or torch.float64.
    use_pca, num_pca_comps, hands_components, hands_mean, flat_hand_mean : MANO's pose PCA option. With use_pca the
        ``hand_pose`` argument holds ``num_pca_comps`` coefficients of ``hands_components`` (45, 45); unless
        ``flat_hand_mean``, ``hands_mean`` (45,) is added to every pose (MANO's relaxed mean pose).
    """

    NUM_JOINTS = NUM_JOINTS
    NUM_BETAS = NUM_BETAS

    def __init__(
        self,
        asset: HandAsset | None = None,
        side: Side = "right",
        dtype: torch.dtype = torch.float32,
        use_pca: bool = False,
        num_pca_comps: int = 45,
        hands_components: np.ndarray | None = None,
        hands_mean: np.ndarray | None = None,
        flat_hand_mean: bool = True,
    ):
        super().__init__()
        asset = asset or load_bundled_asset()
        if side not in ("right", "left"):
            raise InputError(f"side must be 'right' or 'left', got {side!r}")
        self.asset, self.side = asset, side
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        self.register_buffer("v_template", t(asset.v_template))  # (V, 3)
        self.register_buffer("shapedirs", t(asset.shapedirs[:, :, :NUM_BETAS]))  # (V, 3, K)
        self.register_buffer("j_template", t(asset.j_template))  # (J, 3)
        self.register_buffer("jointdirs", t(asset.jointdirs[:, :, :NUM_BETAS]))  # (J, 3, K)
        w = np.asarray(asset.weights, dtype=np.float64)
        self.register_buffer("weights", t(w / w.sum(axis=1, keepdims=True)))  # (V, J), rows sum to 1 in this dtype
        self.register_buffer("posedirs", t(asset.posedirs) if asset.posedirs is not None else None)  # (V, 3, 135)
        faces = torch.as_tensor(asset.faces, dtype=torch.long)
        self.register_buffer("faces", faces if side == "right" else faces[:, [0, 2, 1]].contiguous())
        self.register_buffer("parents", torch.as_tensor(PARENTS))
        self.register_buffer("tips", torch.as_tensor(asset.tips, dtype=torch.long))
        self.register_buffer("keypoint_order", torch.as_tensor(KEYPOINT_ORDER))
        self.use_pca, self.num_pca_comps, self.flat_hand_mean = use_pca, num_pca_comps, flat_hand_mean
        comps = np.eye(45) if hands_components is None else np.asarray(hands_components)
        self.register_buffer("hands_components", t(comps[:num_pca_comps]))  # (C, 45)
        mean = np.zeros(45) if (flat_hand_mean or hands_mean is None) else np.asarray(hands_mean)
        self.register_buffer("pose_mean", t(mean))  # (45,)
        self.register_buffer("mirror", t(MIRROR))
        self.register_buffer("aa_mirror", t(AA_MIRROR))

    def _blend_left(self) -> torch.Tensor:
        """The constant left factor of ``lbs.skin_blended_shapes`` (built on first use, then kept)."""
        cached = getattr(self, "_blend_left_cache", None)
        if cached is None or cached.dtype != self.v_template.dtype or cached.device != self.v_template.device:
            cached = lbs.blended_shape_left(self.v_template, self.shapedirs, self.weights)
            self._blend_left_cache = cached
        return cached

    def _blend_left_rows(self, ids: torch.Tensor) -> torch.Tensor:
        """Rows ``ids`` of ``_blend_left`` (the last subset asked for is kept: optimisers and the closing ask for the
        same vertices at every step)."""
        key = (ids.numel(), hash(ids.numpy().tobytes()) if ids.device.type == "cpu" else ids.data_ptr())
        cached = getattr(self, "_blend_rows_cache", None)
        left = self._blend_left()
        if cached is None or cached[0] != key or cached[1].dtype != left.dtype or cached[1].device != left.device:
            cached = (key, left[ids].contiguous())
            self._blend_rows_cache = cached
        return cached[1]

    def rest_shapes(self, betas, vertex_ids: torch.Tensor | None = None) -> RestShapes:
        """The shaped rest hands of betas (B, 10) for ``forward(rest=...)``: every vertex, or the subset
        ``vertex_ids`` (K,) long (and the fingertips, for the keypoints)."""
        betas = self._batch(betas, NUM_BETAS, "betas", 1)  # (B, 10), validated; None: one mean hand
        ids = None if vertex_ids is None else torch.as_tensor(vertex_ids, dtype=torch.long)
        rows = slice(None) if ids is None else torch.cat([ids, self.tips])
        K = self.shapedirs.shape[2]
        sd = self.shapedirs[rows]  # (K', 3, 10)
        v = self.v_template[rows] + (betas @ sd.reshape(-1, K).T).reshape(len(betas), -1, 3)  # (B, K', 3)
        j = self.j_template + (betas @ self.jointdirs.reshape(-1, K).T).reshape(len(betas), NUM_JOINTS, 3)
        return RestShapes(betas, v, j, ids)

    # ------------------------------------------------------------------------------------------------------------
    @classmethod
    def from_mano(cls, path, side: Side | None = None, use_pca: bool = False, num_pca_comps: int = 6, flat_hand_mean: bool = True,
                  dtype: torch.dtype = torch.float32) -> "HandModel":
        """A user's own ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` (read without chumpy). MANO_LEFT is used as-is (no mirroring)."""
        from graspkit.hand.mano import asset_from_mano

        asset, extra = asset_from_mano(path)
        model = cls(asset, side="right", dtype=dtype, use_pca=use_pca, num_pca_comps=num_pca_comps,
                    hands_components=extra["hands_components"], hands_mean=extra["hands_mean"], flat_hand_mean=flat_hand_mean)
        model.side = side or extra["side"]
        return model

    @property
    def mirrored(self) -> bool:
        """A left hand posed as the mirror of a right-hand asset (see the module docstring)."""
        return self.side == "left" and self.asset.meta.get("side", "right") == "right"

    @property
    def num_vertices(self) -> int:
        return int(self.v_template.shape[0])

    def _batch(self, x: torch.Tensor | None, n: int, name: str, B: int) -> torch.Tensor:
        if x is None:
            return torch.zeros(B, n, dtype=self.v_template.dtype, device=self.v_template.device)
        x = torch.as_tensor(x, dtype=self.v_template.dtype, device=self.v_template.device)
        if x.ndim == 1:
            x = x[None]
        if x.ndim != 2 or x.shape[1] != n:
            raise InputError(f"{name} must be (B, {n}), got {tuple(x.shape)}")
        return x.expand(B, n) if x.shape[0] == 1 and B > 1 else x

    def forward(self, hand_pose=None, betas=None, global_orient=None, transl=None, vertex_ids: torch.Tensor | None = None,
                rest: RestShapes | None = None) -> HandOutput:
        """Pose hands; every argument optional (zeros) and broadcast from batch 1. See the module docstring.

        ``vertex_ids`` (K,) long: skin only these vertices (``vertices`` is then (B, K, 3) and has no faces; keypoints are
        still exact), for optimisers that need a subset of the surface.
        ``rest``: the hands' ``rest_shapes`` (instead of ``betas`` and ``vertex_ids``, which it carries): the same
        hands as from their betas, to rounding, without blending their shapes again.
        """
        if rest is not None:
            betas, vertex_ids = rest.betas, rest.ids
        n_pose = self.num_pca_comps if self.use_pca else 45
        given = [torch.as_tensor(x) for x in (hand_pose, betas, global_orient, transl) if x is not None]
        B = max([1] + [x.reshape(-1, x.shape[-1]).shape[0] for x in given])
        hand_pose = self._batch(hand_pose, n_pose, "hand_pose", B)
        given_betas = betas
        betas = self._batch(betas, NUM_BETAS, "betas", B)  # validates the shape first
        # one row of betas for the whole batch: every hand has the same rest shape
        shared_shape = rest is None and (given_betas is None or torch.as_tensor(given_betas).numel() == NUM_BETAS)
        global_orient = self._batch(global_orient, 3, "global_orient", B)
        transl = self._batch(transl, 3, "transl", B)
        if self.use_pca:
            hand_pose = hand_pose @ self.hands_components  # (B, 45)
        hand_pose = hand_pose + self.pose_mean
        if self.mirrored:
            hand_pose = (hand_pose.reshape(B, 15, 3) * self.aa_mirror).reshape(B, 45)
            global_orient = global_orient * self.aa_mirror
            transl = transl * torch.diagonal(self.mirror)
        V, K = self.shapedirs.shape[0], self.shapedirs.shape[2]
        if rest is not None:
            v_shaped, j_rest = rest.vertices.expand(B, -1, 3), rest.joints.expand(B, NUM_JOINTS, 3)  # (B, K or V, 3), (B, J, 3)
        else:
            rows = betas[:1] if shared_shape else betas  # one shared shape: blend it once, not B times
            v_shaped = self.v_template + (rows @ self.shapedirs.reshape(-1, K).T).reshape(len(rows), V, 3)  # (B or 1, V, 3)
            j_rest = self.j_template + (betas @ self.jointdirs.reshape(-1, K).T).reshape(B, NUM_JOINTS, 3)  # (B, J, 3)
        full = torch.cat([global_orient, hand_pose], dim=1).reshape(B, NUM_JOINTS, 3)
        rot = lbs.axis_angle_to_matrix(full)  # (B, J, 3, 3)
        rest_rows = slice(None) if rest is None or rest.ids is None else torch.cat([rest.ids, self.tips])
        if self.posedirs is not None:
            eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
            feat = (rot[:, 1:] - eye).reshape(B, -1)  # (B, 135)
            v_shaped = v_shaped + torch.einsum("bp,vdp->bvd", feat, self.posedirs[rest_rows])  # (B, V or K, 3)
        joints, R, t = lbs.rigid_transforms(rot, j_rest, self.parents)
        if vertex_ids is not None:
            ids = torch.cat([torch.as_tensor(vertex_ids, dtype=torch.long), self.tips])
            if rest is not None:  # the rest shapes of the subset: skinned as they are
                sub = lbs.skin_vertices(v_shaped, self.weights[ids], R, t) + transl[:, None]
            elif shared_shape and self.posedirs is None:
                sub = lbs.skin_shared_rest(v_shaped[0, ids], self.weights[ids], R, t) + transl[:, None]
            elif self.posedirs is None:  # a shape per hand: the one-GEMM path on the rows of the subset
                sub = lbs.skin_blended_shapes(self._blend_left_rows(ids), betas, R, t) + transl[:, None]
            else:
                sub = lbs.skin_vertices(v_shaped.expand(B, V, 3)[:, ids], self.weights[ids], R, t) + transl[:, None]
            joints = joints + transl[:, None]
            if self.mirrored:
                sub, joints = sub @ self.mirror, joints @ self.mirror
            K = len(ids) - 5
            keypoints = torch.cat([joints, sub[:, K:]], dim=1)[:, self.keypoint_order]
            return HandOutput(sub[:, :K], joints, keypoints, torch.zeros(0, 3, dtype=torch.long))
        # the weights sum to 1, so adding transl to every joint's transform adds it to every vertex (no (B, V, 3) pass)
        t = t + transl[:, None]
        if rest is not None:
            verts = lbs.skin_vertices(v_shaped, self.weights, R, t)
        elif shared_shape and self.posedirs is None:
            verts = lbs.skin_shared_rest(v_shaped[0], self.weights, R, t)  # one rest shape: the one-GEMM path
        elif self.posedirs is None:
            verts = lbs.skin_blended_shapes(self._blend_left(), betas, R, t)  # a shape per hand, still one GEMM
        else:
            verts = lbs.skin_vertices(v_shaped.expand(B, V, 3), self.weights, R, t)
        joints = joints + transl[:, None]
        if self.mirrored:
            verts = verts @ self.mirror
            joints = joints @ self.mirror
        keypoints = torch.cat([joints, verts[:, self.tips]], dim=1)[:, self.keypoint_order]  # (B, 21, 3)
        return HandOutput(verts, joints, keypoints, self.faces)

    def pose_grasps(self, params, vertex_ids: torch.Tensor | None = None) -> HandOutput:
        """Hands of grasps in the 61-D layout (``graspkit.hand.params``): params (B, 61) -> ``forward`` of its betas,
        global_orient, hand_pose and transl (a shape per hand); ``vertex_ids``: pose only these vertices."""
        p = torch.as_tensor(params, dtype=self.v_template.dtype, device=self.v_template.device)
        return self(hand_pose=p[:, HAND_POSE], betas=p[:, BETAS], global_orient=p[:, GLOBAL_ORIENT], transl=p[:, TRANSL], vertex_ids=vertex_ids)

    def canonical_pose(self, name: str) -> torch.Tensor:
        """(45,) hand_pose of a named canonical grasp (see ``canonical_pose_names``)."""
        poses = self.asset.meta.get("canonical_poses", {})
        if name not in poses:
            raise InputError(f"unknown canonical grasp {name!r}; this hand has: {', '.join(sorted(poses)) or 'none'}")
        return torch.as_tensor(poses[name], dtype=self.v_template.dtype)

    @property
    def canonical_pose_names(self) -> list[str]:
        return sorted(self.asset.meta.get("canonical_poses", {}))

    def to_trimesh(self, out: HandOutput, index: int = 0):
        """One posed hand of a batch as a trimesh.Trimesh (metres)."""
        import trimesh

        return trimesh.Trimesh(out.vertices[index].detach().cpu().numpy().astype(np.float64), out.faces.cpu().numpy(), process=False)
