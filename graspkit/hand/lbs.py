"""lbs
===

Linear blend skinning for a MANO-layout hand, in torch: Rodrigues, forward kinematics along a joint tree, skinning.
Follows the conventions of MANO / smplx (``smplx/lbs.py``): every joint rotation is relative to its parent, expressed
in the rest frame, and applied about the joint's rest position; the root rotation (``global_orient``) is applied
about the root joint, then ``transl`` is added.

Letters: B batch, V vertices, J joints (16), K shape components.
"""

from __future__ import annotations

import torch


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues: (..., 3) axis-angle (radians) -> (..., 3, 3) rotation matrices; differentiable at 0."""
    theta2 = (aa * aa).sum(-1, keepdim=True)  # (..., 1)
    theta = torch.sqrt(theta2 + 1e-24)
    small = theta2 < 1e-12
    # sin(t)/t and (1-cos t)/t^2 with Taylor expansions near zero, so gradients stay finite.
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / torch.where(small, torch.ones_like(theta2), theta2))
    # the cross-product matrix as one product with a constant 0/+-1 matrix (exact: each entry is one component),
    # instead of unbinding and stacking nine tensors: the closing loop calls this hundreds of times on small batches
    K = (aa @ _skew_basis(aa.dtype, aa.device)).reshape(*aa.shape[:-1], 3, 3)  # (..., 3, 3)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand_as(K)
    return eye + a[..., None] * K + b[..., None] * (K @ K)


_SKEW: dict = {}


def _skew_basis(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """(3, 9): v @ it is the row-major cross-product matrix [v]_x = [[0, -z, y], [z, 0, -x], [-y, x, 0]] of v (3,)."""
    key = (dtype, device)
    if key not in _SKEW:
        G = torch.zeros(3, 9, dtype=dtype, device=device)
        for component, entry, sign in ((2, 1, -1.0), (1, 2, 1.0), (2, 3, 1.0), (0, 5, -1.0), (1, 6, -1.0), (0, 7, 1.0)):
            G[component, entry] = sign
        _SKEW[key] = G
    return _SKEW[key]


def matrix_to_axis_angle(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 3) axis-angle (radians, angle in [0, pi]); for data preparation, not gradients."""
    cos = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    angle = torch.acos(cos)
    v = torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = torch.sin(angle)
    axis = v / (2 * sin.clamp_min(1e-12))[..., None]
    # near pi: axis from the symmetric part
    near_pi = angle > 3.14159 - 1e-3
    if near_pi.any():
        S = (R + R.transpose(-1, -2)) / 2 - cos[..., None, None] * torch.eye(3, dtype=R.dtype, device=R.device)
        ax_pi = torch.nn.functional.normalize(S.diagonal(dim1=-2, dim2=-1).clamp_min(0).sqrt() * torch.sign(v + 1e-30), dim=-1)
        axis = torch.where(near_pi[..., None], ax_pi, axis)
    return torch.where((angle < 1e-8)[..., None], v / 2, axis * angle[..., None])


