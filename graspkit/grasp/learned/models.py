"""grasp
=====

The learned grasp samplers, on graspkit's hand (MANO's layout; ``graspkit.hand.HandModel``):

* ``DVQVAE`` (``kind="dvqvae2"`` with Mesh UFormer object encoders, ``kind="dvqvae"`` with PointNets, the conference
  version and the paper's ablation): two object encoders give a type feature z_t (quantized to an index of a K=128
  codebook, the prior's condition; the decoder gets z_t itself, as the paper and the release do) and a pose feature
  z_p; six part encoders (palm and five fingers, the hand asset's own part labels) over the hand vertices,
  each quantized by its own K=128 codebook; the posture decoder maps [codes, z_t] to betas and hand_pose, corrected by
  the skeletal gate ``pose + G(theta) * T(pose)`` (eq. 5-7; G a sigmoid, so bounded in (0, 1); T a one-layer
  transformer over the 15 joints' axis-angles; theta the interior angles at the 15 finger joints); the hand posed at
  the identity is re-encoded with its gradient stopped (sg(z_h)) and decoded with z_p to global_orient and transl.
* ``GatedPixelCNN`` prior (``graspkit.nn.layers``) over the 3x3 grid [[o, thumb, index], [o, middle, ring], [o, little,
  palm]], o the object index, given (not sampled) and also the class label.
* ``GraspCVAE`` (GraspTTA's conditional VAE, ``hwjiang1510/GraspTTA``) on the same PointNet object encoder: hand
  vertices and object feature to a 64-D Gaussian latent, decoder [z, object feature] to the hand.

Losses (``grasp_losses``), all lengths in cm so the terms are comparable: L_E (commitment; the codebooks follow by
EMA), L_posture (MSE on betas and hand_pose), L_position (MSE on the rotation matrix and on transl), L_v (mean squared
vertex error), L_c (squared distance from each ground-truth contact point of the object to the nearest contact-prior
vertex of the hand, averaged over the contact points; the release's ``CMap_loss3``), L_p (hand vertices inside the
object: squared depth below the nearest object point's tangent plane, summed over the hand), and for the CVAE the KL
term.

Where this departs from the paper, and why:

* Rotations are decoded as the 6-D representation (Zhou et al. 2019) and turned into axis-angle for the 61-D layout:
  axis-angle regression is discontinuous, and training sees every object rotation (the augmentation).
* The object encoders see xyz and normals (the release: xyz and a scale channel): the Mesh UFormer's position encoding
  needs normals, and the PointNet gets the same input so the ablation compares encoders, not inputs.
* The part encoders and the re-encoder are PointNets in both variants (the paper allows either): a part holds 200-300
  vertices, and a transformer there would double the CPU training time.
* The position decoder sees the part codes beside sg(z_h) and z_p. Without them it sees only the articulation and
  the object, and on graspkit's data (several grasps of one articulation around each object, from every side) it
  predicted the mean placement: the position loss stayed at 60 (about 7 cm of transl error) through the first epoch
  of DVQ-VAE while the vertex loss fell. The part encoders see the hand in the object's frame, so the codes carry its
  placement; the re-encoded posture still enters with its gradient stopped, as eq. (8) has it.
* The part encoders see the hand in the object's frame, not centred on its mean (the paper centres it so the posture
  path learns no position). Centred, the codes carry no placement, and the position stage must infer the hand's
  place around the object from the object feature and the articulation alone, an ill-posed regression on graspkit's
  data, where one articulation grasps an object from every side; while the placement was wrong, the decoder shrank
  and contorted the hands to lower the vertex error (posture MSE 0.3 -> 5 in a short run on 100 objects).
* L_v has a second part on the hands posed at the identity (the posture stage alone against the ground truth's
  betas and hand_pose at the identity), so the articulation is learnt from vertices whatever the placement's error.
* The contact and penetration terms are ramped in over the first ``contact_warmup`` of the steps (GraspTTA switches
  its contact term on at epoch 5): early reconstructions lie anywhere, and these terms then fold the fingers away.
* L_m (the contact-map consistency term) is left out: built from booleans it has zero gradient (as in the
  paper's code release, florasion/D-VQVAE), and L_c already pulls the hand's contact prior to the ground-truth contact points.
* L_p penalises hand points inside the object (the paper's direction; the release penalises object points inside the
  hand), tested against the nearest object point's normal on the encoder's point cloud.

Shapes: B batch, N object points (1024), V hand vertices (1,610). Object inputs are in the object's frame, centred on
its bounding box, metres.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from graspkit.errors import InputError
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL, rotate_params, wrist_rest  # noqa: F401 (the training's augmentation; kept importable here)
from graspkit.nn.layers import GatedPixelCNN, Hierarchy, MeshUFormer, PointNet, VectorQuantizer, mlp

KINDS = ("dvqvae2", "dvqvae", "cvae")
#: Grid cells of the prior: (row, column) of each hand part, PART_NAMES order (palm, thumb, index, middle, ring, little).
PART_CELLS = ((2, 2), (0, 1), (0, 2), (1, 1), (1, 2), (2, 1))
#: Input scale of object points and hand vertices: metres to decimetres (hand-held objects then span about +-1).
XYZ_SCALE = 10.0
#: transl is decoded in decimetres.
TRANSL_SCALE = 0.1


@dataclass
class GraspModelConfig:
    """Sizes of a learned sampler (saved with its weights)."""

    #: "dvqvae2" (Mesh UFormer object encoders), "dvqvae" (PointNet), "cvae" (GraspCVAE, PointNet).
    kind: str = "dvqvae2"
    #: Codebook size of every part and of the object type (the paper's K).
    K: int = 128
    #: Dimension of a part code.
    code_dim: int = 32
    #: Dimension of the object type feature z_t and of its codebook.
    type_dim: int = 64
    #: Dimension of the object pose feature z_p (the CVAE's object feature too).
    pose_dim: int = 128
    #: Width of the part encoders and of the re-encoder.
    hand_dim: int = 128
    #: Decoder hidden width.
    hidden: int = 256
    #: Mesh UFormer widths per hierarchy level.
    uformer_dims: tuple = (32, 64, 128)
    #: Skeletal gating (eq. 5-7) on the posture.
    gate: bool = True
    #: CVAE latent size (GraspTTA: 64).
    latent: int = 64
    #: Prior width and layers.
    prior_dim: int = 64
    prior_layers: int = 6
    #: Object points the model was trained on.
    points: int = 1024

    def __post_init__(self):
        if self.kind not in KINDS:
            raise InputError(f"unknown model kind {self.kind!r}; use {', '.join(KINDS)}")
        self.uformer_dims = tuple(self.uformer_dims)


# ---------------------------------------------------------------------------------------------------------------------
# Rotations


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3): Gram-Schmidt of the two columns (Zhou et al. 2019)."""
    a, b = x[:, :3], x[:, 3:]
    c1 = F.normalize(a, dim=1)
    c2 = F.normalize(b - (c1 * b).sum(1, keepdim=True) * c1, dim=1)
    return torch.stack([c1, c2, torch.cross(c1, c2, dim=1)], dim=2)


