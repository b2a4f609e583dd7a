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
  the sampler closes them, the full closing put through ``graspkit.metrics.simulate.strict_test``; optionally
  (``gtta_dirs``) also its gtta displacement with gravity from random directions.
* **Model** (``HoldRanker``): per stage a two-layer MLP (``hidden`` units, ReLU, dropout) on standardised features,
  the standardisation stored with the weights; trained by ``fit_ranker`` (AdamW, binary cross-entropy, seeded).
  With gtta labels (``RankerConfig.gtta``) a second MLP per stage regresses the displacement, which the sampler can
  add to its score (``SampleConfig.rank_gtta_weight``): measured, it did not lower the displacement of the kept
  draws (README, "The hold ranker"), so the shipped ranker has none.
  A small MLP in torch, not a gradient-boosted tree library: torch is already the package's dependency and the
  weights then load like the samplers' (safetensors, a card beside them).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

logger = logging.getLogger(__name__)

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
    #: Also a head per stage that regresses the draw's gtta displacement (``gtta_label``, cm): trained when the
    #: labelled draws carry gtta labels (``labelled_draws``' "gtta").
    gtta: bool = False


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


#: Displacement at which the gtta label is clipped, cm: 35 steps of free fall take the object 10.4 cm.
GTTA_CLIP_CM = 10.0


def gtta_label(gtta: np.ndarray) -> np.ndarray:
    """(N,) float32 cm: the mean over the labelled gravity directions of (N, G) gtta displacements (metres, NaN for a
    failed simulation, left out), clipped to ``GTTA_CLIP_CM``; NaN where every direction failed."""
    g = np.asarray(gtta, dtype=np.float64) * 100.0
    ok = np.isfinite(g)
    mean = np.where(ok, np.minimum(g, GTTA_CLIP_CM), 0.0).sum(1) / np.maximum(ok.sum(1), 1)
    return np.where(ok.any(1), mean, np.nan).astype(np.float32)


class HoldRanker(nn.Module):
    """A head per stage (``STAGES``); ``score(stage, features)`` (K,) float64, lower = more likely to hold. With
    ``cfg.gtta`` also a head per stage "STAGE_gtta": ``gtta_cm(stage, features)`` (K,) the predicted gtta
    displacement, cm."""

    def __init__(self, cfg: RankerConfig | None = None, n_features: int = N_FEATURES):
        super().__init__()
        self.cfg = cfg or RankerConfig()
        names = list(STAGES) + ([f"{s}_gtta" for s in STAGES] if self.cfg.gtta else [])
        self.heads = nn.ModuleDict({s: _Head(n_features, self.cfg.hidden, self.cfg.dropout) for s in names})

    @torch.no_grad()
    def _run(self, head: str, features: np.ndarray) -> np.ndarray:
        was = self.training
        self.eval()
        out = self.heads[head](torch.as_tensor(np.asarray(features, dtype=np.float32)))
        self.train(was)
        return out.double().numpy()

    def score(self, stage: str, features: np.ndarray) -> np.ndarray:
        return -self._run(stage, features)

    def gtta_cm(self, stage: str, features: np.ndarray) -> np.ndarray | None:
        """(K,) float64 predicted gtta displacement, cm; None for a ranker without gtta heads."""
        return self._run(f"{stage}_gtta", features) if f"{stage}_gtta" in self.heads else None


def hold_probability(score: np.ndarray) -> np.ndarray:
    """(K,) float64 the probability of holding of draws whose ``HoldRanker.score`` (minus the logit) this is."""
    return 1.0 / (1.0 + np.exp(np.clip(score, -700.0, 700.0)))  # exp(709) overflows


def rank_score(ranker: HoldRanker, stage: str, features: np.ndarray, evenness_weight: float = 0.0, gtta_weight: float = 0.0,
               score: np.ndarray | None = None) -> np.ndarray:
    """(K,) float64 the sampler's ranking score of draws (lower first) from their ``hold_features`` (K, F): the
    ranker's score alone when both weights are 0, else minus its probability of holding plus ``evenness_weight`` times
    the evenness (``evenness``, 0 best, 1 one-sided) plus ``gtta_weight`` times the predicted gtta displacement (cm;
    only for a ranker with gtta heads). ``score``: the ranker's score of these features, when the caller has it."""
    score = ranker.score(stage, features) if score is None else score
    gtta = ranker.gtta_cm(stage, features) if gtta_weight > 0 else None
    if evenness_weight > 0 or gtta is not None:
        score = -hold_probability(score) + evenness_weight * evenness(features)
        if gtta is not None:
            score = score + gtta_weight * gtta
    return score


