"""ranker
======

A learned hold predictor for the learned sampler's ranking (``SampleConfig.ranker``): of the refined draws of an
object, which will hold in the strict six-direction test? The sampler ranks its draws twice (the prescreen's coarse
closings, then the finalists' full closings, ``graspkit.grasp.learned.sampler``); each stage has a head of its own here,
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
  With gtta labels (``RankerConfig.gtta``) a second MLP per stage regresses the displacement (``gtta_cm``); ranking
  by it did not lower the displacement of the kept draws (``docs/experiments.md``), so the shipped ranker has none.
  A small MLP in torch, not a gradient-boosted tree library: torch is already the package's dependency and the
  weights then load like the samplers' (safetensors, a card beside them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from graspkit.geometry.frames import principal_axes
from graspkit.grasp.learned.config import SampleConfig
from graspkit.hand.params import GLOBAL_ORIENT, HAND_POSE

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
    axes, mean = principal_axes(vertices)
    return np.sort(np.ptp((np.asarray(vertices, dtype=np.float64) - mean) @ axes, axis=0))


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
    x = closer.model.pose_grasps(p, vertex_ids=closer.ids).vertices
    sd = sdf(x).double().numpy()  # (K, P) metres, negative inside
    nrm = sdf.normals(x).double().numpy()  # (K, P, 3) outward
    x = x.double().numpy()
    rot = Rotation.from_rotvec(params[:, GLOBAL_ORIENT]).as_matrix()  # (K, 3, 3) hand to world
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
    out += [np.linalg.norm(mean_n, axis=1, keepdims=True), mean_n, ch * 10.0, near.mean(1, keepdims=True), ext, params[:, HAND_POSE],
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


def rank_score(ranker: HoldRanker, stage: str, features: np.ndarray, evenness_weight: float = 0.0,
               score: np.ndarray | None = None) -> np.ndarray:
    """(K,) float64 the sampler's ranking score of draws (lower first) from their ``hold_features`` (K, F): the
    ranker's score alone when ``evenness_weight`` is 0, else minus its probability of holding plus
    ``evenness_weight`` times the evenness (``evenness``, 0 best, 1 one-sided). ``score``: the ranker's score of
    these features, when the caller has it."""
    score = ranker.score(stage, features) if score is None else score
    if evenness_weight > 0:
        score = -hold_probability(score) + evenness_weight * evenness(features)
    return score


_RANKERS: dict = {}


#: The hold ranker's weights format (``graspkit.nn.weights``).
RANKER_FORMAT = "graspkit.hold_ranker"


def load_ranker(spec: str):
    """(HoldRanker in eval mode, its training config dict, card or None) of a shipped name (``hold_ranker``) or a
    weights path."""
    from graspkit.nn.weights import build_model_of, fill_model, read_card, read_tensors

    path, tensors, config = read_tensors(spec, RANKER_FORMAT, "hold ranker")
    model = fill_model(build_model_of(path, lambda: HoldRanker(RankerConfig(**config["ranker"]), int(config["features"]))), tensors, path)
    return model, config, read_card(path)


def get_ranker(spec: str):
    """(``HoldRanker``, card or None, weights path) of a shipped name or weights path, loaded once per process."""
    from graspkit.nn.weights import resolve

    path = resolve(spec).resolve()
    if path not in _RANKERS:
        net, _, card = load_ranker(str(path))
        _RANKERS[path] = (net, card, path)
    return _RANKERS[path]


def rank_refined(mesh, params: np.ndarray, facts: dict, hand, cfg: SampleConfig, sdf=None, stride: int = 1, hull=None) -> np.ndarray:
    """(K,) order of refined hands (K, 61), best first: those whose thumb and at least three links touch the object
    (the synthesizer's opposition check), then, with ``cfg.ranker`` (the default), by the learned hold ranker's score
    of the stage ("coarse" for the prescreen's ``stride`` > 1, else "full") with the evenness and hull terms; without
    one, by how evenly their contacts surround the object (``Closer.surround``, 0 best). ``stride``: the features from
    every k-th hand vertex (the prescreen's); ``hull``: the object's ``hull_planes`` when the caller has them."""
    from graspkit.grasp.closing import CloseConfig, Closer
    from graspkit.grasp.learned.refine import object_sdf

    if sdf is None:
        sdf = object_sdf(mesh, cfg, hand.v_template.dtype)
    touching = facts["touching"]
    closer = Closer(hand, CloseConfig(stride=stride))
    if cfg.ranker:
        net, stage = get_ranker(cfg.ranker)[0], "coarse" if stride > 1 else "full"
        feats = hold_features(sdf, closer, params, mesh, touching)
        learned = net.score(stage, feats)
        score = rank_score(net, stage, feats, cfg.rank_evenness_weight, score=learned)
    else:
        score = closer.surround(sdf, params)
    if hull_ranks(cfg):
        vol = hull_volume_cm3(hull_planes(mesh.vertices) if hull is None else hull, closer, params)
        if cfg.rank_hull_gate:  # times the ranker's probability of not holding
            vol = vol * (1.0 - hold_probability(learned))
        score = score + cfg.rank_hull_weight * vol
    return np.lexsort((score, ~opposed(touching)))


def hull_ranks(cfg: SampleConfig) -> bool:
    """Whether the hull term enters the ranking: a weight, and a ranker for the gate (``SampleConfig.rank_hull_gate``)."""
    return cfg.rank_hull_weight > 0 and (bool(cfg.ranker) or not cfg.rank_hull_gate)


def hull_planes(vertices: np.ndarray, merge_m: float = 0.0005) -> np.ndarray:
    """(H, 4) the face planes of the convex hull of (V, 3) vertices (metres): unit outward normal and offset, a point x
    inside when ``x @ n + offset < 0`` for every plane. Facets within ``merge_m`` of coplanar are merged (qhull's
    ``C-`` option): a scanned banana's hull of 6,554 triangles becomes 83 planes, whose signed distance inside differs
    from the full hull's by at most 1.1 mm (1.1-1.3 mm on four YCB objects, 20,000 points in their boxes)."""
    from scipy.spatial import ConvexHull, QhullError

    v = np.asarray(vertices, dtype=np.float64)
    try:
        return np.unique(np.round(ConvexHull(v, qhull_options=f"Qt C-{merge_m:g}").equations, 9), axis=0)
    except QhullError:  # a dense noisy scan's merge can fail ("only 4 facets remain"): the exact hull, unmerged
        return np.unique(np.round(ConvexHull(v, qhull_options="Qt").equations, 9), axis=0)


def hull_volume_cm3(planes: np.ndarray, closer, params: np.ndarray, soft_m: float = 0.003) -> np.ndarray:
    """(K,) an estimate of the volume (cm³) of hands (K, 61) inside a convex hull (``hull_planes``, metres), what the
    paper's penetration volume [dvq] measures: per link, its volume (the convex hull of its points ``closer`` poses,
    at the template) times the mean over those points of min(1, depth inside the hull / ``soft_m``), summed over
    the links. No mesh boolean (manifold3d took 20 ms a hand, too slow for the ranking's 240 draws): the signed
    distance to the hull is the largest of its planes', a matrix product for all the hands. Against the exact
    intersection with the hull (manifold3d) on 20 sampled grasps each of four YCB objects, the estimate's mean was
    within 15 % of the exact one (power drill 13.0 against 14.0 cm³, banana 4.2 against 4.0) and their correlation
    0.76-0.99."""
    from scipy.spatial import ConvexHull

    dtype = closer.model.v_template.dtype
    pl = torch.as_tensor(np.asarray(planes), dtype=dtype)  # (H, 4)
    link = closer.link.numpy()  # (P,) link of each posed point
    rest = closer.model.v_template.double().numpy()[closer.ids.numpy()]  # (P, 3) the points at the template
    vol_cm3 = np.array([ConvexHull(rest[link == j]).volume for j in range(int(link.max()) + 1)]) * 1e6  # (links,)
    with torch.no_grad():
        p = torch.as_tensor(np.asarray(params), dtype=dtype)
        x = closer.model.pose_grasps(p, vertex_ids=closer.ids).vertices
        inside = ((x @ pl[:, :3].T + pl[:, 3]).amax(-1).neg() / soft_m).clamp(0, 1).double().numpy()  # (K, P)
    share = np.stack([inside[:, link == j].mean(1) for j in range(len(vol_cm3))], 1)  # (K, links)
    return share @ vol_cm3