def joint_angles(keypoints: torch.Tensor) -> torch.Tensor:
    """(B, 15) interior angles (radians, pi for a straight finger) at the three joints of each finger, from (B, 21, 3)
    keypoints in the field's order (wrist, then per finger MCP/CMC, PIP, DIP, tip): eq. (5)."""
    out = []
    for f in range(5):
        chain = [0, 1 + 4 * f, 2 + 4 * f, 3 + 4 * f, 4 + 4 * f]
        for i in range(1, 4):
            a = keypoints[:, chain[i - 1]] - keypoints[:, chain[i]]
            b = keypoints[:, chain[i + 1]] - keypoints[:, chain[i]]
            cos = (a * b).sum(-1) / (a.norm(dim=-1) * b.norm(dim=-1)).clamp(min=1e-9)
            out.append(torch.acos(cos.clamp(-1 + 1e-6, 1 - 1e-6)))
    return torch.stack(out, dim=1)


# ---------------------------------------------------------------------------------------------------------------------
# Inputs


@dataclass
class ObjectBatch:
    """Encoder input: points / normals (B, M, 3) metres in the object frame; ``hier`` the flattened voxel hierarchy
    (Mesh UFormer encoders only); surface / surface_normals (B, N, 3) the whole point cloud (N >= M; the losses')."""

    points: torch.Tensor
    normals: torch.Tensor
    hier: Hierarchy | None = None
    surface: torch.Tensor | None = None
    surface_normals: torch.Tensor | None = None

    @classmethod
    def from_clouds(cls, clouds: list, R: torch.Tensor | None = None, need_hier: bool = True) -> "ObjectBatch":
        """From ``graspkit.grasp.learned.data.ObjectCloud`` rows, each rotated by R (B, 3, 3) when given."""
        p = torch.as_tensor(np.stack([c.points for c in clouds]))
        n = torch.as_tensor(np.stack([c.normals for c in clouds]))
        if R is not None:
            p, n = p @ R.transpose(1, 2), n @ R.transpose(1, 2)
        m = len(clouds[0].knn[0])
        pe, ne = p[:, :m].contiguous(), n[:, :m].contiguous()
        hier = Hierarchy.collate(pe, ne, [c.assign for c in clouds], [c.knn for c in clouds]) if need_hier else None
        return cls(pe, ne, hier, p, n)

    def to(self, device) -> "ObjectBatch":
        """The same batch with its tensors on ``device``."""
        mv = lambda t: None if t is None else t.to(device)  # noqa: E731
        return ObjectBatch(mv(self.points), mv(self.normals), None if self.hier is None else self.hier.to(device), mv(self.surface),
                           mv(self.surface_normals))