def fit_ranker(features: dict[str, np.ndarray], hold: np.ndarray, cfg: RankerConfig | None = None, progress=None,
               gtta: np.ndarray | None = None) -> tuple[HoldRanker, list[dict]]:
    """A ``HoldRanker`` trained on labelled draws: ``features`` {stage: (N, F) float32}, ``hold`` (N,) bool (the strict
    verdicts of the draws' full closings), ``gtta`` (N,) cm (``gtta_label``; NaN rows left out), needed with
    ``cfg.gtta``. Returns the model (eval mode) and the per-epoch history [{stage, epoch, loss}]. Deterministic for a
    seed (one torch thread or not: the batches are small and the sums short). The gtta heads' loss: mean squared error
    in cm."""
    cfg = cfg or RankerConfig()
    if cfg.gtta and gtta is None:
        raise ValueError("fit_ranker: cfg.gtta needs the draws' gtta labels")
    torch.manual_seed(cfg.seed)
    model = HoldRanker(cfg, next(iter(features.values())).shape[1])
    history = []
    for name in model.heads:
        stage, regress = name.removesuffix("_gtta"), name.endswith("_gtta")
        head = model.heads[name]
        x = torch.as_tensor(np.asarray(features[stage], dtype=np.float32))
        y = torch.as_tensor(np.asarray(gtta if regress else hold, dtype=np.float32))
        if regress:
            keep = torch.isfinite(y)
            x, y = x[keep], y[keep]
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
                if regress:
                    loss = nn.functional.mse_loss(head(x[b]), y[b])
                else:
                    loss = nn.functional.binary_cross_entropy_with_logits(head(x[b]), y[b])
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(b)
            history.append({"stage": name, "epoch": ep + 1, "loss": total / max(1, len(x))})
            if progress:
                progress(name, ep + 1, cfg.epochs, history[-1]["loss"])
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


def labelled_draws(mesh, draws: int, seed: int, cache_dir: str, model: str = "dvqvae2", gtta_dirs: int = 0,
                   strict: bool = True, thumb_open_deg: float | None = None, prescreen_stride: int | None = None,
                   prescreen_steps: int | None = None) -> dict[str, np.ndarray]:
    """``draws`` learned draws of the sampler on a closed mesh (metres), closed as the sampler closes them (the
    prescreen's coarse closing and the full one, from the same learned hands) and the full closing tested:
    {"coarse", "full": (D, N_FEATURES) float32, "surround_coarse", "surround_full": (D,) the ranking's evenness,
    "hold": (D,) bool, the strict verdicts, "seconds": () the strict tests' time, "gtta": (D, G) float32 metres, the
    gtta displacement with gravity along each of ``gtta_dirs`` random directions "gtta_dir" (D, G, 3), seeded by
    ``seed`` (random: the benchmark turns the object at random, so gravity comes from any direction relative to it;
    only with ``gtta_dirs`` > 0)}. ``strict=False``: no strict test (no "hold", "seconds"). ``cache_dir``: the convex
    decompositions' cache. ``thumb_open_deg``, ``prescreen_stride``, ``prescreen_steps``: the refinement's
    ``SampleConfig.refine_thumb_open_deg`` and the prescreen's closing (None: the sampler's defaults); the file records
    all three."""
    from dataclasses import replace

    from graspkit.hand import HandModel
    from graspkit.learn.sampler import SampleConfig, object_sdf, refine_grasps, sample_grasps
    from graspkit.metrics.simulate import ObjectDecomposition, hand_link_groups, strict_test
    from graspkit.synth.close import CloseConfig, Closer

    given = {"refine_thumb_open_deg": thumb_open_deg, "prescreen_stride": prescreen_stride, "prescreen_steps": prescreen_steps}
    cfg = SampleConfig(n=draws, seed=seed, model=model, ranker=None, **{k: v for k, v in given.items() if v is not None})
    sdf = object_sdf(mesh, cfg)
    hand = HandModel(dtype=torch.float32)
    raw = sample_grasps(mesh, replace(cfg, refine=False, rank_oversample=1), sdf=sdf).grasps.params
    coarse, fc = refine_grasps(mesh, raw, hand, cfg, sdf, stride=cfg.prescreen_stride, close_steps=cfg.prescreen_steps)
    full, ff = refine_grasps(mesh, raw, hand, cfg, sdf)
    out = {"coarse": hold_features(sdf, Closer(hand, CloseConfig(stride=cfg.prescreen_stride)), coarse, mesh, fc["touching"]),
           "full": hold_features(sdf, Closer(hand, CloseConfig(stride=1)), full, mesh, ff["touching"])}
    out["surround_coarse"], out["surround_full"] = evenness(out["coarse"]), evenness(out["full"])
    out["thumb_open_deg"] = np.float64(cfg.refine_thumb_open_deg)
    out["prescreen_stride"], out["prescreen_steps"] = np.int64(cfg.prescreen_stride), np.int64(cfg.prescreen_steps)
    h64 = HandModel(dtype=torch.float64)
    with torch.no_grad():
        hv = h64.pose_grasps(torch.as_tensor(full)).vertices.numpy()
    hf = h64.faces.numpy()
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir)
    groups = hand_link_groups(hv.shape[1])
    if strict:
        t0 = time.perf_counter()
        out["hold"] = np.array([bool(strict_test(v, hf, dec, stop_early=True, link_groups=groups).holds) for v in hv])
        out["seconds"] = np.float64(time.perf_counter() - t0)
    if gtta_dirs > 0:
        dirs = np.random.default_rng([seed, 1]).normal(size=(len(hv), gtta_dirs, 3))
        dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
        out["gtta_dir"] = dirs.astype(np.float32)
        out["gtta"] = np.array([[_gtta_or_nan(v, hf, dec, d) for d in dd] for v, dd in zip(hv, dirs)], dtype=np.float32)
    return out