def _chains(parents: torch.Tensor) -> tuple[int, int] | None:
    """(chains, depth) when joints 1..J-1 are ``chains`` consecutive chains of ``depth`` joints each hanging from the
    root (MANO: 5 fingers of 3 joints), else None."""
    key = tuple(int(p) for p in parents)
    if key not in _CHAIN_LAYOUTS:
        layout = None
        J = len(key)
        for depth in range(1, J):
            if (J - 1) % depth == 0 and all(key[j] == (0 if (j - 1) % depth == 0 else j - 1) for j in range(1, J)):
                layout = ((J - 1) // depth, depth)
                break
        _CHAIN_LAYOUTS[key] = layout
    return _CHAIN_LAYOUTS[key]


_CHAIN_LAYOUTS: dict = {}


def rigid_transforms(rot: torch.Tensor, joints: torch.Tensor, parents: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Forward kinematics.

    rot : (B, J, 3, 3) local rotations (joint 0: the global orientation)
    joints : (B, J, 3) rest joint positions, metres
    parents : (J,) long, parents[0] = -1, every parent index smaller than its child
    Returns posed joints (B, J, 3) and the skinning transforms as rotations R (B, J, 3, 3) and translations t (B, J, 3),
    metres, that map a rest point x to R x + t.

    Rotations and translations are chained separately (no 4x4 padding). A tree of equal chains from the root (MANO's
    five fingers) is chained a level at a time, all fingers in one product: 3 small matmuls instead of 15 (the
    closing loop poses small batches hundreds of times, where the per-call cost is the number of operations: 0.70
    -> 0.29 ms for 2 hands, 1.04 -> 0.66 ms for 160; the same values to the bit). Any other tree is chained joint
    by joint, the per-joint tensors from one ``unbind`` (indexing a stacked tensor per joint costs a full-size zero
    gradient per index in the backward pass).
    """
    J = joints.shape[1]
    rel = torch.cat([joints[:, :1], joints[:, 1:] - joints[:, parents[1:]]], dim=1)  # (B, J, 3) offsets from the parent
    layout = _chains(parents)
    if layout is not None:
        B, (n, d) = rot.shape[0], layout
        local = rot[:, 1:].reshape(B, n, d, 3, 3)  # (B, chain, level, 3, 3)
        offset = rel[:, 1:].reshape(B, n, d, 3, 1)
        world_r, world_t = rot[:, :1], rel[:, :1]  # (B, 1, 3, 3), (B, 1, 3): the root, broadcast over the chains
        rs, ts = [], []
        for k in range(d):
            world_t = world_t + (world_r @ offset[:, :, k])[..., 0]
            world_r = world_r @ local[:, :, k]
            rs.append(world_r)
            ts.append(world_t)
        R = torch.cat([rot[:, :1], torch.stack(rs, 2).reshape(B, n * d, 3, 3)], dim=1)
        posed_joints = torch.cat([rel[:, :1], torch.stack(ts, 2).reshape(B, n * d, 3)], dim=1)
    else:
        rots, rels = rot.unbind(1), rel.unbind(1)
        world_r, world_t = [rots[0]], [rels[0]]
        for j in range(1, J):
            p = int(parents[j])
            world_r.append(world_r[p] @ rots[j])
            world_t.append(world_t[p] + (world_r[p] @ rels[j][..., None])[..., 0])
        R = torch.stack(world_r, dim=1)  # (B, J, 3, 3): rest-frame joint -> posed
        posed_joints = torch.stack(world_t, dim=1)
    # subtract the rotated rest joint position so the transform maps rest points (not joint-relative points)
    t = posed_joints - (R @ joints[..., None])[..., 0]
    return posed_joints, R, t


def skin_vertices(v_rest: torch.Tensor, weights: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """LBS: (B, V, 3) rest vertices, (V, J) weights, transforms R (B, J, 3, 3) and t (B, J, 3) -> (B, V, 3) posed."""
    B, J = R.shape[:2]
    # one GEMM for the whole batch: (V, J) @ (J, B * 12), then back to (B, V, 3, 4) blended rows
    flat = torch.cat([R, t[..., None]], dim=-1).reshape(B, J, 12).permute(1, 0, 2).reshape(J, B * 12)
    T = (weights @ flat).reshape(-1, B, 3, 4)  # (V, B, 3, 4), vertex-major as the GEMM wrote it
    # elementwise in the GEMM's layout instead of B * V tiny matmuls (a slow batched GEMM on CPU); the cost is
    # memory traffic, about 2/3 of the layer's forward time at B = 256 (benchmarks/bench_hand.py)
    out = (T[..., :3] * v_rest.transpose(0, 1)[:, :, None, :]).sum(-1) + T[..., 3]  # (V, B, 3)
    return out.transpose(0, 1)


def vertex_normals(verts: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(B, V, 3) unit area-weighted vertex normals of (B, V, 3) vertices with (F, 3) long faces."""
    B, V = verts.shape[:2]
    v0, v1, v2 = verts[:, faces[:, 0]], verts[:, faces[:, 1]], verts[:, faces[:, 2]]
    fn = torch.cross(v1 - v0, v2 - v0, dim=-1)  # (B, F, 3)
    # one scatter for every corner of every face of every hand: index b * V + vertex
    idx = (faces.reshape(1, -1) + V * torch.arange(B, device=verts.device)[:, None]).reshape(-1)  # (B * 3F,)
    src = fn[:, :, None, :].expand(B, faces.shape[0], 3, 3).reshape(-1, 3)  # (B * 3F, 3)
    vn = torch.zeros(B * V, 3, dtype=verts.dtype, device=verts.device).index_add(0, idx, src)
    return torch.nn.functional.normalize(vn.reshape(B, V, 3), dim=-1, eps=1e-12)


def skin_shared_rest(v_rest: torch.Tensor, weights: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """LBS when every hand of the batch has the same rest vertices (one shape, no pose correctives): one GEMM.

    v_rest (V, 3), weights (V, J), R (B, J, 3, 3), t (B, J, 3) -> (B, V, 3). Uses
    ``v'_i = sum_jc (w_vj v_vc) R_bjic + sum_j w_vj t_bji``: the (V, J*4) matrix ``[w_vj v_vc | w_vj]`` is built once and
    the batch is a single (V, J*4) @ (J*4, B*3) product: no per-vertex blended matrix is ever formed.
    """
    B, J = R.shape[:2]
    V = v_rest.shape[0]
    P = torch.cat([(weights[:, :, None] * v_rest[:, None, :]).reshape(V, J * 3), weights], dim=1)  # (V, J*4)
    M = torch.cat([R.permute(1, 3, 0, 2).reshape(J * 3, B * 3), t.permute(1, 0, 2).reshape(J, B * 3)], dim=0)  # (J*4, B*3)
    return (P @ M).reshape(V, B, 3).transpose(0, 1)


def blended_shape_left(v_template: torch.Tensor, shapedirs: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """(V, J*4 + J*3*K) constant left factor of ``skin_blended_shapes`` for a template (V, 3), shape directions
    (V, 3, K) and weights (V, J): ``[w_vj t_vc | w_vj | w_vj S_vck]``."""
    V, J = weights.shape
    K = shapedirs.shape[2]
    rest = (weights[:, :, None] * v_template[:, None, :]).reshape(V, J * 3)
    shape = (weights[:, :, None, None] * shapedirs[:, None, :, :]).reshape(V, J * 3 * K)  # (V, J, 3, K) flattened
    return torch.cat([rest, weights, shape], dim=1)


def skin_blended_shapes(left: torch.Tensor, betas: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """LBS of hands that each have their own shape (no pose correctives), as one GEMM.

    ``left`` from ``blended_shape_left``; betas (B, K), R (B, J, 3, 3), t (B, J, 3) -> (B, V, 3). Skinning is linear
    in the rest vertices ``t_v + sum_k beta_bk S_vk``, so
    ``v'_bi = sum_jc w_vj t_vc R_bjic + sum_j w_vj t_bji + sum_jck (w_vj S_vck) (beta_bk R_bjic)``: the per-vertex
    work is a (V, J*(4+3K)) @ (J*(4+3K), B*3) product whose left factor is a constant of the model, instead of a
    (B, V, 3) shape blend followed by a per-vertex blended transform (memory-bound, and twice again in backward).
    """
    B, J = R.shape[:2]
    V = left.shape[0]
    K = betas.shape[1]
    n_rot = R.permute(1, 3, 0, 2).reshape(J * 3, B * 3)  # [(j, c), (b, i)] = R_bjic
    n_t = t.permute(1, 0, 2).reshape(J, B * 3)
    n_shape = torch.einsum("bk,bjic->jckbi", betas, R).reshape(J * 3 * K, B * 3)
    return (left @ torch.cat([n_rot, n_t, n_shape], dim=0)).reshape(V, B, 3).transpose(0, 1)
