"""deform
======

The learned deformation of DVQ-VAE-2 (section III.D-III.F): a Mesh UFormer that predicts, in one forward pass, how a
soft object's surface moves under a hand, trained on graspkit's own Neo-Hookean FEM pairs (``data/deform``).

Input per vertex (``vertex_features``; the hand enters only through the contact quantification of
``graspkit.geometry.contact``, the paper's D):

====  ===========================================================================================================
0     penetrated (1 where the hand's surface is inside the object at the vertex)
1     contact depth D, cm (0 where not penetrated)
2-4   the contact target's displacement ``q_i - p_i`` (``graspkit.deform.targets``), cm (0 where not penetrated)
5-7   the vertex normal
8     signed distance to the hand surface, cm, clipped to [-3, 3]
9     distance to the contact centroid over the object size (where the far-side anchors of the FEM sit)
10-12 the harmonic prior's displacement, cm (``harmonic_prior``)
====  ===========================================================================================================

and, at every coarser level of the hierarchy, the scatter-mean of channels 0-1 (D at every level, as the paper).
With ``frame="local"`` (the default) the network sees only what does not change when object and hand turn together
(``local_frame_inputs``: channels 0, 1, 8, 9, and the prior and the target along each vertex's normal and tangent).

Network: the Mesh UFormer of ``graspkit.nn.layers`` over the voxel hierarchy {0, O/16, O/8} of ``graspkit.geometry.voxel``
(K = 16 neighbours, the normal-guided position encoding), scatter-mean down, gather up with skip connections; the
head gives 4 numbers per vertex, all zero at initialisation: the correction along the vertex's normal, tangent and
binormal and a factor of the prior itself (``frame="world"``: a direction and a magnitude, the paper's N x 4), added
to the harmonic prior.

Departures from the paper, and why:

- The penetrated vertices are moved onto their contact targets exactly, inside the forward pass (``torch.where``):
  in the FEM ground truth they are Dirichlet targets, so the network has nothing to learn there and the contact
  distance is met by construction. After the network the imprint's rim (two rings around the contact) is
  Taubin-smoothed with 2 lambda/mu pairs, not Taubin's 10 (the paper smooths the whole prediction; measured, that
  adds 0.14 mm of error here, and 10 pairs on the rim 0.14 mm of per-pair max: ``SMOOTH_ITERATIONS``) and vertices
  left inside the hand are moved out of it by the FEM's own active-set rule (``push_out``: along the inverted rest
  normal to where that ray leaves the hand, ahead of the finger, not to the closest point beside it).
- The Laplacian term compares the uniform Laplacian coordinates of the prediction with the ground truth's (the
  paper's PyTorch3D Laplacian loss smooths the prediction towards a flat surface, which a curved object is not), and
  the normal term is 1 - cos between predicted and ground-truth face normals (PyTorch3D's normal consistency compares
  neighbouring faces of the prediction only). All four terms keep the paper's weight 1, in mm.
- A global context (the coarsest level's pooled features added back to its points) and feature 9: an FEM press is
  not local (the anchors hold the far side), and three levels of 16 neighbours do not reach across an object.
- The network predicts a correction to a harmonic prior (``harmonic_prior``: the contact displacements extended over
  the surface by the uniform Laplacian, zero on the far side the FEM holds). Measured on 41 held-back pairs: the
  prior alone is 1.52 mm mean from the FEM, moving only the contact vertices 2.11 mm; after one epoch without the
  prior, the UFormer was at 1.89 mm and a PointNet regressor had collapsed onto the contact-only answer. The press
  is mostly a smooth decay from the contact to the held side, which a Laplace solve gives in 0.02 s; the network
  learns what the elastic body does beyond it.
- Answers in each vertex's own frame (``frame="local"``) instead of the world's: the paper's world-frame N x 4 output
  has to learn rotation equivariance from augmentation. Overfitting 10 pairs for 10 epochs (random rotations every
  step), the local frame took the loss from 3.94 to 3.09, the world frame from 4.42 to 4.22; on 300 training pairs
  and 3 epochs, validation error 1.42 mm against the prior's 1.59. Rotation of object and hand together stays the
  augmentation (it moves the voxel grid against the object).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from graspkit.errors import InputError
from graspkit.nn.layers import Hierarchy, MeshUFormer, mlp, scatter_max, scatter_mean

#: Per-vertex input channels (module docstring) and per-level channels; C_LOCAL: the invariant channels of frame "local".
C_IN = 13
C_LOCAL = 9
C_LEVEL = 2
#: Clip of the hand signed-distance feature, cm.
SD_CLIP_CM = 3.0


@dataclass
class DeformModelConfig:
    """The deformation network (saved in the weights' metadata)."""

    #: "uformer" (the paper's Mesh UFormer) or "pointnet" (the per-point regressor with a global feature, Table 2's PointNet).
    kind: str = "uformer"
    #: Widths of the hierarchy levels {0, O/16, O/8}.
    dims: tuple = (32, 64, 128)
    #: Point-transformer layers per level in the encoder and again in the decoder (the paper: 3).
    depth: int = 2
    #: Position encoding: "normal" (distance and angle to the normal, the paper's) or "xyz" (the standard relative position).
    pe: str = "normal"
    #: The coarsest level's pooled features added back before decoding.
    global_context: bool = True
    #: Neighbours per point (the paper's K).
    knn: int = 16
    #: Voxel sizes of the coarser levels as fractions of the object size.
    fractions: tuple = (1.0 / 16.0, 1.0 / 8.0)
    #: The harmonic prior's held share of the vertices, farthest from the contact (FemConfig.anchor_fraction's default).
    anchor_fraction: float = 0.1
    #: "local": the network sees rotation-invariant inputs only and answers in each vertex's frame (normal, the prior's
    #: tangent direction), so the prediction turns with the object by construction; "world": world-frame vectors in
    #: and out (learnt from rotation augmentation).
    frame: str = "local"
    #: Contact quantification of the input and of the held vertices: "paper" (hand-to-object, DVQ-VAE-2's: object
    #: vertices inside the hand, with their depth along the inverted normal) or "object-to-hand" (the ablation of
    #: Table 2: object vertices within ``ContactConfig.contact_threshold`` of a hand vertex, with that distance; near
    #: and inside are not told apart, so near vertices are held on the hand's surface too).
    contact: str = "paper"
    #: Told the press's material: the Poisson ratio and the FEM's held share of the far side (``anchor_fraction``)
    #: are two more inputs, and the harmonic prior holds that share instead of ``anchor_fraction``'s fixed one. The
    #: FEM's answer depends on both (``synth-deform`` draws them per pair: nu 0.25-0.45, held 5-20 %); a model not
    #: told them can only learn their average (module docstring). False: the paper's inputs.
    condition: bool = False

    def __post_init__(self):
        if self.contact not in ("paper", "object-to-hand"):
            raise InputError(f"unknown deformation contact {self.contact!r}; use 'paper' or 'object-to-hand'")

    @classmethod
    def from_dict(cls, d: dict) -> "DeformModelConfig":
        """The config saved in the weights' metadata (JSON lists back to tuples)."""
        m = dict(d)
        m["dims"], m["fractions"] = tuple(m["dims"]), tuple(m["fractions"])
        return cls(**m)


#: Centre and scale of the conditioning inputs (``DeformModelConfig.condition``): the Poisson ratio and the held share,
#: so that synth-deform's ranges (nu 0.25-0.45, held 0.05-0.2) map to about [-1, 1].
CONDITION_CENTRE = (0.35, 0.125)
CONDITION_SCALE = (0.1, 0.075)
C_CONDITION = 2


@dataclass
class DeformLossWeights:
    """Loss weights (the paper: all 1)."""

    displacement: float = 1.0  # mean squared vertex error, mm^2
    laplacian: float = 1.0  # mean |L x - L x_gt|, mm
    normal: float = 1.0  # mean 1 - cos of face normals
    chamfer: float = 1.0  # symmetric mean nearest-neighbour distance, mm
    #: Points of each mesh in the Chamfer term (a random subset per step).
    chamfer_points: int = 1024
    #: Tail term: the mean error (mm) of each pair's worst ``tail_fraction`` of vertices, for the per-pair maximum
    #: (the mean terms leave the imprint's rim, a few vertices the FEM drags with the finger, 5-10 mm short). Not in
    #: the paper; 0 (the default) leaves it out.
    tail: float = 0.0
    tail_fraction: float = 0.01


class PointNetRegressor(nn.Module):
    """Per-point MLP with the max-pooled global feature concatenated (PointNet's segmentation form): feat (P, C) with
    the batch of each row -> (P, 4)."""

    def __init__(self, c_in: int, width: int = 128):
        super().__init__()
        self.local = mlp([c_in, 64, width], last_act=True)
        self.head = mlp([width + width, 256, 128, 4])

    def forward(self, feat: torch.Tensor, batch: torch.Tensor, B: int) -> torch.Tensor:
        h = self.local(feat)
        return self.head(torch.cat([h, scatter_max(h, batch, B)[batch]], dim=1))


class DeformNet(nn.Module):
    """forward(batch: DeformBatch) -> (P_0, 3) displacement, metres (penetrated vertices at their targets)."""

    def __init__(self, cfg: DeformModelConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or DeformModelConfig()
        if cfg.frame not in ("local", "world"):
            raise ValueError(f"unknown frame {cfg.frame!r}; use 'local' or 'world'")
        c_in = (C_LOCAL if cfg.frame == "local" else C_IN) + (C_CONDITION if cfg.condition else 0)
        if cfg.kind == "uformer":
            self.net = MeshUFormer(c_in, tuple(cfg.dims), depth=cfg.depth, decode=True, c_level=C_LEVEL, global_context=cfg.global_context, pe=cfg.pe)
            self.head = nn.Linear(cfg.dims[0], 4)
            last = self.head
        elif cfg.kind == "pointnet":
            self.net = PointNetRegressor(c_in)
            last = self.net.head[-1]
        else:
            raise ValueError(f"unknown deformation model {cfg.kind!r}; use 'uformer' or 'pointnet'")
        # the magnitude starts at 0 (the prior itself) and is signed: a softplus magnitude started at 7 mm of random
        # correction, and both networks learned to drive it to -inf, where its gradient dies (measured: validation error
        # stuck at the prior's to 8 digits)
        # (frame "local": the three frame coefficients start at 0 too)
        with torch.no_grad():
            rows = [3] if cfg.frame == "world" else [0, 1, 2, 3]
            last.weight[rows] = 0.0
            last.bias[rows] = 0.0

    def forward(self, b: "DeformBatch") -> torch.Tensor:
        if self.cfg.frame == "local":
            feat, frame = local_frame_inputs(b)
        else:
            feat, frame = b.feat, None
        if self.cfg.kind == "uformer":
            out = self.head(self.net(feat, b.hier, b.level_feat)[0])
        else:
            out = self.net(feat, b.hier.batch[0], b.hier.B)
        if frame is None:
            direction = out[:, :3] / out[:, :3].norm(dim=1, keepdim=True).clamp(min=1e-6)
            corr = direction * out[:, 3:4]
        else:  # coefficients along (normal, tangent, binormal), plus the 4th channel along the prior itself
            corr = (out[:, :3, None] * frame).sum(1) + out[:, 3:4] * b.prior * 100.0
        disp = b.prior + corr / 100.0  # the network works in cm
        return torch.where(b.constrained[:, None], b.target_disp, disp)


def local_frame_inputs(b: "DeformBatch") -> tuple[torch.Tensor, torch.Tensor]:
    """Rotation-invariant inputs (P, C_LOCAL) and each vertex's frame (P, 3, 3) (rows: the normal n, the tangent t
    along the prior's component off the normal (else the sample's mean push's, else the way to the contact
    centroid's), n x t). Channels: penetrated, D (cm),
    hand distance (cm), distance to the contact over the size, the prior along n and t and its length (cm), the
    contact target's displacement along n and t (cm)."""
    n = b.hier.normal[0]
    q = b.prior * 100.0
    batch = b.hier.batch[0]
    pos = b.hier.pos[0]
    centre = scatter_mean(torch.where(b.constrained[:, None], pos + b.target_disp, torch.zeros_like(pos)), batch, b.hier.B)
    share = scatter_mean(b.constrained[:, None].to(pos.dtype), batch, b.hier.B).clamp(min=1e-12)
    towards = (centre / share)[batch] - pos  # (P, 3) to the sample's contact centroid
    push = scatter_mean(b.target_disp, batch, b.hier.B)[batch]  # (P, 3) the sample's mean push

    def perp(v):
        return v - (v * n).sum(1, keepdim=True) * n

    # the first of (the prior, the mean push, the way to the contact) with a part off the normal gives the tangent
    t = perp(q)
    for alt in (perp(push * 100.0), perp(towards * 100.0)):
        weak = t.norm(dim=1, keepdim=True) < 1e-3
        t = torch.where(weak, alt, t)
    t = t / t.norm(dim=1, keepdim=True).clamp(min=1e-12)
    frame = torch.stack([n, t, torch.cross(n, t, dim=1)], dim=1)
    td = b.target_disp * 100.0
    f = b.feat
    feat = torch.stack([f[:, 0], f[:, 1], f[:, 8], f[:, 9], (q * n).sum(1), (q * t).sum(1), q.norm(dim=1), (td * n).sum(1), (td * t).sum(1)], dim=1)
    if f.shape[1] > C_IN:  # the conditioning scalars (DeformModelConfig.condition): invariant, passed through
        feat = torch.cat([feat, f[:, C_IN:]], dim=1)
    return feat, frame


# ---------------------------------------------------------------------------------------------------------------------
# Inputs


@dataclass
class DeformInputs:
    """One object under one hand, the network's input (numpy, metres, the object's frame).

    vertices (V, 3) float64; faces (F, 3) int64; normals (V, 3); feat (V, C_IN) float32; constrained (V,) bool;
    target_disp (V, 3) float64 metres (0 where not constrained); hier: ``graspkit.geometry.voxel.point_hierarchy`` of the
    vertices; edges (E, 2) int64 unique undirected edges; prior (V, 3) float64 metres, the harmonic prior.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    feat: np.ndarray
    constrained: np.ndarray
    target_disp: np.ndarray
    hier: dict
    edges: np.ndarray = field(default=None)
    prior: np.ndarray = field(default=None)


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) int64 unique undirected edges of a triangle mesh (F, 3)."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    n = int(f.max()) + 1 if len(f) else 1
    key = np.unique(e[:, 0] * n + e[:, 1])  # one int64 per edge: a 1-D unique, several times faster than rows
    return np.stack([key // n, key % n], axis=1)


def object_geometry(vertices: np.ndarray, faces: np.ndarray, cfg: DeformModelConfig) -> dict:
    """What depends on the object only (reused across presses): normals (V, 3), hierarchy, edges."""
    from graspkit.geometry.solid import vertex_normals
    from graspkit.geometry.voxel import point_hierarchy

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    return {"normals": vertex_normals(v, f), "hier": point_hierarchy(v, tuple(cfg.fractions), cfg.knn), "edges": mesh_edges(f)}


def harmonic_prior(vertices: np.ndarray, edges: np.ndarray, constrained: np.ndarray, target_disp: np.ndarray, anchor_fraction: float) -> np.ndarray:
    """(V, 3) metres: the displacement that is ``target_disp`` on the ``constrained`` vertices, 0 on the
    ``anchor_fraction`` of the vertices farthest from the targets' centroid (the FEM's far anchors), and harmonic
    (uniform graph Laplacian over ``edges``) elsewhere. All zero when nothing is constrained. Why not libigl's
    ``harmonic``: it wants a face list and solves per call; this is one sparse LU on the free block."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    v = np.asarray(vertices, dtype=np.float64)
    n = len(v)
    out = np.zeros((n, 3))
    con = np.flatnonzero(constrained)
    if not len(con):
        return out
    i, j = edges[:, 0], edges[:, 1]
    w = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    w = (w + w.T).tocsr()
    lap = (sp.diags(np.asarray(w.sum(1)).ravel()) - w).tocsr()
    centre = (v[con] + target_disp[con]).mean(0)
    dist = np.linalg.norm(v - centre, axis=1)
    m = max(1, int(anchor_fraction * n))
    far = np.argpartition(-dist, m - 1)[:m] if m < n else np.arange(n)
    far = np.setdiff1d(far, con)
    fixed = np.concatenate([con, far])
    free = np.setdiff1d(np.arange(n), fixed)
    out[con] = target_disp[con]
    if len(free):
        a = lap[free][:, free].tocsc()
        a = a + sp.identity(len(free), format="csc") * 1e-9  # a free island with no fixed neighbour stays put
        out[free] = splu(a).solve(-(lap[free][:, fixed] @ out[fixed]))
    return out


def vertex_features(vertices: np.ndarray, faces: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray, cfg: DeformModelConfig,
                    geometry: dict | None = None, poisson: float | None = None, anchor_fraction: float | None = None) -> DeformInputs:
    """The network's input for the hand (H, 3)/(G, 3) pressed into the object (V, 3)/(F, 3), metres. ``poisson`` and
    ``anchor_fraction`` (the press's material and the FEM's held share; None: ``FemConfig``'s defaults, what
    ``graspkit deform --method fem`` uses) are read only by a model with ``cfg.condition``."""
    from graspkit.deform.targets import contact_targets, untangle_targets
    from graspkit.geometry.contact import ContactConfig, quantify_contact
    from graspkit.geometry.solid import Solid, vertex_normals
    from graspkit.geometry.voxel import object_size

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    hv, hf = np.asarray(hand_v, dtype=np.float64), np.asarray(hand_f, dtype=np.int64)
    geo = geometry or object_geometry(v, f, cfg)
    n = geo["normals"]
    res = quantify_contact(v, n, hv, hf, vertex_normals(hv, hf), ContactConfig(method=cfg.contact))
    hand = Solid(hv, hf)
    ct = contact_targets(v, f, hv, hf, contact=res, normals=n, hand_solid=hand)  # the same contact, computed once
    ct = untangle_targets(v, f, ct) if len(ct.indices) else ct
    constrained = np.zeros(len(v), bool)
    constrained[ct.indices] = True
    tdisp = np.zeros_like(v)
    tdisp[ct.indices] = ct.targets - v[ct.indices]
    sd = hand.signed_distance(v) * 100.0
    centre = v[res.penetrated].mean(0) if res.penetrated.any() else v[np.argmin(sd)]
    held = cfg.anchor_fraction
    if cfg.condition:
        from graspkit.deform.fem import FemConfig

        poisson = FemConfig.poisson if poisson is None else float(poisson)
        held = FemConfig.anchor_fraction if anchor_fraction is None else float(anchor_fraction)
    feat = np.zeros((len(v), C_IN + (C_CONDITION if cfg.condition else 0)), dtype=np.float32)
    feat[:, 0] = res.penetrated
    feat[:, 1] = np.where(res.penetrated, res.depth, 0.0) * 100.0
    feat[:, 2:5] = tdisp * 100.0
    feat[:, 5:8] = n
    feat[:, 8] = np.clip(sd, -SD_CLIP_CM, SD_CLIP_CM)
    feat[:, 9] = np.linalg.norm(v - centre, axis=1) / max(object_size(v), 1e-9)
    prior = harmonic_prior(v, geo["edges"], constrained, tdisp, held)
    feat[:, 10:13] = prior * 100.0
    if cfg.condition:
        feat[:, C_IN] = (poisson - CONDITION_CENTRE[0]) / CONDITION_SCALE[0]
        feat[:, C_IN + 1] = (held - CONDITION_CENTRE[1]) / CONDITION_SCALE[1]
    return DeformInputs(v, f, n, feat, constrained, tdisp, geo["hier"], geo["edges"], prior)


#: Channels of the features that are vectors (rotate with the object).
VECTOR_CHANNELS = ((2, 5), (5, 8), (10, 13))


@dataclass
class DeformBatch:
    """A flattened batch of B presses. feat (P, C_IN) float32; level_feat [(P_l, C_LEVEL)]; constrained (P,) bool;
    target_disp (P, 3) metres; hier: Hierarchy; faces [(F_b, 3) int64 global rows]; edges (E, 2) global rows;
    face_batch (F,) sample of each face row of the concatenated faces; prior (P, 3) metres."""

    feat: torch.Tensor
    level_feat: list
    constrained: torch.Tensor
    target_disp: torch.Tensor
    hier: Hierarchy
    faces: torch.Tensor
    edges: torch.Tensor
    face_batch: torch.Tensor
    prior: torch.Tensor

    @classmethod
    def collate(cls, items: list[DeformInputs], R: torch.Tensor | None = None) -> "DeformBatch":
        """Items rotated by R (B, 3, 3) (object and hand together) when given."""
        pts, nrm, feats, cons, tds, faces, edges, fb, pri = [], [], [], [], [], [], [], [], []
        off = 0
        for i, it in enumerate(items):
            p = torch.as_tensor(it.vertices, dtype=torch.float32)
            nn_ = torch.as_tensor(it.normals, dtype=torch.float32)
            ft = torch.as_tensor(it.feat, dtype=torch.float32).clone()
            td = torch.as_tensor(it.target_disp, dtype=torch.float32)
            pr = torch.as_tensor(it.prior, dtype=torch.float32)
            if R is not None:
                r = R[i].to(torch.float32)
                p, nn_, td, pr = p @ r.T, nn_ @ r.T, td @ r.T, pr @ r.T
                for lo, hi in VECTOR_CHANNELS:
                    ft[:, lo:hi] = ft[:, lo:hi] @ r.T
            pts.append(p)
            nrm.append(nn_)
            feats.append(ft)
            cons.append(torch.as_tensor(it.constrained))
            tds.append(td)
            pri.append(pr)
            faces.append(torch.as_tensor(it.faces, dtype=torch.int64) + off)
            edges.append(torch.as_tensor(it.edges, dtype=torch.int64) + off)
            fb.append(torch.full((len(it.faces),), i, dtype=torch.int64))
            off += len(it.vertices)
        hier = Hierarchy.collate(pts, nrm, [it.hier["assign"] for it in items], [it.hier["knn"] for it in items])
        feat = torch.cat(feats)
        level_feat, x = [], feat[:, :C_LEVEL]
        for lv in range(len(hier.assign)):
            x = scatter_mean(x, hier.assign[lv], hier.sizes[lv + 1])
            level_feat.append(x)
        return cls(feat, level_feat, torch.cat(cons), torch.cat(tds), hier, torch.cat(faces), torch.cat(edges), torch.cat(fb), torch.cat(pri))

    def to(self, device) -> "DeformBatch":
        """The same batch with its tensors on ``device``."""
        return DeformBatch(self.feat.to(device), [t.to(device) for t in self.level_feat], self.constrained.to(device), self.target_disp.to(device),
                           self.hier.to(device), self.faces.to(device), self.edges.to(device), self.face_batch.to(device), self.prior.to(device))


# ---------------------------------------------------------------------------------------------------------------------
# Losses


def uniform_laplacian(x: torch.Tensor, edges: torch.Tensor) -> torch.Tensor:
    """(P, 3): x_i minus the mean of its edge neighbours (x (P, 3), edges (E, 2) undirected)."""
    src = torch.cat([edges[:, 0], edges[:, 1]])
    dst = torch.cat([edges[:, 1], edges[:, 0]])
    mean = scatter_mean(x[dst], src, len(x))
    return x - mean


def face_normals(x: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """(F, 3) unit face normals of x (P, 3) over faces (F, 3)."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    n = torch.cross(b - a, c - a, dim=1)
    return n / n.norm(dim=1, keepdim=True).clamp(min=1e-12)


def chamfer_mm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Symmetric mean nearest-neighbour distance between point sets a (N, 3) and b (M, 3), metres in, mm out."""
    d = torch.cdist(a, b)
    return 0.5 * (d.min(1).values.mean() + d.min(0).values.mean()) * 1000.0


def deform_losses(pred: torch.Tensor, gt: torch.Tensor, b: DeformBatch, w: DeformLossWeights, generator: torch.Generator | None = None) -> dict:
    """Loss terms (each the mean over the batch's samples) of predicted displacements ``pred`` (P, 3) against ``gt``
    (P, 3), metres."""
    rest = b.hier.pos[0]
    batch = b.hier.batch[0]
    B = b.hier.B
    x, xg = rest + pred, rest + gt
    err2 = ((pred - gt) * 1000.0).pow(2).sum(1)  # (P,) mm^2
    disp = scatter_mean(err2[:, None], batch, B)[:, 0].mean()
    lap = (uniform_laplacian(x, b.edges) - uniform_laplacian(xg, b.edges)).norm(dim=1) * 1000.0
    lap = scatter_mean(lap[:, None], batch, B)[:, 0].mean()
    cos = (face_normals(x, b.faces) * face_normals(xg, b.faces)).sum(1)
    normal = scatter_mean((1.0 - cos)[:, None], b.face_batch, B)[:, 0].mean()
    err = (err2 + 1e-12).sqrt()  # (P,) mm (the epsilon keeps the tail term's gradient finite at 0)
    ch, tails = [], []
    for i in range(B):
        rows = torch.nonzero(batch == i)[:, 0]
        if w.tail > 0:  # the pair's worst tail_fraction of vertices
            tails.append(torch.topk(err[rows], max(1, int(math.ceil(w.tail_fraction * len(rows))))).values.mean())
        if len(rows) > w.chamfer_points:
            rows = rows[torch.randperm(len(rows), generator=generator)[: w.chamfer_points].to(rows.device)]  # drawn on the CPU
        ch.append(chamfer_mm(x[rows], xg[rows]))
    chamfer = torch.stack(ch).mean()
    terms = {"tail": torch.stack(tails).mean()} if tails else {}
    with torch.no_grad():
        err_mm = scatter_mean(err[:, None], batch, B)[:, 0].mean()
        max_mm = scatter_max(err[:, None], batch, B)[:, 0].mean()
    loss = w.displacement * disp + w.laplacian * lap + w.normal * normal + w.chamfer * chamfer
    if "tail" in terms:
        loss = loss + w.tail * terms["tail"]
    return {"loss": loss, "displacement": disp, "laplacian": lap, "normal": normal, "chamfer": chamfer, **terms,
            "error_mm": err_mm, "max_mm": max_mm}


def n_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))