def _gtta_or_nan(hand_v, hand_f, dec, direction) -> float:
    """gtta displacement (m) with gravity along ``direction``, NaN where the simulation fails."""
    from graspkit.metrics.simulate import SimulationError, gtta_displacement

    try:
        return gtta_displacement(hand_v, hand_f, dec, tuple(float(c) for c in direction))
    except SimulationError:
        return float("nan")


def _label_one(job: tuple) -> str:
    """Worker of ``label_objects``: one object's labelled draws, written to its file (atomically)."""
    torch.set_num_threads(1)
    from graspkit.synth.objects import build_object

    recipe, draws, seed, model, cache_dir, path, gtta_dirs, closing = job
    mesh = build_object(recipe)
    old = dict(np.load(path)) if Path(path).is_file() else None
    if old is not None and _closing(old) != closing:
        old = None  # labelled with another pre-shape or prescreen: label anew
    thumb, stride, steps = closing
    if old is not None:  # labelled before the gtta labels: the same draws again (seeded), the strict verdicts kept
        res = labelled_draws(mesh, draws, seed, cache_dir, model, gtta_dirs, strict=False, thumb_open_deg=thumb, prescreen_stride=stride,
                             prescreen_steps=steps)
        if all(np.array_equal(res[k], old[k]) for k in STAGES):
            res = {**old, **res}
        else:  # the draws came out otherwise (another torch build): label them anew
            logger.warning("%s: the draws differ from the labelled ones; labelling them again", path)
            old = None
    if old is None:
        res = labelled_draws(mesh, draws, seed, cache_dir, model, gtta_dirs, thumb_open_deg=thumb, prescreen_stride=stride, prescreen_steps=steps)
    tmp = path + ".tmp.npz"
    np.savez(tmp, **res)
    Path(tmp).replace(path)
    return path


#: The prescreen's closing of labelled files from before it was recorded (every 3rd vertex, 60 steps: the sampler's
#: defaults until December 2026).
LEGACY_PRESCREEN = (3, 60)


def _closing(labelled) -> tuple[float, int, int]:
    """(thumb swing, prescreen stride, prescreen steps) a labelled file's draws were closed with (files from before
    each was recorded: 0 and ``LEGACY_PRESCREEN``)."""
    thumb = float(labelled["thumb_open_deg"]) if "thumb_open_deg" in labelled else 0.0
    if "prescreen_stride" in labelled:
        return thumb, int(labelled["prescreen_stride"]), int(labelled["prescreen_steps"])
    return (thumb, *LEGACY_PRESCREEN)


def resolved_closing(thumb_open_deg: float | None = None, prescreen_stride: int | None = None,
                     prescreen_steps: int | None = None) -> tuple[float, int, int]:
    """The closing of labelled draws: each given value, else the sampler's default (``SampleConfig``)."""
    from graspkit.learn.sampler import SampleConfig

    d = SampleConfig()
    return (float(d.refine_thumb_open_deg if thumb_open_deg is None else thumb_open_deg),
            int(d.prescreen_stride if prescreen_stride is None else prescreen_stride), int(d.prescreen_steps if prescreen_steps is None else prescreen_steps))


def _stale(path: Path, gtta_dirs: int, closing: tuple[float, int, int]) -> bool:
    """Whether a labelled file must be labelled (again): missing, without the wanted gtta labels, or closed otherwise."""
    if not path.is_file():
        return True
    with np.load(path) as labelled:
        return (gtta_dirs > 0 and "gtta" not in labelled.files) or _closing(labelled) != closing


