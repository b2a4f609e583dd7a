"""ranker
======

A learned hold predictor for the learned sampler's ranking (``SampleConfig.ranker``): of the refined draws of an
object, which will hold in the strict six-direction test? The sampler ranks its draws twice (the prescreen's coarse
closings, then the finalists' full closings, ``graspkit.learn.sampler``); each stage has a head of its own here,
trained on the same draws' verdicts.

* **Features** (``hold_features``, no physics): of closed hands on the object's SDF grid, in the hand's own frame
  (the global rotation undone, the palm centre the origin), so that they do not change when object and hand turn
  together. Per link (16): the share of its points within ``CONTACT_M`` of the surface or inside, their mean outward
  normal (3), their centroid from the object's vertex mean (3, decimetres; the vertex mean is where the strict test
  puts the mass) and the link's deepest point (mm, clipped to [-10, 5]); over the whole hand: the length of the mean
  normal of the points in contact (the ranking's evenness, ``Closer.surround``) and the normal itself (3), the
  vertex mean from the palm (3, dm), the share of points in contact, the object's extents along its principal axes
  (3, dm, smallest first), the hand pose (45, axis-angle radians) and whether the hand opposes (thumb and three links touching).
* **Labels** (``labelled_draws``): draws of the shipped sampler on *training-split* objects of ``data/grasps``
  (rebuilt from their recipes; never the validation objects, never YCB), each closed coarsely and on the full hand as
  the sampler closes them, the full closing put through ``graspkit.metrics.simulate.strict_test``.
* **Model** (``HoldRanker``): per stage a two-layer MLP (``hidden`` units, ReLU, dropout) on standardised features,
  the standardisation stored with the weights; trained by ``fit_ranker`` (AdamW, binary cross-entropy, seeded).
  A small MLP in torch, not a gradient-boosted tree library: torch is already the package's dependency and the
  weights then load like the samplers' (safetensors, a card beside them).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

#: A hand point within this distance of the surface (or inside) is in contact, metres (``Closer.surround``'s).
CONTACT_M = 0.003
#: Links of the hand model (palm + 15 finger joints).
LINKS = 16
#: Features per hand (``hold_features``): 16 links x 8, then 1 + 3 + 3 + 1 + 3 + 45 + 1.
N_FEATURES = LINKS * 8 + 57
#: Stages of the ranking, each with its own head: the prescreen's coarse closings and the finalists' full ones.
STAGES = ("coarse", "full")
#: Columns of ``hold_features``: the length of the contacts' mean normal, and the share of points in contact.
EVENNESS_COL, CONTACT_SHARE_COL = LINKS * 8, LINKS * 8 + 7


@dataclass
class RankerConfig:
    """How ``fit_ranker`` trains."""

    #: Hidden units of each head's two layers.
    hidden: int = 32
    #: Dropout after the first layer.
    dropout: float = 0.2
    #: AdamW weight decay.
    weight_decay: float = 1e-2
    #: AdamW learning rate.
    lr: float = 3e-3
    #: Passes over the labelled draws.
    epochs: int = 100
    #: Draws per batch.
    batch: int = 256
    #: Seed of the initialisation, the dropout and the batch order.
    seed: int = 0


def opposed(touching: np.ndarray) -> np.ndarray:
    """(K,) bool: the thumb and at least three links touch (the synthesizer's opposition check); ``touching`` (K, 16)
    bool per link, as ``Closer.close``'s facts give it."""
    from graspkit.hand.asset import FINGER_JOINTS

    touching = np.asarray(touching, dtype=bool)
    return touching[:, list(FINGER_JOINTS["thumb"])].any(1) & (touching.sum(1) >= 3)


def evenness(features: np.ndarray) -> np.ndarray:
    """(K,) ``Closer.surround`` of the hands whose ``hold_features`` (K, N_FEATURES) these are (the same points and
    contact distance): the length of their contacts' mean outward normal, 1 for a hand with no contact."""
    f = np.asarray(features, dtype=np.float64)
    return np.where(f[:, CONTACT_SHARE_COL] > 0, f[:, EVENNESS_COL], 1.0)


def principal_extents(vertices: np.ndarray) -> np.ndarray:
    """(3,) the extents of (V, 3) vertices along their principal axes, metres, smallest first: the object's size,
    whichever way it is turned (an axis-aligned box's extents change with the object's rotation)."""
    v = np.asarray(vertices, dtype=np.float64)
    v = v - v.mean(0)
    _, vecs = np.linalg.eigh(v.T @ v)
    return np.sort(np.ptp(v @ vecs, axis=0))


@torch.no_grad()
def hold_features(sdf, closer, params: np.ndarray, mesh, touching: np.ndarray) -> np.ndarray:
    """(K, N_FEATURES) float32 features of closed hands (K, 61) on a mesh (metres) and its SDF grid, from the points
    ``closer`` poses (its ``stride``); ``touching`` (K, 16) bool, the closing's facts. See the module docstring."""
    from scipy.spatial.transform import Rotation

    params = np.asarray(params, dtype=np.float64)
    k = len(params)
    if k == 0:
        return np.zeros((0, N_FEATURES), dtype=np.float32)
    p = torch.as_tensor(params, dtype=closer.model.v_template.dtype)
    x = closer.model(hand_pose=p[:, 13:58], global_orient=p[:, 10:13], transl=p[:, 58:61], betas=p[:, :10], vertex_ids=closer.ids).vertices
    sd = sdf(x).double().numpy()  # (K, P) metres, negative inside
    nrm = sdf.normals(x).double().numpy()  # (K, P, 3) outward
    x = x.double().numpy()
    rot = Rotation.from_rotvec(params[:, 10:13]).as_matrix()  # (K, 3, 3) hand to world
    link = closer.link.numpy()
    palm = x[:, link == 0].mean(1)  # (K, 3)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    com = verts.mean(0)
    xh = np.einsum("kji,kpj->kpi", rot, x - palm[:, None])  # hand frame
    nh = np.einsum("kji,kpj->kpi", rot, nrm)
    ch = np.einsum("kji,kj->ki", rot, com - palm)
    near = sd < CONTACT_M
    out = []
    for j in range(LINKS):
        sel = link == j
        m = near[:, sel].astype(np.float64)  # (K, n)
        cnt = m.sum(1)
        w = m / np.maximum(cnt, 1.0)[:, None]
        out.append(cnt[:, None] / max(1, int(sel.sum())))
        out.append(np.einsum("kn,kni->ki", w, nh[:, sel]))
        out.append((np.einsum("kn,kni->ki", w, xh[:, sel]) - ch) * (cnt[:, None] > 0) * 10.0)
        out.append(np.clip(-sd[:, sel].min(1), -0.01, 0.005)[:, None] * 1000.0)
    allw = near / np.maximum(near.sum(1), 1.0)[:, None]
    mean_n = np.einsum("kp,kpi->ki", allw, nh)
    ext = np.repeat(principal_extents(verts)[None], k, 0) * 10.0
    out += [np.linalg.norm(mean_n, axis=1, keepdims=True), mean_n, ch * 10.0, near.mean(1, keepdims=True), ext, params[:, 13:58],
            opposed(touching)[:, None].astype(np.float64)]
    return np.concatenate(out, 1).astype(np.float32)


class _Head(nn.Module):
    """One stage's MLP on standardised features: (K, F) -> (K,) logits of holding."""

    def __init__(self, n_features: int, hidden: int, dropout: float):
        super().__init__()
        self.register_buffer("mean", torch.zeros(n_features))
        self.register_buffer("std", torch.ones(n_features))
        self.net = nn.Sequential(nn.Linear(n_features, hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net((x - self.mean) / self.std)[:, 0]


class HoldRanker(nn.Module):
    """A head per stage (``STAGES``); ``score(stage, features)`` (K,) float64, lower = more likely to hold."""

    def __init__(self, cfg: RankerConfig | None = None, n_features: int = N_FEATURES):
        super().__init__()
        self.cfg = cfg or RankerConfig()
        self.heads = nn.ModuleDict({s: _Head(n_features, self.cfg.hidden, self.cfg.dropout) for s in STAGES})

    @torch.no_grad()
    def score(self, stage: str, features: np.ndarray) -> np.ndarray:
        was = self.training
        self.eval()
        logits = self.heads[stage](torch.as_tensor(np.asarray(features, dtype=np.float32)))
        self.train(was)
        return -logits.double().numpy()


def fit_ranker(features: dict[str, np.ndarray], hold: np.ndarray, cfg: RankerConfig | None = None, progress=None) -> tuple[HoldRanker, list[dict]]:
    """A ``HoldRanker`` trained on labelled draws: ``features`` {stage: (N, F) float32}, ``hold`` (N,) bool (the strict
    verdicts of the draws' full closings). Returns the model (eval mode) and the per-epoch history [{stage, epoch,
    loss}]. Deterministic for a seed (one torch thread or not: the batches are small and the sums short)."""
    cfg = cfg or RankerConfig()
    torch.manual_seed(cfg.seed)
    model = HoldRanker(cfg, next(iter(features.values())).shape[1])
    y = torch.as_tensor(np.asarray(hold, dtype=np.float32))
    history = []
    for stage in STAGES:
        head = model.heads[stage]
        x = torch.as_tensor(np.asarray(features[stage], dtype=np.float32))
        head.mean.copy_(x.mean(0))
        head.std.copy_(x.std(0) + 1e-6)
        opt = torch.optim.AdamW(head.net.parameters(), cfg.lr, weight_decay=cfg.weight_decay)
        g = torch.Generator().manual_seed(cfg.seed)
        head.train()
        for ep in range(cfg.epochs):
            perm = torch.randperm(len(x), generator=g)
            total = 0.0
            for lo in range(0, len(x), cfg.batch):
                b = perm[lo:lo + cfg.batch]
                loss = nn.functional.binary_cross_entropy_with_logits(head(x[b]), y[b])
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(b)
            history.append({"stage": stage, "epoch": ep + 1, "loss": total / max(1, len(x))})
            if progress:
                progress(stage, ep + 1, cfg.epochs, history[-1]["loss"])
    model.eval()
    return model, history


def auc(score: np.ndarray, hold: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` (lower = predicted to hold) for the boolean verdicts ``hold``; NaN
    without both kinds."""
    score, hold = np.asarray(score), np.asarray(hold, dtype=bool)
    pos, neg = score[hold], score[~hold]
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    return float((pos[:, None] < neg[None, :]).mean() + 0.5 * (pos[:, None] == neg[None, :]).mean())


def top_hold(score: np.ndarray, hold: np.ndarray, group: np.ndarray, k: int) -> float:
    """The hold rate, %, of the best ``k`` draws of each group (object) by ``score`` (lower first), averaged over
    the groups: what a ranking that keeps k of each object's draws would hold."""
    score, hold, group = np.asarray(score), np.asarray(hold, dtype=bool), np.asarray(group)
    rates = [hold[idx[np.argsort(score[idx], kind="stable")[:k]]].mean() for idx in (np.flatnonzero(group == g) for g in np.unique(group))]
    return float(100 * np.mean(rates)) if rates else float("nan")


def labelled_draws(mesh, draws: int, seed: int, cache_dir: str, model: str = "dvqvae2") -> dict[str, np.ndarray]:
    """``draws`` learned draws of the sampler on a closed mesh (metres), closed as the sampler closes them (the
    prescreen's coarse closing and the full one, from the same learned hands) and the full closing tested:
    {"coarse", "full": (D, N_FEATURES) float32, "surround_coarse", "surround_full": (D,) the ranking's evenness,
    "hold": (D,) bool, the strict verdicts, "seconds": () the strict tests' time}. ``cache_dir``: the convex
    decompositions' cache."""
    from dataclasses import replace

    from graspkit.hand import HandModel
    from graspkit.learn.sampler import SampleConfig, object_sdf, refine_grasps, sample_grasps
    from graspkit.metrics.simulate import ObjectDecomposition, hand_link_groups, strict_test
    from graspkit.synth.close import CloseConfig, Closer

    cfg = SampleConfig(n=draws, seed=seed, model=model, ranker=None)
    sdf = object_sdf(mesh, cfg)
    hand = HandModel(dtype=torch.float32)
    raw = sample_grasps(mesh, replace(cfg, refine=False, rank_oversample=1), sdf=sdf).grasps.params
    coarse, fc = refine_grasps(mesh, raw, hand, cfg, sdf, stride=cfg.prescreen_stride, close_steps=cfg.prescreen_steps)
    full, ff = refine_grasps(mesh, raw, hand, cfg, sdf)
    out = {"coarse": hold_features(sdf, Closer(hand, CloseConfig(stride=cfg.prescreen_stride)), coarse, mesh, fc["touching"]),
           "full": hold_features(sdf, Closer(hand, CloseConfig(stride=1)), full, mesh, ff["touching"])}
    out["surround_coarse"], out["surround_full"] = evenness(out["coarse"]), evenness(out["full"])
    h64 = HandModel(dtype=torch.float64)
    with torch.no_grad():
        hv = h64.pose_grasps(torch.as_tensor(full)).vertices.numpy()
    hf = h64.faces.numpy()
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir)
    groups = hand_link_groups(hv.shape[1])
    t0 = time.perf_counter()
    out["hold"] = np.array([bool(strict_test(v, hf, dec, stop_early=True, link_groups=groups).holds) for v in hv])
    out["seconds"] = np.float64(time.perf_counter() - t0)
    return out


def _label_one(job: tuple) -> str:
    """Worker of ``label_objects``: one object's labelled draws, written to its file (atomically)."""
    torch.set_num_threads(1)
    from graspkit.synth.objects import build_object

    recipe, draws, seed, model, cache_dir, path = job
    res = labelled_draws(build_object(recipe), draws, seed, cache_dir, model)
    tmp = path + ".tmp.npz"
    np.savez(tmp, **res)
    Path(tmp).replace(path)
    return path


def label_objects(recipes: list[dict], folder: Path, draws: int, seed: int, cache_dir: str, model: str = "dvqvae2", workers: int = 1,
                  progress=None) -> list[Path]:
    """``labelled_draws`` of every recipe's object (seed ``seed + index``), one ``folder/NNNNN.npz`` each; files
    already there are kept (an interrupted run resumes). ``workers`` processes (spawned; one torch thread each).
    Returns the files in the recipes' order."""
    import concurrent.futures
    import multiprocessing

    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{i:05d}.npz" for i in range(len(recipes))]
    jobs = [(r, draws, seed + i, model, cache_dir, str(p)) for i, (r, p) in enumerate(zip(recipes, paths)) if not p.is_file()]
    done = len(recipes) - len(jobs)
    if progress:
        progress(done, len(recipes))
    if jobs:
        if workers <= 1:
            results = map(_label_one, jobs)
        else:
            pool = concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            results = pool.map(_label_one, jobs)
        try:
            for _ in results:
                done += 1
                if progress:
                    progress(done, len(recipes))
        finally:
            if workers > 1:
                pool.shutdown(cancel_futures=True)
    return paths


def load_labelled(paths: list[Path]) -> dict[str, np.ndarray]:
    """The labelled draws of ``label_objects``' files, concatenated, with "object" (N,) the file's index."""
    parts = [dict(np.load(p)) for p in paths]
    out = {k: np.concatenate([q[k] for q in parts]) for k in ("coarse", "full", "surround_coarse", "surround_full", "hold")}
    out["object"] = np.concatenate([np.full(len(q["hold"]), i) for i, q in enumerate(parts)])
    out["seconds"] = np.array([float(q["seconds"]) for q in parts])
    return out


def _finite(x: float) -> float | None:
    """x, or None for NaN (a model card is strict JSON)."""
    return None if not np.isfinite(x) else float(x)


def evaluate_ranker(ranker: HoldRanker, data: dict[str, np.ndarray], keep: tuple[int, ...] = (1, 2, 4)) -> dict:
    """How a ranker and the evenness alone (the ranking without a ranker) order labelled draws of held-out objects:
    per stage the AUC of telling held from dropped draws and the hold rate of each object's best k draws
    (``top_hold``), both with the opposition check first as the sampler ranks."""
    out = {"draws": int(len(data["hold"])), "objects": int(len(np.unique(data["object"]))), "hold_pct_all": float(100 * np.mean(data["hold"]))}
    for stage in STAGES:
        opp = data[stage][:, -1] > 0.5
        learned = ranker.score(stage, data[stage])
        even = data[f"surround_{stage}"]
        row = {"auc": {"ranker": _finite(auc(learned, data["hold"])), "evenness": _finite(auc(even, data["hold"]))}}
        for k in keep:
            row[f"hold_pct_best_{k}"] = {"ranker": top_hold(learned - 1e3 * opp, data["hold"], data["object"], k),
                                         "evenness": top_hold(even - 1e3 * opp, data["hold"], data["object"], k)}
        out[stage] = row
    return out