# ---------------------------------------------------------------------------------------------------------------------
# Prediction

#: push_out moves vertices deeper than this inside the hand onto its surface, metres (float32 distance queries).
PUSH_TOL_M = 1e-4
#: predict_deformation Taubin-smooths this many rings of vertices around the contact...
SMOOTH_RINGS = 2
#: ... with this many lambda/mu pairs (Taubin's 10 smooth away part of the drag the FEM gives the first rings: on 104
#: *training* pairs of data/deform2, per-pair max / mean / Laplacian, mm, UFormer 3.67 / 0.874 / 0.667 with 10,
#: 3.53 / 0.867 / 0.676 with 2, 3.62 / 0.864 / 0.691 unsmoothed, the FEM's Laplacian 0.689; PointNet 3.85 -> 3.76 with 2)
SMOOTH_ITERATIONS = 2
#: predict_deformation first smooths the predicted displacement field with this many umbrella steps (lambda 0.5),
#: the contact vertices held (``graspkit.geometry.smooth.smooth_field``). Held-back pairs, error to the FEM mean /
#: per-pair max, mm: all 931 of data/deform2 1.045 / 3.98 unsmoothed, 1.043 / 3.94 with 3, 1.046 / 4.03 with 10;
#: 60 of data/deform 1.402 / 6.46, 1.389 / 6.40, 1.385 / 6.46; 30 steps 1.401, 100 1.467 (docs/deform.md).
FIELD_ITERATIONS = 3


