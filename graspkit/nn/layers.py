"""nn
==

Building blocks of the learned models, pure torch on the CPU:

* ``PointNet``: shared per-point MLP and a max-pool (Qi et al. 2017; GraspTTA's and DVQ-VAE's object encoder, without
  the T-Net, inputs here are seen under random rotations in training, and without BatchNorm, so a batch of one
  object behaves as in training; a per-point LayerNorm cost as much as the layers themselves on the CPU).
* ``VectorQuantizer``: a codebook with EMA updates, k-means initialisation from the first batch, dead-code restart
  from batch vectors, and its perplexity and usage (van den Oord et al. 2017, "Neural Discrete Representation
  Learning", appendix A.1, for the EMA updates; a uniformly initialised codebook with neither EMA nor restart, as in the
  paper's code release, collapses on small codebooks).
* ``scatter_mean`` / ``gather``: the maps between hierarchy levels (``index_add_`` over a cluster index; torch-scatter
  is not needed).
* ``PointTransformerLayer`` and ``MeshUFormer``: DVQ-VAE-2's section III.D: attention over each point's K nearest
  neighbours with the normal-guided position encoding e_ij = MLP(|p_ij|, theta_ij), theta_ij the angle between
  p_ij = p_j - p_i and the normal n_i, attention softmax(q_i . (k_j + e_ij) / sqrt(d)), output MLP(sum a_ij (v_j + e_ij));
  scatter-mean down the voxel hierarchy, gather up with skip connections.
* ``GatedPixelCNN``: the autoregressive prior over a 3x3 grid of codebook indices (van den Oord et al. 2016, gated
  vertical and horizontal stacks, class-conditional), with the release's bugs fixed: the conditioning tokens (column
  0) are given, not sampled, and the vocabulary is the codebook size.

Batches of point sets of different sizes are flattened: a level holds (P, C) rows of all samples, ``batch`` (P,) the
sample of each row, and neighbour / cluster indices are global rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


def mlp(sizes: list[int], last_act: bool = False) -> nn.Sequential:
    """Linear layers with ReLU between them (and after the last when ``last_act``)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes, sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_act:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class PointNet(nn.Module):
    """x (B, N, C_in) -> (B, C_out): per-point MLP ``widths`` with ReLU, max-pool, then a linear head."""

    def __init__(self, c_in: int, widths: tuple[int, ...] = (64, 128, 256), c_out: int = 256):
        super().__init__()
        layers: list[nn.Module] = []
        prev = c_in
        for w in widths:
            layers += [nn.Linear(prev, w), nn.ReLU()]
            prev = w
        self.point = nn.Sequential(*layers)
        self.head = nn.Linear(prev, c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled() or len(x) <= self.CHUNK:
            return self.head(self.point(x).max(dim=1).values)
        # without gradients (sampling), a few samples at a time: the (B, N, 256) activations of hundreds of draws' hands
        # do not fit a CPU's cache and the pass was memory-bound (re-encoding 480 hands: 0.06 s in chunks of 16 against
        # 0.16-0.3 s at once, the same numbers bitwise)
        return self.head(torch.cat([self.point(x[i:i + self.CHUNK]).max(dim=1).values for i in range(0, len(x), self.CHUNK)]))

    #: Samples per chunk of a pass without gradients.
    CHUNK = 16


# ---------------------------------------------------------------------------------------------------------------------
# Vector quantization


@dataclass
class QuantOut:
    """quantized : (B, D) straight-through (the forward value of the code, the gradient of the input)
    codes : (B, D) the chosen codebook vectors (no gradient to the encoder)
    indices : (B,) int64
    loss : () commitment loss, beta * mean ||z - sg(e)||^2
    perplexity : () exp of the entropy of the batch's code usage (1: one code, K: all codes equally)
    """

    quantized: torch.Tensor
    codes: torch.Tensor
    indices: torch.Tensor
    loss: torch.Tensor
    perplexity: torch.Tensor


class VectorQuantizer(nn.Module):
    """A codebook of ``K`` vectors of dimension ``D`` learned by exponential moving averages (VQ-VAE-2).

    The codebook term of the paper's L_h / L_o (||sg(z) - e||^2) is replaced by the EMA update, which moves each code
    to the mean of the vectors assigned to it; the commitment term beta ||z - sg(e)||^2 stays (beta 0.25, the original
    VQ-VAE's weight on it; the paper's code release, florasion/D-VQVAE, swaps the two weights). On the first training
    batch the codebook is initialised by k-means on the batch (``kmeans_iters`` Lloyd steps from K rows drawn with
    replacement); a code whose EMA count (its mean uses per batch) falls below ``dead_threshold`` is restarted at a
    jittered vector of the current batch. The counts are shares of a batch: a uniform use of 128 codes is 0.008 per
    code; 0.002 with decay 0.99 restarts a code used once in a batch about 140 steps after its last use. Random draws
    use torch's global generator, so a seeded run is deterministic.
    """

    def __init__(self, K: int, D: int, decay: float = 0.99, beta: float = 0.25, eps: float = 1e-5, dead_threshold: float = 0.002,
                 kmeans_iters: int = 10):
        super().__init__()
        self.K, self.D, self.decay, self.beta, self.eps = K, D, decay, beta, eps
        self.dead_threshold, self.kmeans_iters = dead_threshold, kmeans_iters
        self.register_buffer("embed", torch.randn(K, D) * 0.01)  # (K, D)
        self.register_buffer("cluster_size", torch.ones(K))  # (K,) EMA counts
        self.register_buffer("embed_avg", self.embed.clone())  # (K, D) EMA sums
        self.register_buffer("initted", torch.zeros((), dtype=torch.bool))
        self.register_buffer("restarts", torch.zeros((), dtype=torch.long))  # dead codes restarted so far

    def distances(self, z: torch.Tensor) -> torch.Tensor:
        """(B, K) squared distances of z (B, D) to the codes."""
        return (z.pow(2).sum(1, keepdim=True) - 2 * z @ self.embed.T + self.embed.pow(2).sum(1)[None])

    @torch.no_grad()
    def _kmeans_init(self, z: torch.Tensor) -> None:
        c = z[torch.randint(len(z), (self.K,))].clone()
        for _ in range(self.kmeans_iters):
            a = torch.cdist(z, c).argmin(1)
            counts = torch.bincount(a, minlength=self.K).to(z.dtype)
            sums = torch.zeros_like(c).index_add_(0, a, z)
            c = torch.where(counts[:, None] > 0, sums / counts.clamp(min=1)[:, None], c)
        counts = torch.bincount(torch.cdist(z, c).argmin(1), minlength=self.K).to(z.dtype)
        self.embed.copy_(c)
        self.cluster_size.copy_(counts / len(z))  # the share each code took: unused ones restart at once
        self.embed_avg.copy_(c * self.cluster_size[:, None])
        self.initted.fill_(True)

    @torch.no_grad()
    def _ema_update(self, z: torch.Tensor, idx: torch.Tensor) -> None:
        onehot = F.one_hot(idx, self.K).to(z.dtype)  # (B, K)
        self.cluster_size.mul_(self.decay).add_(onehot.mean(0), alpha=1 - self.decay)  # (K,) share of the batch
        self.embed_avg.mul_(self.decay).add_(onehot.T @ z / len(z), alpha=1 - self.decay)
        n = self.cluster_size.sum()
        size = (self.cluster_size + self.eps) / (n + self.K * self.eps) * n
        self.embed.copy_(self.embed_avg / size[:, None])
        dead = self.cluster_size < self.dead_threshold
        if dead.any():
            k = int(dead.sum())
            # batch vectors, jittered by a tenth of the batch's spread so restarted copies of one vector separate
            new = z[torch.randint(len(z), (k,))] + 0.1 * z.std(0, keepdim=True) * torch.randn(k, z.shape[1], dtype=z.dtype).to(z.device)
            share = 1.0 / len(z)  # as if used once in a batch
            self.embed[dead] = new
            self.embed_avg[dead] = new * share
            self.cluster_size[dead] = share
            self.restarts.add_(k)

    def lookup(self, indices: torch.Tensor) -> torch.Tensor:
        """(..., D) the codes of (...) int64 indices."""
        return self.embed[indices]

    def forward(self, z: torch.Tensor) -> QuantOut:
        zd = z.detach()
        if self.training and not bool(self.initted):
            self._kmeans_init(zd)
        idx = self.distances(zd).argmin(1)
        if self.training:
            self._ema_update(zd, idx)
            idx = self.distances(zd).argmin(1)
        codes = self.embed[idx]
        loss = self.beta * F.mse_loss(z, codes)
        probs = torch.bincount(idx, minlength=self.K).to(z.dtype) / len(idx)
        perplexity = torch.exp(-(probs * torch.log(probs + 1e-10)).sum())
        return QuantOut(z + (codes - z).detach(), codes, idx, loss, perplexity)


# ---------------------------------------------------------------------------------------------------------------------
# Hierarchy maps and the point transformer


def scatter_mean(x: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    """(size, C) mean of the rows of x (P, C) per target row ``index`` (P,) int64 (0 for targets nothing maps to)."""
    out = torch.zeros(size, x.shape[1], dtype=x.dtype, device=x.device).index_add_(0, index, x)
    count = torch.bincount(index, minlength=size).to(x.dtype).clamp(min=1)
    return out / count[:, None]


def scatter_max(x: torch.Tensor, index: torch.Tensor, size: int) -> torch.Tensor:
    """(size, C) elementwise max of the rows of x (P, C) per target row ``index`` (P,) int64 (-inf where nothing maps)."""
    return torch.full((size, x.shape[1]), -torch.inf, dtype=x.dtype, device=x.device).scatter_reduce(0, index[:, None].expand_as(x), x, "amax")


def gather(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """(P, C): each fine row takes the coarse row it maps to (x (M, C), index (P,) int64): the decoder's unpooling."""
    return x[index]


def neighbour_rows(x: torch.Tensor, knn: torch.Tensor) -> torch.Tensor:
    """(P, K, C): the rows of x (N, C) named by knn (P, K) int64; ``x[knn]`` by ``index_select``, which is twice as
    fast on a CPU (5.6 against 12.6 ms for 10k points x 16 neighbours x 32 channels, measured) and the same values."""
    return x.index_select(0, knn.reshape(-1)).view(*knn.shape, x.shape[-1])


class PointTransformerLayer(nn.Module):
    """One layer over each point's K nearest neighbours with the normal-guided position encoding (see module doc);
    residual, LayerNorm, feed-forward.

    feat (P, C), pos (P, 3) metres, normal (P, 3) unit, knn (P, K) int64 rows -> (P, C).
    """

    def __init__(self, dim: int, hidden: int | None = None, pe_scale: float = 100.0, dropout: float = 0.0, pe: str = "normal"):
        super().__init__()
        self.q, self.k, self.v = nn.Linear(dim, dim), nn.Linear(dim, dim), nn.Linear(dim, dim)
        if pe not in ("normal", "xyz"):
            raise ValueError(f"unknown position encoding {pe!r}; use 'normal' or 'xyz'")
        self.pe_kind = pe  # "normal": (|p_ij|, theta_ij), the paper's; "xyz": p_ij itself, Point Transformer's standard one
        self.pe = mlp([2 if pe == "normal" else 3, 16, dim])
        self.out = nn.Linear(dim, dim)
        self.norm1, self.norm2 = nn.LayerNorm(dim), nn.LayerNorm(dim)
        self.ff = mlp([dim, hidden or 2 * dim, dim])
        self.drop = nn.Dropout(dropout)
        self.pe_scale = pe_scale  # distances enter in cm: |p_ij| of neighbours is then of order 1

    @staticmethod
    def encoding_inputs(pos: torch.Tensor, normal: torch.Tensor, knn: torch.Tensor) -> torch.Tensor:
        """(P, K, 2): |p_ij| (metres) and theta_ij, the angle between p_ij and n_i (radians; pi/2 for j = i). Both are
        invariant to a rigid motion of the points with their normals."""
        d = neighbour_rows(pos, knn) - pos[:, None]  # (P, K, 3)
        r = d.norm(dim=-1)
        cos = (d * normal[:, None]).sum(-1) / r.clamp(min=1e-9)
        theta = torch.acos(cos.clamp(-1.0 + 1e-6, 1.0 - 1e-6))
        return torch.stack([r, theta], dim=-1)

    def pe_inputs(self, pos: torch.Tensor, normal: torch.Tensor, knn: torch.Tensor) -> torch.Tensor:
        """(P, K, 2 or 3) the position encoding MLP's input (distances in cm): the same for every layer of a level,
        so ``MeshUFormer`` computes it once per level and kind."""
        if self.pe_kind == "normal":
            enc = self.encoding_inputs(pos, normal, knn)
            return torch.stack([enc[..., 0] * self.pe_scale, enc[..., 1]], dim=-1)
        return (neighbour_rows(pos, knn) - pos[:, None]) * self.pe_scale

    def forward(self, feat: torch.Tensor, pos: torch.Tensor, normal: torch.Tensor, knn: torch.Tensor, pe_in: torch.Tensor | None = None) -> torch.Tensor:
        """``pe_in``: ``pe_inputs(pos, normal, knn)`` when the caller has it."""
        e = self.pe(self.pe_inputs(pos, normal, knn) if pe_in is None else pe_in)  # (P, K, C)
        q, k, v = self.q(feat), neighbour_rows(self.k(feat), knn), neighbour_rows(self.v(feat), knn)  # (P, C), (P, K, C), (P, K, C)
        # q . (k + e) and sum_j a_j (v + e)_j as batched matrix products (half the time of the elementwise form on a CPU)
        a = torch.softmax(torch.bmm(k + e, q[:, :, None]).squeeze(-1) / math.sqrt(q.shape[-1]), dim=1)  # (P, K)
        h = self.out(torch.bmm(self.drop(a)[:, None, :], v + e).squeeze(1))
        feat = self.norm1(feat + h)
        return self.norm2(feat + self.ff(feat))


@dataclass
class Hierarchy:
    """A flattened batch of voxel hierarchies (see ``graspkit.geometry.voxel.point_hierarchy``).

    pos[l] : (P_l, 3) metres; normal[l] : (P_l, 3); knn[l] : (P_l, K) global rows of level l
    assign[l] : (P_l,) global rows of level l + 1; batch[l] : (P_l,) sample of each row; sizes : P_l per level
    B : samples in the batch
    """

    pos: list
    normal: list
    knn: list
    assign: list
    batch: list
    sizes: list
    B: int

    @classmethod
    def collate(cls, points: torch.Tensor, normals: torch.Tensor, assigns: list[list], knns: list[list]) -> "Hierarchy":
        """points / normals (B, N, 3) (level 0, already moved: e.g. rotated), or lists of B (N_b, 3) tensors when the
        samples differ in size; assigns[b][l] (M_l,), knns[b][l] (M_l, K) numpy or torch int64 per sample. Coarse
        positions are the scatter-mean of the finer level, coarse normals the normalised mean of its normals."""
        B = len(points)
        L = len(knns[0])
        n0 = [int(len(p)) for p in points]
        pos, nrm = [torch.cat(list(points)).reshape(-1, 3)], [torch.cat(list(normals)).reshape(-1, 3)]
        knn, assign, batch, sizes = [], [], [torch.arange(B).repeat_interleave(torch.tensor(n0))], [sum(n0)]
        counts = [n0] + [[int(len(knns[b][lv])) for b in range(B)] for lv in range(1, L)]
        offsets = [np.concatenate([[0], np.cumsum(c)[:-1]]) for c in counts]  # each sample's first row per level
        for lv in range(L):
            knn.append(torch.cat([torch.as_tensor(knns[b][lv]) + offsets[lv][b] for b in range(B)]))
        for lv in range(L - 1):
            a = torch.cat([torch.as_tensor(assigns[b][lv]) + offsets[lv + 1][b] for b in range(B)])
            m = sum(counts[lv + 1])
            assign.append(a)
            pos.append(scatter_mean(pos[lv], a, m))
            n = scatter_mean(nrm[lv], a, m)
            nrm.append(n / n.norm(dim=1, keepdim=True).clamp(min=1e-9))
            batch.append(torch.arange(B).repeat_interleave(torch.tensor(counts[lv + 1])))
            sizes.append(m)
        return cls(pos, nrm, knn, assign, batch, sizes, B)

    def to(self, device) -> "Hierarchy":
        """The same hierarchy with its tensors on ``device``."""
        mv = lambda ts: [t.to(device) for t in ts]  # noqa: E731
        return Hierarchy(mv(self.pos), mv(self.normal), mv(self.knn), mv(self.assign), mv(self.batch), list(self.sizes), self.B)


class MeshUFormer(nn.Module):
    """The Mesh UFormer over a flattened hierarchy: per level ``depth`` point-transformer layers, scatter-mean down to
    the next level (features widened by a linear map), and, with ``decode``, gather back up with the encoder's skip
    features added and ``depth`` more layers per level.

    forward(feat (P_0, C_in), hier) -> (per-point features (P_0, dims[0]) if decode else None,
    global features (B, 2 * dims[-1]): max and mean over the coarsest level).
    """

    def __init__(self, c_in: int, dims: tuple[int, ...] = (64, 96, 128), depth: int = 1, decode: bool = False, dropout: float = 0.0,
                 c_level: int = 0, global_context: bool = False, pe: str = "normal"):
        super().__init__()
        self.inp = nn.Linear(c_in, dims[0])
        self.enc = nn.ModuleList([nn.ModuleList([PointTransformerLayer(d, dropout=dropout, pe=pe) for _ in range(depth)]) for d in dims])
        self.down = nn.ModuleList([nn.Linear(a, b) for a, b in zip(dims, dims[1:])])
        # c_level > 0: per-level inputs (e.g. the contact depth at every level, the paper's D) added after each down step
        self.level_in = nn.ModuleList([nn.Linear(c_level, b) for b in dims[1:]]) if c_level else None
        # global_context: the coarsest level's pooled features are added back to each of its points before decoding
        self.context = nn.Linear(2 * dims[-1], dims[-1]) if global_context else None
        self.decode = decode
        if decode:
            self.up = nn.ModuleList([nn.Linear(b, a) for a, b in zip(dims, dims[1:])])
            self.dec = nn.ModuleList([nn.ModuleList([PointTransformerLayer(d, dropout=dropout, pe=pe) for _ in range(depth)]) for d in dims[:-1]])

    def forward(self, feat: torch.Tensor, hier: Hierarchy, level_feat: list | None = None):
        """``level_feat``: with c_level, [(P_l, c_level) for l = 1 .. L-1], the per-level inputs."""
        x = self.inp(feat)
        skips = []
        pe_in: dict = {}  # (level, kind, scale) -> the position encoding's input, shared by the level's layers

        def run(layer, x, lv):
            key = (lv, layer.pe_kind, layer.pe_scale)
            if key not in pe_in:
                pe_in[key] = layer.pe_inputs(hier.pos[lv], hier.normal[lv], hier.knn[lv])
            return layer(x, hier.pos[lv], hier.normal[lv], hier.knn[lv], pe_in[key])

        for lv, layers in enumerate(self.enc):
            for layer in layers:
                x = run(layer, x, lv)
            skips.append(x)
            if lv < len(self.down):
                x = self.down[lv](scatter_mean(x, hier.assign[lv], hier.sizes[lv + 1]))
                if self.level_in is not None:
                    x = x + self.level_in[lv](level_feat[lv])
        b = hier.batch[len(self.enc) - 1]
        g = torch.cat([scatter_max(x, b, hier.B), scatter_mean(x, b, hier.B)], dim=1)
        if not self.decode:
            return None, g
        if self.context is not None:
            x = x + self.context(g)[b]
        for lv in range(len(self.enc) - 2, -1, -1):
            x = gather(self.up[lv](x), hier.assign[lv]) + skips[lv]
            for layer in self.dec[lv]:
                x = run(layer, x, lv)
        return x, g


# ---------------------------------------------------------------------------------------------------------------------
# Gated PixelCNN prior


class _GatedLayer(nn.Module):
    """One gated layer with a vertical stack (the rows above) and a horizontal stack (the row to the left; the cell's
    own input is excluded by ``mask_a`` in the first layer, its earlier features are seen from then on), the class
    embedding added inside both gates."""

    def __init__(self, dim: int, kernel: int, n_classes: int, mask_a: bool, residual: bool):
        super().__init__()
        self.dim, self.kernel, self.mask_a, self.residual = dim, kernel, mask_a, residual
        k = kernel // 2
        self.v_conv = nn.Conv2d(dim, 2 * dim, (k + 1, kernel), padding=(k, k))
        self.v_to_h = nn.Conv2d(2 * dim, 2 * dim, 1)
        self.h_conv = nn.Conv2d(dim, 2 * dim, (1, k + 1), padding=(0, k))
        self.h_out = nn.Conv2d(dim, dim, 1)
        self.cls = nn.Embedding(n_classes, 4 * dim)

    @staticmethod
    def _gate(x: torch.Tensor) -> torch.Tensor:
        a, b = x.chunk(2, dim=1)
        return torch.tanh(a) * torch.sigmoid(b)

    def forward(self, xv: torch.Tensor, xh: torch.Tensor, label: torch.Tensor):
        H, W = xv.shape[2:]
        if self.mask_a:  # nothing of the current cell (or, in the vertical stack, its row) may leak in
            self.v_conv.weight.data[:, :, -1].zero_()
            self.h_conv.weight.data[:, :, :, -1].zero_()
        c = self.cls(label)[:, :, None, None]
        cv, ch = c.chunk(2, dim=1)
        # the kernel's last row is row i; zeroed in the first layer, so the vertical stack sees rows < i only, and
        # from then on rows < i of the inputs through its own row of the previous layer
        v = self.v_conv(xv)[:, :, :H, :]
        out_v = self._gate(v + cv)
        h = self.h_conv(xh)[:, :, :, :W]  # columns <= j of row i (< j in the first layer)
        out_h = self._gate(h + self.v_to_h(v) + ch)
        out_h = self.h_out(out_h)
        if self.residual:
            out_h = out_h + xh
        return out_v, out_h


class GatedPixelCNN(nn.Module):
    """Prior over a (H, W) grid of codebook indices in raster order, conditioned on a class label.

    ``given`` (H, W) bool marks cells that are inputs, never predicted (DVQ-VAE's column 0, the object index repeated):
    they are embedded with their own table. forward(grid (B, H, W) int64, label (B,) int64) -> logits (B, K, H, W);
    the logits of cell (i, j) depend only on cells before it in raster order (tests check it).
    """

    def __init__(self, K: int, n_classes: int, grid: tuple[int, int] = (3, 3), dim: int = 64, layers: int = 6, kernel: int = 3,
                 given: torch.Tensor | None = None):
        super().__init__()
        self.K, self.grid = K, grid
        self.register_buffer("given", given if given is not None else torch.zeros(grid, dtype=torch.bool))
        self.embed = nn.Embedding(K, dim)
        self.embed_given = nn.Embedding(n_classes if given is not None else 1, dim)
        self.layers = nn.ModuleList([_GatedLayer(dim, kernel, n_classes, mask_a=(i == 0), residual=(i > 0)) for i in range(layers)])
        self.head = nn.Sequential(nn.Conv2d(dim, 4 * dim, 1), nn.ReLU(), nn.Conv2d(4 * dim, K, 1))

    def forward(self, grid: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
        return self.head(self._features(grid, label))

    def _features(self, grid: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
        """(B, dim, H', W) the horizontal stack's last features of a (B, H', W) grid (H' <= H rows: the stacks are
        causal in rows, so the features of rows < H' are those of the whole grid's)."""
        g = self.given[None, : grid.shape[1]]
        x = torch.where(g[..., None], self.embed_given(grid.clamp(max=self.embed_given.num_embeddings - 1)), self.embed(grid.clamp(max=self.K - 1)))
        x = x.permute(0, 3, 1, 2)  # (B, dim, H', W)
        xv, xh = x, x
        for layer in self.layers:
            xv, xh = layer(xv, xh, label)
        return xh

    @torch.no_grad()
    def sample(self, given_grid: torch.Tensor, label: torch.Tensor, temperature: float = 1.0, generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, H, W) int64: the given cells of ``given_grid`` kept, every other cell drawn in raster order.

        The logits of cell (i, j) depend on the label and the cells before it only, so each step runs the network once
        per distinct (label, earlier cells) among the B rows (one for a whole batch's first cell), on rows 0..i of the
        grid, and the head on cell (i, j) alone; the draws are those of running it on every row and the whole grid
        (a test checks it against that), at about 0.65 of the cost for DVQ-VAE's 3x3 grid."""
        grid = given_grid.clone()
        B, (H, W) = len(grid), self.grid
        for i in range(H):
            for j in range(W):
                if self.given[i, j]:
                    continue
                key = torch.cat([label[:, None], grid.reshape(B, H * W)[:, : i * W + j]], 1)
                rows, inverse = torch.unique(key, dim=0, return_inverse=True)
                first = torch.full((len(rows),), B, dtype=torch.long, device=grid.device)
                first = first.scatter_reduce(0, inverse, torch.arange(B, device=grid.device), "amin")
                feats = self._features(grid[first, : i + 1], label[first])[:, :, i : i + 1, j : j + 1]
                logits = self.head(feats)[:, :, 0, 0][inverse] / max(temperature, 1e-6)
                # drawn on the CPU with a CPU generator: the same draws on any device
                grid[:, i, j] = torch.multinomial(torch.softmax(logits, dim=1).cpu(), 1, generator=generator)[:, 0].to(grid.device)
        return grid