class ObjectEncoder(nn.Module):
    """(ObjectBatch) -> (B, out): a PointNet or a Mesh UFormer over [xyz (dm), normal]."""

    def __init__(self, backbone: str, out: int, dims: tuple = (64, 96, 128)):
        super().__init__()
        self.backbone = backbone
        if backbone == "uformer":
            self.net = MeshUFormer(6, dims)
            self.head = nn.Linear(2 * dims[-1], out)
        else:
            self.net = PointNet(6, (64, 128, 256), out)

    def forward(self, ob: ObjectBatch) -> torch.Tensor:
        x = torch.cat([ob.points * XYZ_SCALE, ob.normals], dim=-1)
        if self.backbone == "uformer":
            _, g = self.net(x.reshape(-1, 6), ob.hier)
            return self.head(g)
        return self.net(x)


class _HandOwner(nn.Module):
    """Holds the hand layer outside the module tree: its buffers are the hand asset's, not weights to save."""

    def __init__(self, hand=None):
        super().__init__()
        from graspkit.hand import HandModel

        hand = hand or HandModel(dtype=torch.float32)
        object.__setattr__(self, "hand", hand)
        a = hand.asset
        self.part_ids = [torch.as_tensor(np.flatnonzero(np.asarray(a.parts) == p)) for p in range(6)]
        self.prior_ids = torch.as_tensor(np.asarray(a.contact_prior))
        self.sub_ids = torch.arange(0, hand.num_vertices, 2)  # the vertices the re-encoder and L_p use

    def _apply(self, fn, recurse=True):
        # .to(device) moves the hand layer and the vertex index lists with the weights (they are not in the module tree)
        super()._apply(fn, recurse)
        self.hand._apply(fn, recurse)
        self.part_ids = [fn(t) for t in self.part_ids]
        self.prior_ids, self.sub_ids = fn(self.prior_ids), fn(self.sub_ids)
        return self

    def hand_at_identity(self, betas: torch.Tensor, pose: torch.Tensor):
        return self.hand(hand_pose=pose, betas=betas)

    def place(self, v_id: torch.Tensor, j0: torch.Tensor, R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """(B, V, 3): vertices at the identity moved by global rotation R (B, 3, 3) about J_0 and transl t (B, 3)."""
        return (v_id - j0[:, None]) @ R.transpose(1, 2) + (j0 + t)[:, None]


@dataclass
class GraspOut:
    """A decoded batch: params (B, 61); vertices (B, V, 3) metres; R (B, 3, 3); aux: losses' extra inputs."""

    params: torch.Tensor
    vertices: torch.Tensor
    R: torch.Tensor
    aux: dict = field(default_factory=dict)


class _Decoder(_HandOwner):
    """Shared decoding: posture (B, 55) -> optional gate -> hand at identity; position (B, 9) -> placed hand."""

    def __init__(self, cfg: GraspModelConfig, hand=None):
        super().__init__(hand)
        self.cfg = cfg
        if cfg.gate:
            self.gate_g = nn.Sequential(mlp([15, 128, 45]), nn.Sigmoid())
            self.gate_tok = nn.Linear(3, 32)
            self.gate_pos = nn.Parameter(torch.zeros(15, 32))
            self.gate_t = nn.TransformerEncoder(nn.TransformerEncoderLayer(32, 4, 64, dropout=0.0, batch_first=True), 1, enable_nested_tensor=False)
            self.gate_out = nn.Linear(32, 3)
            nn.init.zeros_(self.gate_out.weight)
            nn.init.zeros_(self.gate_out.bias)

    def gated(self, betas: torch.Tensor, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(corrected pose (B, 45), gate (B, 45) in (0, 1))."""
        theta = joint_angles(self.hand_at_identity(betas, pose).keypoints)
        g = self.gate_g(theta)
        tok = self.gate_tok(pose.reshape(-1, 15, 3)) + self.gate_pos
        corr = self.gate_out(self.gate_t(tok)).reshape(-1, 45)
        return pose + g * corr, g

    def to_params(self, betas, pose, R, t) -> torch.Tensor:
        from graspkit.hand.lbs import matrix_to_axis_angle

        return torch.cat([betas, matrix_to_axis_angle(R), pose, t], dim=1)


class DVQVAE(_Decoder):
    """DVQ-VAE / DVQ-VAE-2 (see the module docstring)."""

    def __init__(self, cfg: GraspModelConfig, hand=None):
        super().__init__(cfg, hand)
        backbone = "uformer" if cfg.kind == "dvqvae2" else "pointnet"
        self.enc_type = ObjectEncoder(backbone, cfg.type_dim, cfg.uformer_dims)
        self.enc_pose = ObjectEncoder(backbone, cfg.pose_dim, cfg.uformer_dims)
        self.vq_obj = VectorQuantizer(cfg.K, cfg.type_dim)
        self.enc_parts = nn.ModuleList([PointNet(3, (64, 128), cfg.code_dim) for _ in range(6)])
        self.vq_parts = nn.ModuleList([VectorQuantizer(cfg.K, cfg.code_dim) for _ in range(6)])
        self.dec_posture = mlp([6 * cfg.code_dim + cfg.type_dim, cfg.hidden, cfg.hidden, 55])
        self.enc_recon = PointNet(3, (64, 128), cfg.hand_dim)
        self.dec_position = mlp([cfg.hand_dim + cfg.pose_dim + 6 * cfg.code_dim, cfg.hidden, 128, 9])
        given = torch.zeros(3, 3, dtype=torch.bool)
        given[:, 0] = True
        self.prior = GatedPixelCNN(cfg.K, cfg.K, (3, 3), cfg.prior_dim, cfg.prior_layers, given=given)

    def encode_object(self, ob: ObjectBatch) -> dict:
        z_t, z_p = self.enc_type(ob), self.enc_pose(ob)
        q = self.vq_obj(z_t)
        return {"z_t": z_t, "z_p": z_p, "obj_index": q.indices, "obj_loss": q.loss, "obj_perplexity": q.perplexity}

    def encode_hand(self, vertices: torch.Tensor) -> list:
        """Per part a QuantOut of the (B, V, 3) hand vertices in the object's frame (not centred: see the module
        docstring)."""
        v = vertices * XYZ_SCALE
        return [vq(enc(v[:, ids])) for enc, vq, ids in zip(self.enc_parts, self.vq_parts, self.part_ids)]

    def decode(self, codes: torch.Tensor, z_t: torch.Tensor, z_p: torch.Tensor) -> GraspOut:
        """codes (B, 6, code_dim) in PART_NAMES order, z_t (B, type_dim), z_p (B, pose_dim)."""
        post = self.dec_posture(torch.cat([codes.reshape(len(codes), -1), z_t], dim=1))
        betas, pose = post[:, :10], post[:, 10:]
        gate = None
        if self.cfg.gate:
            pose, gate = self.gated(betas, pose)
        ident = self.hand_at_identity(betas, pose)
        j0 = ident.joints[:, 0]
        z_h = self.enc_recon(((ident.vertices - j0[:, None]).detach() * XYZ_SCALE)[:, self.sub_ids])  # sg(z_h)
        pos = self.dec_position(torch.cat([z_h, z_p, codes.reshape(len(codes), -1)], dim=1))
        R, t = rot6d_to_matrix(pos[:, :6]), pos[:, 6:9] * TRANSL_SCALE
        v = self.place(ident.vertices, j0, R, t)
        return GraspOut(self.to_params(betas, pose, R, t), v, R, {"posture": torch.cat([betas, pose], 1), "transl": t, "gate": gate,
                                                                  "v_id": ident.vertices})

    def forward(self, ob: ObjectBatch, hand_vertices: torch.Tensor, obj_of: torch.Tensor) -> tuple[GraspOut, dict]:
        """ob: B_o objects; hand_vertices (B, V, 3) ground-truth hands; obj_of (B,) int64 the object of each grasp."""
        obj = self.encode_object(ob)
        qs = self.encode_hand(hand_vertices)
        out = self.decode(torch.stack([q.quantized for q in qs], 1), obj["z_t"][obj_of], obj["z_p"][obj_of])
        vq = {"loss_vq": sum(q.loss for q in qs) + obj["obj_loss"], "indices": torch.stack([q.indices for q in qs], 1),
              "perplexity": torch.stack([q.perplexity for q in qs]), "obj_index": obj["obj_index"], "obj_perplexity": obj["obj_perplexity"]}
        return out, vq

    def prior_grid(self, obj_index: torch.Tensor, part_indices: torch.Tensor | None = None) -> torch.Tensor:
        """(B, 3, 3) grid: column 0 the object index, the part indices (B, 6) in PART_CELLS (zeros when None)."""
        grid = torch.zeros(len(obj_index), 3, 3, dtype=torch.long, device=obj_index.device)
        grid[:, :, 0] = obj_index[:, None]
        if part_indices is not None:
            for p, (i, j) in enumerate(PART_CELLS):
                grid[:, i, j] = part_indices[:, p]
        return grid

    def prior_loss(self, obj_index: torch.Tensor, part_indices: torch.Tensor) -> torch.Tensor:
        """Cross-entropy of the prior on the six part cells."""
        logits = self.prior(self.prior_grid(obj_index, part_indices), obj_index)
        rows = torch.tensor([c[0] for c in PART_CELLS], device=logits.device)
        cols = torch.tensor([c[1] for c in PART_CELLS], device=logits.device)
        return F.cross_entropy(logits[:, :, rows, cols], part_indices)

    @torch.no_grad()
    def sample(self, ob: ObjectBatch, n: int, generator: torch.Generator | None = None, temperature: float = 1.0) -> GraspOut:
        """n grasps of each object of ``ob`` (B objects -> B * n grasps, object-major), one batched decode."""
        obj = self.encode_object(ob)
        rep = lambda x: x.repeat_interleave(n, 0)  # noqa: E731
        label = rep(obj["obj_index"])
        grid = self.prior.sample(self.prior_grid(label), label, temperature, generator)
        idx = torch.stack([grid[:, i, j] for i, j in PART_CELLS], 1)  # (B n, 6)
        codes = torch.stack([vq.lookup(idx[:, p]) for p, vq in enumerate(self.vq_parts)], 1)
        return self.decode(codes, rep(obj["z_t"]), rep(obj["z_p"]))


class GraspCVAE(_Decoder):
    """GraspTTA's GraspCVAE on a PointNet object encoder (see the module docstring); no gate, one decoding stage."""

    def __init__(self, cfg: GraspModelConfig, hand=None):
        cfg = GraspModelConfig(**{**asdict(cfg), "gate": False})
        super().__init__(cfg, hand)
        self.enc_obj = ObjectEncoder("pointnet", cfg.pose_dim)
        self.enc_hand = PointNet(3, (64, 128, 256), cfg.hand_dim)
        self.enc = mlp([cfg.hand_dim + cfg.pose_dim, cfg.hidden, cfg.hidden], last_act=True)
        self.mu, self.logvar = nn.Linear(cfg.hidden, cfg.latent), nn.Linear(cfg.hidden, cfg.latent)
        self.dec = mlp([cfg.latent + cfg.pose_dim, cfg.hidden, cfg.hidden, 64])

    def decode(self, z: torch.Tensor, f_obj: torch.Tensor) -> GraspOut:
        out = self.dec(torch.cat([z, f_obj], 1))
        betas, pose = out[:, :10], out[:, 10:55]
        R, t = rot6d_to_matrix(out[:, 55:61]), out[:, 61:64] * TRANSL_SCALE
        ident = self.hand_at_identity(betas, pose)
        v = self.place(ident.vertices, ident.joints[:, 0], R, t)
        return GraspOut(self.to_params(betas, pose, R, t), v, R, {"posture": out[:, :55], "transl": t, "v_id": ident.vertices})

    def forward(self, ob: ObjectBatch, hand_vertices: torch.Tensor, obj_of: torch.Tensor) -> tuple[GraspOut, dict]:
        f_obj = self.enc_obj(ob)[obj_of]
        h = self.enc(torch.cat([self.enc_hand(hand_vertices[:, self.sub_ids] * XYZ_SCALE), f_obj], 1))
        mu, logvar = self.mu(h), self.logvar(h).clamp(-10, 10)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if self.training else mu
        kl = -0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(1).mean()
        return self.decode(z, f_obj), {"loss_kl": kl}

    @torch.no_grad()
    def sample(self, ob: ObjectBatch, n: int, generator: torch.Generator | None = None, temperature: float = 1.0) -> GraspOut:
        f = self.enc_obj(ob).repeat_interleave(n, 0)
        z = torch.randn(len(f), self.cfg.latent, generator=generator).to(f.device) * temperature  # drawn on the CPU: the same on any device
        return self.decode(z, f)


def build_model(cfg: GraspModelConfig, hand=None) -> nn.Module:
    return GraspCVAE(cfg, hand) if cfg.kind == "cvae" else DVQVAE(cfg, hand)


# ---------------------------------------------------------------------------------------------------------------------
# Losses


@dataclass
class LossWeights:
    """Weights of the training objective (lengths in cm inside every term)."""

    #: L_E: commitment of part and object codes.
    vq: float = 1.0
    #: L_posture, MSE on betas and hand_pose (the paper's lambda_h; larger here: the paper's L_v is in metres).
    posture: float = 10.0
    #: L_position, MSE on the rotation matrix entries and on transl (cm).
    position: float = 1.0
    #: L_v, mean squared vertex error (cm^2).
    vertex: float = 1.0
    #: L_c, ground-truth contact points to the hand's contact prior (cm^2).
    contact: float = 1.0
    #: L_p, squared depth of hand points inside the object, summed over the hand (cm^2).
    penetration: float = 0.3
    #: KL (CVAE), reached after ``kl_warmup`` of the training steps.
    kl: float = 0.01


def penetration_loss(hand_pts: torch.Tensor, obj_pts: torch.Tensor, obj_normals: torch.Tensor, reach_cm: float = 2.0) -> torch.Tensor:
    """(B,) sum over hand points (B, H, 3) of the squared depth (cm^2) below the tangent plane of their nearest object
    point (B, N, 3) with outward normal (B, N, 3); points farther than ``reach_cm`` from every object point are outside."""
    with torch.no_grad():  # the nearest point is a choice, not a function to differentiate (and cdist's backward is slow)
        dist, nn_idx = torch.cdist(hand_pts, obj_pts).min(-1)  # (B, H)
    o = torch.gather(obj_pts, 1, nn_idx[..., None].expand(-1, -1, 3))
    n = torch.gather(obj_normals, 1, nn_idx[..., None].expand(-1, -1, 3))
    s = ((hand_pts - o) * n).sum(-1) * 100.0  # cm, negative inside
    inside = (s < 0) & (dist * 100.0 < reach_cm)
    return (torch.relu(-s) ** 2 * inside).sum(1)


def contact_loss(prior_pts: torch.Tensor, obj_pts: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
    """(B,) mean over the ground-truth contact points (contact (B, N) bool) of the squared distance (cm^2) to the
    nearest contact-prior vertex (B, C, 3)."""
    with torch.no_grad():
        nn_idx = torch.cdist(obj_pts, prior_pts).argmin(-1)  # (B, N)
    near = torch.gather(prior_pts, 1, nn_idx[..., None].expand(-1, -1, 3))
    d = (obj_pts - near).norm(dim=-1) * 100.0  # (B, N) cm
    w = contact.to(d.dtype)
    return (d ** 2 * w).sum(1) / w.sum(1).clamp(min=1.0)


def grasp_losses(model, out: GraspOut, extra: dict, gt_params: torch.Tensor, gt_vertices: torch.Tensor, ob: ObjectBatch, obj_of: torch.Tensor,
                 contact: torch.Tensor, w: LossWeights, kl_scale: float = 1.0, contact_scale: float = 1.0) -> dict[str, torch.Tensor]:
    """Every term (batch means) and their weighted sum "loss"; ``obj_of`` (B,) the object of ``ob`` of each grasp."""
    from graspkit.hand.lbs import axis_angle_to_matrix

    pts = (ob.surface if ob.surface is not None else ob.points)[obj_of]
    nrm = (ob.surface_normals if ob.surface_normals is not None else ob.normals)[obj_of]

    gt_post = torch.cat([gt_params[:, BETAS], gt_params[:, HAND_POSE]], 1)
    with torch.no_grad():
        gt_id = model.hand_at_identity(gt_params[:, BETAS], gt_params[:, HAND_POSE]).vertices  # (B, V, 3) ground truth at the identity
    terms = {
        "posture": F.mse_loss(out.aux["posture"], gt_post),
        "position": F.mse_loss(out.R, axis_angle_to_matrix(gt_params[:, GLOBAL_ORIENT])) + F.mse_loss(out.aux["transl"] * 100.0, gt_params[:, TRANSL] * 100.0),
        "vertex": ((out.vertices - gt_vertices) * 100.0).pow(2).sum(-1).mean() + ((out.aux["v_id"] - gt_id) * 100.0).pow(2).sum(-1).mean(),
        "contact": contact_loss(out.vertices[:, model.prior_ids], pts, contact).mean(),
        "penetration": penetration_loss(out.vertices[:, model.sub_ids[::2]], pts, nrm).mean(),  # every 4th vertex
    }
    loss = w.posture * terms["posture"] + w.position * terms["position"] + w.vertex * terms["vertex"] \
        + contact_scale * (w.contact * terms["contact"] + w.penetration * terms["penetration"])
    if "loss_vq" in extra:
        terms["vq"] = extra["loss_vq"]
        loss = loss + w.vq * terms["vq"]
    if "loss_kl" in extra:
        terms["kl"] = extra["loss_kl"]
        loss = loss + w.kl * kl_scale * terms["kl"]
    terms["loss"] = loss
    return terms


#: The grasp samplers' weights format (``graspkit.nn.weights``).
FORMAT = "graspkit.grasp_sampler"


def load_model(spec: str, hand=None):
    """(model in eval mode, TrainConfig dict, card or None) of a shipped name or a weights path."""
    from graspkit.nn.weights import build_model_of, fill_model, read_card, read_tensors

    path, tensors, config = read_tensors(spec, FORMAT, "grasp sampler")
    model = build_model_of(path, lambda: build_model(GraspModelConfig(**config["model"]), hand))
    return fill_model(model, tensors, path), config, read_card(path)


_MODELS: dict = {}


def get_model(spec: str):
    """(model, config, card, weights path) of a shipped name or weights path, loaded once per process."""
    from graspkit.nn.weights import resolve

    path = resolve(spec).resolve()
    if path not in _MODELS:
        _MODELS[path] = (*load_model(str(path)), path)
    return _MODELS[path]