def label_objects(recipes: list[dict], folder: Path, draws: int, seed: int, cache_dir: str, model: str = "dvqvae2", workers: int = 1,
                  progress=None, gtta_dirs: int = 0, thumb_open_deg: float | None = None, prescreen_stride: int | None = None,
                  prescreen_steps: int | None = None) -> list[Path]:
    """``labelled_draws`` of every recipe's object (seed ``seed + index``), one ``folder/NNNNN.npz`` each; files
    already there are kept (an interrupted run resumes), those without gtta labels (when ``gtta_dirs`` > 0) given
    them, those closed with another thumb swing or prescreen labelled anew. ``workers`` processes (spawned; one torch thread
    each). Returns the files in the recipes' order."""
    import concurrent.futures
    import multiprocessing

    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{i:05d}.npz" for i in range(len(recipes))]
    closing = resolved_closing(thumb_open_deg, prescreen_stride, prescreen_steps)
    jobs = [(r, draws, seed + i, model, cache_dir, str(p), gtta_dirs, closing) for i, (r, p) in enumerate(zip(recipes, paths))
            if _stale(p, gtta_dirs, closing)]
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
    keys = ["coarse", "full", "surround_coarse", "surround_full", "hold"] + (["gtta"] if all("gtta" in q for q in parts) else [])
    out = {k: np.concatenate([q[k] for q in parts]) for k in keys}
    out["object"] = np.concatenate([np.full(len(q["hold"]), i) for i, q in enumerate(parts)])
    out["seconds"] = np.array([float(q["seconds"]) for q in parts])
    return out


def _finite(x: float) -> float | None:
    """x, or None for NaN (a model card is strict JSON)."""
    return None if not np.isfinite(x) else float(x)


def top_mean(score: np.ndarray, value: np.ndarray, group: np.ndarray, k: int) -> float:
    """The mean ``value`` of the best ``k`` draws of each group by ``score`` (lower first; NaN values left out),
    averaged over the groups: e.g. the gtta displacement a ranking that keeps k of each object's draws would give."""
    score, value, group = np.asarray(score), np.asarray(value, dtype=np.float64), np.asarray(group)
    means = []
    for idx in (np.flatnonzero(group == g) for g in np.unique(group)):
        v = value[idx[np.argsort(score[idx], kind="stable")[:k]]]
        if np.isfinite(v).any():
            means.append(np.nanmean(v))
    return float(np.mean(means)) if means else float("nan")


def evaluate_ranker(ranker: HoldRanker, data: dict[str, np.ndarray], keep: tuple[int, ...] = (1, 2, 4), evenness_weight: float = 1.0,
                    gtta_weight: float = 0.0) -> dict:
    """How a ranker, the sampler's ranking with it (``rank_score`` with these weights) and the evenness alone (the
    ranking without a ranker) order labelled draws of held-out objects: per stage the AUC of telling held from
    dropped draws and the hold rate of each object's best k draws (``top_hold``), both with the opposition check
    first as the sampler ranks; with gtta labels, also the best k draws' gtta displacement (cm, ``top_mean``) and
    the gtta heads' correlation with the label."""
    out = {"draws": int(len(data["hold"])), "objects": int(len(np.unique(data["object"]))), "hold_pct_all": float(100 * np.mean(data["hold"])),
           "weights": {"evenness": evenness_weight, "gtta": gtta_weight}}
    label = gtta_label(data["gtta"]) if "gtta" in data else None
    if label is not None:
        out["gtta_cm_all"] = float(np.nanmean(label))
    for stage in STAGES:
        opp = 1e3 * (data[stage][:, -1] > 0.5)
        scores = {"ranker": ranker.score(stage, data[stage]), "evenness": data[f"surround_{stage}"],
                  "sampler": rank_score(ranker, stage, data[stage], evenness_weight, gtta_weight)}
        row = {"auc": {name: _finite(auc(sc, data["hold"])) for name, sc in scores.items()}}
        for k in keep:
            row[f"hold_pct_best_{k}"] = {name: top_hold(sc - opp, data["hold"], data["object"], k) for name, sc in scores.items()}
            if label is not None:
                row[f"gtta_cm_best_{k}"] = {name: _finite(top_mean(sc - opp, label, data["object"], k)) for name, sc in scores.items()}
        pred = ranker.gtta_cm(stage, data[stage])
        if label is not None and pred is not None:
            ok = np.isfinite(label)
            row["gtta_head"] = {"correlation": _finite(np.corrcoef(pred[ok], label[ok])[0, 1]),
                                "rmse_cm": _finite(np.sqrt(np.mean((pred[ok] - label[ok]) ** 2))), "label_std_cm": _finite(label[ok].std())}
        out[stage] = row
    return out