def push_out(vertices: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray, rounds: int = 2, normals: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Vertices (V, 3) left inside the hand moved out of it; (vertices, how many moves). With the rest ``normals``
    (V, 3), the FEM's own rule first (``graspkit.deform.api``'s active set): a vertex deeper than ``PUSH_TOL_M`` goes
    to where a ray from it along its inverted rest normal leaves the hand, ``ACTIVE_MARGIN_M`` beyond
    (``active_set_targets``: the closest point where that ray runs along the hand's surface), in up to ``rounds``
    rounds; then (and without ``normals``, alone) what is still inside goes to its closest point on the surface.

    Why the FEM's rule: the worst vertex of a press is most often in the first ring around the contact, a vertex the
    finger drags along (the FEM found it inside and constrained it ahead of the finger, 7-13 mm from rest) that the
    network moves only part of the way; the closest point puts it on the side of the finger instead. Measured on 150
    *training* pairs of data/deform2 with the shipped UFormer: per-pair max error 3.53 -> 3.29 mm, mean 0.856 ->
    0.855, Laplacian 0.684 -> 0.685 (the FEM's 0.708)."""
    from graspkit.geometry.solid import Solid

    hand = Solid(hand_v, hand_f)
    x = np.array(vertices, dtype=np.float64)
    moved = 0

    def deep_inside(x):
        inside = np.flatnonzero(hand.inside(x))  # ray parity first (a tenth of the cost), distances for those only
        if not len(inside):
            return inside, np.zeros(0)
        d = -hand.signed_distance(x[inside])
        return inside[d > PUSH_TOL_M], d[d > PUSH_TOL_M]

    if normals is not None:
        from graspkit.deform.targets import active_set_targets
        from graspkit.geometry.contact import HandScene

        scene = HandScene(hand_v, hand_f)
        n = np.asarray(normals, dtype=np.float64)
        for _ in range(rounds):
            inside, depth = deep_inside(x)
            if not len(inside):
                return x, moved
            x[inside] = active_set_targets(x[inside], n[inside], depth, hand, scene)
            moved += len(inside)
    for _ in range(rounds):
        inside, _ = deep_inside(x)
        if not len(inside):
            break
        x[inside] = hand.closest_points(x[inside])
        moved += len(inside)
    return x, moved


@dataclass
class DeformPrediction:
    """vertices (V, 3) float64 metres (input order); n_constraints (vertices at contact targets); contact_residual_mm
    (largest distance of those to their targets); pushed_out (vertices moved out of the hand after the network);
    seconds_features / seconds_network / seconds_post."""

    vertices: np.ndarray
    n_constraints: int
    contact_residual_mm: float
    pushed_out: int
    seconds_features: float
    seconds_network: float
    seconds_post: float


def predict_deformation(model: DeformNet, vertices: np.ndarray, faces: np.ndarray, hand_v: np.ndarray, hand_f: np.ndarray,
                        smooth: bool = True, geometry: dict | None = None, poisson: float | None = None,
                        anchor_fraction: float | None = None, field_iterations: int = FIELD_ITERATIONS) -> DeformPrediction:
    """One press of the hand (H, 3)/(G, 3) into the object (V, 3)/(F, 3), metres: features, one forward pass, the
    displacement field smoothed (``field_iterations`` umbrella steps), Taubin smoothing of the imprint's rim
    (``smooth``), vertices left inside the hand pushed out. ``poisson`` and
    ``anchor_fraction``: the material a conditioned model is told (``vertex_features``)."""
    import time

    t0 = time.perf_counter()
    inp = vertex_features(vertices, faces, hand_v, hand_f, model.cfg, geometry, poisson, anchor_fraction)
    t1 = time.perf_counter()
    model.eval()
    with torch.inference_mode():
        disp = model(DeformBatch.collate([inp])).double().numpy()
    t2 = time.perf_counter()
    if field_iterations and inp.constrained.any():
        from graspkit.geometry.smooth import smooth_field

        # the predicted displacement smoothed over the surface, the contact vertices held on their targets (the
        # object's own shape is not smoothed: FIELD_ITERATIONS)
        disp = smooth_field(inp.vertices, inp.faces, disp, inp.constrained, field_iterations)
    x = inp.vertices + disp
    if smooth and inp.constrained.any():
        import trimesh

        from graspkit.geometry.smooth import TaubinConfig, grow_mask, taubin_smooth

        # the paper's Taubin step, on the imprint's rim only: SMOOTH_RINGS rings around the contact, the contact vertices
        # kept on their targets (measured on 25 held-back pairs with the PointNet model: 1.506 mm mean from the FEM
        # unsmoothed, 1.520 rim-smoothed, 1.646 with the whole displaced region smoothed, since the prior displaces
        # nearly every vertex)
        mesh = trimesh.Trimesh(x, inp.faces, process=False)
        rim = grow_mask(inp.constrained, mesh, SMOOTH_RINGS) & ~inp.constrained
        x = np.asarray(taubin_smooth(mesh, TaubinConfig(iterations=SMOOTH_ITERATIONS), mask=rim, volumes=False).vertices, dtype=np.float64)
    x, moved = push_out(x, hand_v, hand_f, normals=inp.normals)
    c = inp.constrained
    res = float(np.linalg.norm(x[c] - inp.vertices[c] - inp.target_disp[c], axis=1).max() * 1000.0) if c.any() else 0.0
    return DeformPrediction(x, int(c.sum()), res, moved, t1 - t0, t2 - t1, time.perf_counter() - t2)


_MODELS: dict = {}


#: The learned deformation's weights format (``graspkit.nn.weights``).
DEFORM_FORMAT = "graspkit.deform_model"


def load_deform_model(spec: str):
    """(DeformNet in eval mode, DeformTrainConfig dict, card or None) of a shipped name (``uformer``) or a weights path."""
    from graspkit.nn.weights import build_model_of, fill_model, read_card, read_tensors

    path, tensors, config = read_tensors(spec, DEFORM_FORMAT, "deformation model")
    model = fill_model(build_model_of(path, lambda: DeformNet(DeformModelConfig.from_dict(config["model"]))), tensors, path)
    return model, config, read_card(path)


def get_deform_model(spec: str = "uformer"):
    """(DeformNet, card or None, weights path) of a shipped name or a ``.safetensors`` path, loaded once per process."""
    from graspkit.nn.weights import resolve

    path = resolve(spec)
    key = str(path.resolve())
    if key not in _MODELS:
        model, _, card = load_deform_model(str(path))
        _MODELS[key] = (model, card, path)
    return _MODELS[key]
