"""sampler
=======

``sample_grasps``: K grasps of an object from a learned sampler in one batched forward pass, then (by default) a
cheap, physics-free refinement and, for assets that stand upright, a filter that keeps grasps a person would lift the
object with.

* The object is centred on its bounding box (the frame the models were trained in), sampled into ``points`` surface
  points with normals (seeded) and its voxel hierarchy; the grasps are moved back to the asset's own frame.
* Refinement (``refine``): the synthesizer's approach and closing (``graspkit.synth.close.Closer``) started from the
  learned hand: its bend opened to ``refine_open`` of itself (twist, spread and the thumb's opposition kept; the thumb
  swung open, ``refine_thumb_open_deg``, for the span of a wide object), backed off along the palm normal until
  nothing is inside the object, moved in until it touches, then every joint closed until its link presses
  ``squeeze_mm`` into the object. The object's signed distance grid is the only geometry it
  queries: no physics.
* Ranking (``rank_oversample``): that many learned draws per wanted grasp, the kept ones those whose thumb and at
  least three links touch the object, then those the learned hold ranker (``ranker``, ``graspkit.learn.ranker``: a
  small MLP on physics-free features of the closed hand, trained on the strict test's verdicts of this sampler's
  draws on training-library objects) scores most likely to hold; with ``ranker=None``, those whose contacts surround
  it most evenly (the synthesizer's checks before its physics test). No physics at sampling time. With more draws
  than ``finalists`` per grasp, a prescreen first closes every draw coarsely (every ``prescreen_stride``-th vertex,
  ``prescreen_steps`` steps) and ranks them (the ranker's "coarse" head); only the best ``finalists`` per grasp are
  closed on the full hand and ranked again (its "full" head). Whether a draw can hold is a property of
  where the model put it: ranking more fresh draws per grasp (24 by default) holds more often, and ranking 4 holds
  more often than ranking 4 rigid perturbations of one draw (``benchmarks/bench_rank.py``, README "Ranking").
* Upright assets (``up`` "z" or "y"): grasps whose hand centroid lies in the lowest ``low_fraction`` of the object's
  height (or below it) cup the base from below; a person lifts a carton by its side or top. ``oversample`` times as many
  grasps are drawn and the first K that pass are kept (the rest, if too few pass, are the highest ones).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.synth.types import UP_AXES, from_below


@dataclass
class SampleConfig:
    """How ``sample_grasps`` samples."""

    #: Grasps wanted.
    n: int = 20
    #: Shipped model name or a .safetensors path.
    model: str = "dvqvae2"
    #: Refine by approach and closing on the object's SDF.
    refine: bool = True
    #: Pre-shape of the refinement: the learned bend scaled by this (0 flat, 1 the learned pose). Chosen with
    #: ``rank_oversample`` on held-out training-library objects (``benchmarks/bench_refine.py``), never on YCB.
    refine_open: float = 0.15
    #: The thumb CMC's bend in the refinement's pre-shape, degrees (negative: swung open, away from the fingers; the
    #: joint's limit is -20; 0: the thumb's bend opened like every other joint's, ``refine_open`` of itself), as the
    #: synthesizer swings it open on wide chords. On 71 held-out training-library objects x 12 grasps
    #: (``benchmarks/bench_rank.py --objects 50 --wide 21``, ``docs/sample/bench_rank_thumb.json``) -20 held 43.8 %
    #: against 39.3 % (paired +4.5 +- 1.4 points; the 21 wide objects 17.5 against 8.3 %) with a gtta displacement of
    #: 1.60 against 1.87 cm.
    refine_thumb_open_deg: float = -20.0
    #: The refinement's squeeze, mm: a link stops closing this far inside the object. On 50 held-out training-library
    #: objects x 12 grasps (``benchmarks/bench_rank.py``) 0.75 held 46.8 % against 43.0 % at 1 mm (paired per object
    #: +3.8 +- 1.6; 0.5 / 0.6 / 1.5 mm: 43.7 / 44.3 / 40.7 %), pressing in less (exact volume 0.21 against 0.30 cm³).
    squeeze_mm: float = 0.75
    #: The closing's fast steps for fingers clear of the object, at most (``CloseConfig.fast_factor``; 1: every step
    #: small).
    close_fast: int = 16
    #: Graded fast steps and a traced approach (``CloseConfig.graded``): a finger clear by c mm takes c / 1.5 steps
    #: at once (at most ``close_fast``), the approach moves by the hand's clearance. False: 4 steps at once past
    #: 6 mm (with ``close_fast=4``), the approach in 2 mm steps, as the synthesizer closes.
    close_graded: bool = True
    #: With ``close_graded``: the full closing's steps bounded by each finger's own levers
    #: (``CloseConfig.lever_steps``), not by the fixed 1.5 mm a step: fewer iterations once only a finger's distal
    #: joints still close (on the sample mug's 40 finalists 108 instead of 166). The prescreen keeps the fixed bound
    #: (its 40 coarse steps move a finger farther than 1.5 mm, so the lever bound would slow it). On 71 held-out
    #: training-library objects x 12 grasps (``docs/sample/bench_rank_lever.json``, paired with the fixed bound) hold
    #: 59.7 against 60.1 % (-0.4 +- 0.9 points), hull volume -0.04 +- 0.02 cm³, 0.083 against 0.100 s a grasp; its
    #: mean gtta displacement 1.27 against 1.06 cm is one grasp's simulation flinging the object 165 cm (a grasp that
    #: holds in the strict test; 1.08 cm without it). With 8 or 10 draws instead of 12, no faster (0.082, 0.081 s).
    close_lever: bool = True
    #: Learned draws per wanted grasp: the grasps kept are those whose thumb and most links touch the object, then
    #: those of the lowest ``surround + rank_effort_weight * ln(effort)`` (``rank_refined``); 1: no ranking. On 50
    #: held-out training-library objects x 12 grasps (``benchmarks/bench_rank.py``, prescreened, 2 finalists per
    #: grasp) the strict test held 28.3 % of the grasps kept from 4 draws, 37.0 % from 8, 42.8 % from 12 and 43.5 %
    #: from 16 (gtta displacement 1.94, 1.47, 1.32, 1.19 cm), at 0.095, 0.112 and 0.136 s per grasp from 8, 12, 16.
    #: 24 (the default since December 2026), with the cheaper prescreen below (every 6th vertex, 40 steps), that the
    #: draws' re-encoding in chunks (``PointNet``) paid for: on 71 held-out training-library objects x 12 grasps
    #: (``bench_rank.py --objects 50 --wide 21``, ``docs/sample/bench_rank_cheap_prescreen.json``) 46.9 % held against
    #: 43.8 % with 12 (paired +3.2 +- 2.0 points; 16 draws so prescreened: +0.0 +- 2.1), displacement 1.51 against
    #: 1.60 cm; on YCB (100 per object, ``docs/sample/bench_ycb_dvqvae2_100_r24s6p40.json``) 44.4 against 38.1 %,
    #: Q 1.86 against 1.94; 20 refined grasps 1.75 against 1.57 s (``bench_sample.py``'s timing, three objects).
    #: 12 again since the retrieval (``retrieve``) of 16 neighbours joined the draws: on the same 71 objects
    #: (``docs/sample/bench_rank_draws_retrieve.json``), with 8 neighbours 12 draws held as 24 did (56.2 against
    #: 56.2 %, paired +0.0 +- 1.4 points, displacement -0.09 +- 0.05 cm) at two thirds of the time per grasp.
    rank_oversample: int = 12
    #: Finalists per wanted grasp: with more draws than this, every draw is first closed on every
    #: ``prescreen_stride``-th hand vertex in ``prescreen_steps`` steps and ranked, and only the best ``finalists``
    #: per wanted grasp are closed again on the full hand (from their learned pose) and ranked for the grasps kept.
    #: On those 50 objects x 12 grasps, the prescreen's 8 held 36.8 % against 36.7 % with all 8 closed on the full
    #: hand (displacement 1.45 against 1.42 cm), in about three quarters of the time (20 grasps on the sample mug and
    #: the banana, back to back).
    finalists: int = 2
    #: Hand vertices the prescreen closes with (every k-th; 1: no prescreen, every draw closed on the full hand). 6
    #: with 24 draws (3 with 12 before: ``rank_oversample``), and still 6 with 12 draws and the retrieval (measured so).
    prescreen_stride: int = 6
    #: Closing steps of the prescreen from the pre-shape to the bend limits (the full closing takes 180: 2.25 degrees a
    #: step instead of half a degree, so its fingers overshoot the squeeze by more). 40 with 24 draws
    #: (60 with 12 before; the shipped ranker's "coarse" head was trained on closings at every 3rd vertex in 60 steps
    #: and still ranks these: the held-out gain above is with it).
    prescreen_steps: int = 40
    #: Weight of the static balance in the ranking (``static_effort`` over the strict test's six directions; 0: the
    #: contacts' evenness alone, no linear programmes). Off by default: on 12 held-out training-library objects
    #: (``benchmarks/hold_predictors.py``) 0.2 raised the best quarter's hold rate from 40 to 42 % only, for 0.65 s per
    #: 80 refined hands; with ``rank_oversample=8`` it reached 53 % there, and 26 % on YCB (against 20 %, at twice
    #: the refinement's time). README, "Ranking by static balance".
    rank_effort_weight: float = 0.0
    #: The learned hold ranker that orders refined draws after the opposition check (a shipped name or a
    #: .safetensors path, ``graspkit.learn.ranker``; trained by ``graspkit train ranker`` on the strict verdicts of
    #: this sampler's draws on training-library objects). None: the contacts' evenness (``Closer.surround``) orders
    #: them, as before the ranker.
    ranker: str | None = "hold_ranker"
    #: With ``ranker``: the contacts' evenness (``Closer.surround``, 0 best, 1 one-sided) added with this weight to
    #: minus the ranker's probability of holding, so that among draws the ranker gives no chance the evenest come
    #: first (0: the ranker alone). On YCB (100 per object, README "The hold ranker") 1.0 held 36.7 % against the
    #: ranker alone's 36.5 % and evenness alone's 30.3 %, with a gtta displacement of 2.07 against 2.25 and 2.17 cm:
    #: on the objects where nearly nothing holds the ranker alone chose draws that fall faster.
    rank_evenness_weight: float = 1.0
    #: With a ranker that has gtta heads: its predicted gtta displacement (cm) added with this weight (0: not used).
    rank_gtta_weight: float = 0.0
    #: Weight of the hand's volume inside the object's convex hull in the ranking (``hull_volume_cm3``, per cm³; 0:
    #: not used). The paper's penetration volume [dvq] counts the hand inside the hull, so a hand that wraps a
    #: drill's handle or lies in a banana's curve adds to it without entering the object. Alone (``rank_hull_gate``
    #: off) it ranks grasps of handles and concave sides down, and those hold: on 71 held-out training-library
    #: objects x 12 grasps at 12 draws (``benchmarks/bench_rank.py --objects 50 --wide 21``,
    #: ``docs/sample/bench_rank_hull.json``; paired per object) 0.05 lowered the exact volume inside the hull from
    #: 2.30 to 1.53 cm³ but the hold rate from 43.8 to 41.8 % (-2.0 +- 0.8). The default, 0.05 gated: at 24 draws on
    #: the same objects and seeds (``docs/sample/bench_rank_hullgate24.json``) hold 46.6 against 46.9 % (-0.4 +- 0.6),
    #: displacement 1.58 against 1.51 cm (+0.07 +- 0.05), the volume inside the hull 1.82 against 2.65 cm³
    #: (-0.83 +- 0.25) and 0.7 x displacement + 0.3 x that volume (Q's weights) -0.20 +- 0.08 (0.1 gated: hold
    #: -2.7 +- 0.9). On YCB (100 per object, ``docs/sample/bench_ycb_dvqvae2_100_r24_hullgate05.json``) Q 1.75
    #: against 1.86, dvq volume 1.77 against 2.63 cm³, hold 43.9 against 44.4 %, displacement 1.74 against 1.53 cm.
    #: 0.1 gated since 16 retrieval neighbours and 12 draws became the default (``retrieve``): on the 71 held-out
    #: objects (``docs/sample/bench_rank_draws_retrieve.json``) the volume inside the hull -0.15 +- 0.04 cm³ against
    #: 0.05, hold -0.9 +- 0.6 points, Q-like -0.05 +- 0.02.
    rank_hull_weight: float = 0.1
    #: With ``rank_hull_weight``: the hull term scaled by the ranker's probability that the draw does not hold, so
    #: that draws likely to hold keep their place wherever they lie and the others are ordered by it. The gate needs
    #: the ranker: with ``ranker=None`` a gated term is not used (the evenness ranking stays as it was measured);
    #: off, the term counts in full with or without a ranker.
    rank_hull_gate: bool = True
    #: Validated grasps of this many nearest training objects (``graspkit.learn.retrieve``), moved onto the object,
    #: prescreened and ranked beside the learned draws (0: the learned draws alone). Needs ``refine``. On 71 held-out
    #: training-library objects x 12 grasps (``benchmarks/bench_rank.py --objects 50 --wide 21 --variants
    #: ret8=retrieve=8``, ``docs/sample/bench_rank_retrieve8.json``; paired per object against the default, same seeds)
    #: 8 held 56.2 against 46.6 % (+9.6 +- 2.2 points; the 21 wide objects 30.6 against 15.5 %), displacement 1.25
    #: against 1.58 cm (-0.33 +- 0.08), volume inside the hull +0.28 +- 0.10 cm³, about 0.15 s more for 20 grasps.
    #: 16 with 12 draws and the hull weight 0.1, the default since 24 December 2026 (``docs/sample/bench_rank_draws_retrieve.json``,
    #: paired against 8 neighbours and 24 draws): hold 60.1 against 56.2 % (+3.9 +- 1.4 points), displacement 1.06
    #: against 1.25 cm (-0.19 +- 0.07), volume inside the hull +0.08 +- 0.10 cm³, 0.10 against 0.15 s per grasp; on
    #: YCB (100 per object, ``docs/sample/bench_ycb_dvqvae2_100_r16d12h10.json``) Q 1.22, hold 67 %, displacement
    #: 0.98 cm, dvq volume 1.78 cm³ (8 neighbours, 24 draws, 0.05: 1.35, 64.2 %, 1.07 cm, 2.01 cm³; README, "Grasps
    #: retrieved from the library").
    retrieve: int = 16
    #: With ``retrieve``: this many nearest training objects by the principal extents are aligned, and the
    #: ``retrieve`` that fit the object best after the alignment (the mean closest-point distance both ways) give
    #: their grasps (``graspkit.learn.retrieve.retrieve``'s ``pool``); 0: the ``retrieve`` nearest by the extents.
    #: On 71 held-out training-library objects x 12 grasps at the default (``docs/sample/bench_rank_pool.json``,
    #: ``bench_rank_pool128.json``; paired per object against the extents alone, ``bench_rank_lever.json``, same
    #: seeds) 32 held 60.6 %, 64 held 62.6 % and 128 held 63.0 % against 59.7 % (+0.8 +- 1.4, +2.8 +- 1.8 and +3.3 +-
    #: 1.9 points; the 21 wide objects 30.6, 32.5 and 35.7 against 29.4 %), volume inside the hull -0.04, -0.09 and
    #: -0.01 cm³; on the sample mug the retrieval took about 0.05 s more with 64, 0.2 s more with 128. On YCB (100
    #: per object, ``docs/sample/bench_ycb_dvqvae2_100_pool64.json``, against ``bench_ycb_dvqvae2_100_lever.json``)
    #: 64 held 68.2 against 67.4 %, Q 1.26 against 1.24, dvq volume 1.83 against 1.77 cm³ (the mustard bottle 69
    #: against 85 %, the gelatin box and the scissors +7 points): no gain there, so off by default.
    retrieve_pool: int = 0
    #: With ``retrieve``: the grasp library, a shipped name or a .safetensors path (``scripts/build_grasp_library.py``).
    library: str = "grasp_library"
    #: With ``retrieve``: surface points (seeded, area-weighted) that describe the object and align its neighbours
    #: (0: the encoders' ``points``, 1,024, as the library's descriptors were made from). Not a default: on the 71
    #: held-out objects at the default (``docs/sample/bench_rank_retrieve_points2048.json``) 2,048 held 60.9 against
    #: 60.1 % (paired +0.8 +- 1.7 points), displacement -0.07 +- 0.05 cm, volume inside the hull -0.07 +- 0.07 cm³:
    #: within the noise, and not run on YCB.
    retrieve_points: int = 0
    #: "z" or "y": the asset's up axis (grasps from below are dropped); "none": any grasp.
    up: str = "none"
    #: With ``up``: the lowest share of the height a hand centroid must be above.
    low_fraction: float = 0.15
    #: With ``up``: draws per wanted grasp.
    oversample: int = 2
    #: Sampling temperature of the prior (DVQ-VAE) or scale of the latent (CVAE).
    temperature: float = 1.0
    #: SDF grid resolution of the refinement.
    sdf_resolution: int = 64
    #: The SDF grid is exact within this distance of the surface, metres, a lower bound beyond
    #: (``SDFGrid.from_mesh``'s ``band_m``; None: exact everywhere). Every query of the refinement and the ranking
    #: that decides anything lies within 2 cm (its fast-step threshold, contact, the contacts' normals), so at the
    #: fixed closing the grasps are those of an exact grid; the grid takes a quarter of the time.
    sdf_band_m: float | None = 0.02
    #: Surface points of the object (the models were trained on 1024).
    points: int = 1024
    #: Seed of the point sampling and of the draws.
    seed: int = 0
    #: "right" or "left": left-hand grasps are right-hand grasps of the mirrored object, mirrored
    #: (``graspkit.hand.mirror``).
    side: str = "right"

    def __post_init__(self):
        if self.side not in ("right", "left"):
            raise InputError(f"side must be right or left, not {self.side!r}")
        if self.up not in ("z", "y", "none"):
            raise InputError(f"up axis must be z, y or none, not {self.up!r}")
        if self.retrieve < 0 or self.retrieve_points < 0:
            raise InputError(f"retrieve and retrieve_points must be 0 or more, not {self.retrieve} and {self.retrieve_points}")
        if self.n < 1 or self.oversample < 1:
            raise InputError(f"n and oversample must be at least 1, not {self.n} and {self.oversample}")


@dataclass
class SampleResult:
    """grasps : GraspSet (K, 61) in the asset's frame; seconds : per stage; model : name, kind and card of the model."""

    grasps: object
    seconds: dict = field(default_factory=dict)
    model: dict = field(default_factory=dict)


_MODELS: dict = {}
_RANKERS: dict = {}


def get_ranker(spec: str):
    """(``HoldRanker``, card or None, weights path) of a shipped name or weights path, loaded once per process."""
    from graspkit.learn.weights import load_ranker, resolve

    path = resolve(spec).resolve()
    if path not in _RANKERS:
        net, _, card = load_ranker(str(path))
        _RANKERS[path] = (net, card, path)
    return _RANKERS[path]


def get_model(spec: str):
    """(model, config, card, weights path) of a shipped name or weights path, loaded once per process."""
    from graspkit.learn.weights import load_model, resolve

    path = resolve(spec).resolve()
    if path not in _MODELS:
        _MODELS[path] = (*load_model(str(path)), path)
    return _MODELS[path]


def object_sdf(mesh, cfg: SampleConfig, dtype=torch.float32):
    """The object's signed-distance grid (``SDFGrid``, metres) for the refinement and the ranking: ``sdf_resolution``
    nodes a side over the bounding box plus 5 cm, exact within ``sdf_band_m`` of the surface."""
    from graspkit.synth.geometry import SDFGrid

    return SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, 0.05, dtype=dtype, band_m=cfg.sdf_band_m)


def refine_grasps(mesh, params: np.ndarray, model, cfg: SampleConfig, sdf=None, stride: int = 1, close_steps: int | None = None) -> tuple[np.ndarray, dict]:
    """Approach and closing from the learned hands (see the module docstring); params (K, 61) -> (K, 61), facts.
    ``stride``, ``close_steps``: close on every k-th hand vertex only, in that many steps (the prescreen's coarse
    closing: contacts are found later and in larger steps, so its hands press deeper); None: ``CloseConfig``'s."""
    from graspkit.synth.close import CloseConfig, Closer

    if sdf is None:
        sdf = object_sdf(mesh, cfg, model.v_template.dtype)
    closer = Closer(model, CloseConfig(open_fraction=cfg.refine_open, open_fraction_power=cfg.refine_open, squeeze_mm=cfg.squeeze_mm,
                                       fast_factor=cfg.close_fast, fast_clearance_mm=1.5 * cfg.close_fast, graded=cfg.close_graded,
                                       lever_steps=cfg.close_lever and close_steps is None, stride=stride,
                                       **({} if close_steps is None else {"close_steps": close_steps})))
    thumb = np.full(len(params), np.radians(cfg.refine_thumb_open_deg))  # (K,) the pre-shape's thumb CMC bend, radians
    return closer.close(sdf, params, ["precision"] * len(params), thumb)


def rank_refined(mesh, params: np.ndarray, facts: dict, hand, cfg: SampleConfig, sdf=None, stride: int = 1, hull=None) -> np.ndarray:
    """(K,) order of refined hands, best first: those whose thumb and at least three links touch the object (the
    synthesizer's opposition check), then, with ``cfg.ranker`` (the default), by the learned hold ranker's score of
    the stage (``graspkit.learn.ranker``: "coarse" for the prescreen's ``stride`` > 1, else "full"); without one, by
    ``surround + rank_effort_weight * ln(effort)``: how evenly their
    contacts surround it (``Closer.surround``, 0 best) and the least force with which they could hold it against
    gravity from every one of the strict test's six directions (``static_effort``, in weights; ``EFFORT_CAP`` where
    they cannot; only with ``rank_effort_weight`` > 0). On 12 held-out training-library objects x 24 refined draws
    (``docs/sample/hold_predictors.json``), the best quarter of each object's draws held 40 % in the strict test by
    evenness alone (42 % with the balance at weight 0.2; all draws 20 %), with a gtta displacement of 1.67 cm
    (1.49; all 3.39). ``stride``: the evenness from every k-th hand vertex (the prescreen's)."""
    from graspkit.learn.ranker import opposed as opposition
    from graspkit.synth.close import CloseConfig, Closer

    if sdf is None:
        sdf = object_sdf(mesh, cfg, hand.v_template.dtype)
    touching = facts["touching"]
    opposed = opposition(touching)
    closer = Closer(hand, CloseConfig(stride=stride))
    if cfg.ranker:
        from graspkit.learn.ranker import hold_features, hold_probability, rank_score

        net, stage = get_ranker(cfg.ranker)[0], "coarse" if stride > 1 else "full"
        feats = hold_features(sdf, closer, params, mesh, touching)
        learned = net.score(stage, feats)
        score = rank_score(net, stage, feats, cfg.rank_evenness_weight, cfg.rank_gtta_weight, score=learned)
    else:
        score = closer.surround(sdf, params)
    if hull_ranks(cfg):
        vol = hull_volume_cm3(hull_planes(mesh.vertices) if hull is None else hull, closer, params)
        if cfg.rank_hull_gate:  # times the ranker's probability of not holding
            vol = vol * (1.0 - hold_probability(learned))
        score = score + cfg.rank_hull_weight * vol
    if cfg.rank_effort_weight > 0 and not cfg.ranker:
        score = score + cfg.rank_effort_weight * np.log(six_direction_effort(mesh, params, sdf, closer))
    return np.lexsort((score, ~opposed))


def hull_ranks(cfg: SampleConfig) -> bool:
    """Whether the hull term enters the ranking: a weight, and a ranker for the gate (``SampleConfig.rank_hull_gate``)."""
    return cfg.rank_hull_weight > 0 and (bool(cfg.ranker) or not cfg.rank_hull_gate)


def hull_planes(vertices: np.ndarray, merge_m: float = 0.0005) -> np.ndarray:
    """(H, 4) the face planes of the convex hull of (V, 3) vertices (metres): unit outward normal and offset, a point x
    inside when ``x @ n + offset < 0`` for every plane. Facets within ``merge_m`` of coplanar are merged (qhull's
    ``C-`` option): a scanned banana's hull of 6,554 triangles becomes 83 planes, whose signed distance inside differs
    from the full hull's by at most 1.1 mm (1.1-1.3 mm on four YCB objects, 20,000 points in their boxes)."""
    from scipy.spatial import ConvexHull

    return np.unique(np.round(ConvexHull(np.asarray(vertices, dtype=np.float64), qhull_options=f"Qt C-{merge_m:g}").equations, 9), axis=0)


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
        x = closer.model(hand_pose=p[:, 13:58], global_orient=p[:, 10:13], transl=p[:, 58:61], betas=p[:, :10], vertex_ids=closer.ids).vertices
        inside = ((x @ pl[:, :3].T + pl[:, 3]).amax(-1).neg() / soft_m).clamp(0, 1).double().numpy()  # (K, P)
    share = np.stack([inside[:, link == j].mean(1) for j in range(len(vol_cm3))], 1)  # (K, links)
    return share @ vol_cm3


def prescreen(mesh, params: np.ndarray, hand, cfg: SampleConfig, sdf, hull=None, keep: int | None = None) -> np.ndarray:
    """(F,) sorted indices of the finalists among learned draws (K, 61): every draw closed coarsely (every
    ``prescreen_stride``-th vertex, ``prescreen_steps`` steps) and ranked by ``rank_refined``; the best
    ``finalists`` of every ``rank_oversample`` draws (F = K * finalists / rank_oversample) go on to the full closing."""
    coarse, facts = refine_grasps(mesh, params, hand, cfg, sdf, stride=cfg.prescreen_stride, close_steps=cfg.prescreen_steps)
    order = rank_refined(mesh, coarse, facts, hand, cfg, sdf, stride=cfg.prescreen_stride, hull=hull)
    return np.sort(order[:len(params) * cfg.finalists // cfg.rank_oversample if keep is None else keep])


#: Friction-cone edges of the static balance (``static_effort``): a hexagonal pyramid, inscribed in the cone.
CONE_EDGES = 6
#: The effort given to hands that cannot balance the weight (a finite stand-in for inf, so scores stay sortable
#: and their logarithm finite), in weights.
EFFORT_CAP = 1e3


def contact_frames(sdf, closer, params: np.ndarray, contact_m: float = 0.001) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per hand (K, 61): its contacts as (C, 3) points (metres) and (C, 3) outward object normals: for every link with a
    point within ``contact_m`` of the surface or inside, its deepest point and the contact point farthest from it
    (a link pressing along a length resists a torque)."""
    out = []
    with torch.no_grad():
        p = torch.as_tensor(np.asarray(params), dtype=closer.model.v_template.dtype)
        x = closer.model(hand_pose=p[:, 13:58], global_orient=p[:, 10:13], transl=p[:, 58:61], betas=p[:, :10], vertex_ids=closer.ids).vertices
        sd = sdf(x)  # (K, P) metres
        link = closer.link.numpy()
        for k in range(len(p)):
            pts = []
            near = (sd[k] < contact_m).numpy()
            for j in np.unique(link[near]):
                idx = np.flatnonzero(near & (link == j))
                deep = idx[np.argmin(sd[k, idx].numpy())]
                far = idx[np.argmax(((x[k, idx] - x[k, deep]) ** 2).sum(-1).numpy())]
                pts.extend([deep] if far == deep else [deep, far])
            pts = np.asarray(pts, dtype=np.int64)
            xs = x[k, pts]
            out.append((xs.numpy().astype(np.float64), sdf.normals(xs).numpy().astype(np.float64)))
    return out


def static_effort(points: np.ndarray, normals: np.ndarray, centre: np.ndarray, gravity_dirs: np.ndarray, mu: float) -> float:
    """The least total normal force, in units of the object's weight, with which contacts at (C, 3) points (metres)
    pressing along minus the (C, 3) outward normals, each within a friction cone of coefficient ``mu``, balance the
    weight applied at ``centre`` (3,) along every one of the (D, 3) unit ``gravity_dirs`` (force and torque; the
    worst direction's total): one linear programme (scipy's HiGHS) with a set of contact forces per direction and
    their largest total as the objective. inf where some direction cannot be balanced (the contacts cannot hold the
    object that way up). A static, physics-free reading of the hold test: no simulation, no penetration dynamics.
    One programme for all directions, not one per direction: the solver's call overhead was most of the time
    (4 ms a call; 80 hands x 6 directions took 2.1 s)."""
    from scipy.optimize import linprog

    dirs = np.asarray(gravity_dirs, dtype=np.float64).reshape(-1, 3)
    if len(points) < 2:  # one contact balances no weight
        return float("inf")
    n = -np.asarray(normals, dtype=np.float64)  # (C, 3) push directions into the object
    a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    ang = 2 * np.pi * np.arange(CONE_EDGES) / CONE_EDGES
    edges = n[:, None] + mu * (np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None])  # (C, E, 3)
    lever = (np.asarray(points) - centre)[:, None, :]
    scale = max(float(np.linalg.norm(lever, axis=-1).max()), 1e-3)  # torques in units of the grasp's size
    w = np.concatenate([edges, np.cross(lever, edges) / scale], axis=-1).reshape(-1, 6).T  # (6, C*E): wrench per unit force
    d, m = len(dirs), w.shape[1]
    # variables: a force per cone edge for each direction (d * m), then the largest total t
    a_eq = np.hstack([np.kron(np.eye(d), w), np.zeros((6 * d, 1))])  # dense: a few hundred columns
    b_eq = -np.concatenate([np.concatenate([g, np.zeros(3)]) for g in dirs])
    a_ub = np.hstack([np.kron(np.eye(d), np.ones((1, m))), -np.ones((d, 1))])
    c = np.zeros(d * m + 1)
    c[-1] = 1.0
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(d), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return float(res.fun) if res.status == 0 else float("inf")


def six_direction_effort(mesh, params: np.ndarray, sdf, closer, frames: list | None = None, directions: int = 6) -> np.ndarray:
    """(K,) ``static_effort`` of hands (K, 61) over the strict test's six gravity directions at its friction (the
    first ``directions`` of them: 1 is -z alone), the weight at the mesh's vertex mean (where the test puts the
    object's mass); at most ``EFFORT_CAP``. ``frames``: the hands' ``contact_frames``, when already computed."""
    from graspkit.metrics.simulate import STRICT_DIRECTIONS, STRICT_FRICTION

    centre = np.asarray(mesh.vertices, dtype=np.float64).mean(0)
    dirs = np.array(list(STRICT_DIRECTIONS.values()), dtype=np.float64)[:directions]
    frames = contact_frames(sdf, closer, params) if frames is None else frames
    eff = [static_effort(x, nrm, centre, dirs, STRICT_FRICTION) for x, nrm in frames]
    return np.minimum(np.asarray(eff, dtype=np.float64).reshape(-1), EFFORT_CAP)


def grasp_scores(mesh, params: np.ndarray, cfg: SampleConfig, sdf=None) -> dict[str, np.ndarray]:
    """Physics-free scores of hands (K, 61) on a closed mesh (metres), each (K,), lower = more likely to hold:
    ``touching`` (minus the links touching), ``surround`` (``Closer.surround``), ``effort_six``
    (``six_direction_effort``), ``effort_down`` (the same along -z alone) and ``rank`` (the ranking's score, without
    its opposition key). For ``benchmarks/hold_predictors.py``, which measures how well each predicts the hold test."""
    from graspkit.hand import HandModel
    from graspkit.synth.close import Closer

    hand = HandModel(dtype=torch.float32)
    if sdf is None:
        sdf = object_sdf(mesh, cfg, hand.v_template.dtype)
    closer = Closer(hand)
    p = torch.as_tensor(np.asarray(params), dtype=torch.float32)
    with torch.no_grad():
        depth, _ = closer.link_depth(sdf, p[:, 13:58], p[:, 10:13], p[:, 58:61], p[:, :10])
    frames = contact_frames(sdf, closer, params)
    six = six_direction_effort(mesh, params, sdf, closer, frames)
    surround = closer.surround(sdf, params)
    return {"touching": -(depth.numpy() > -0.5).sum(1).astype(np.float64), "surround": surround, "effort_six": six,
            "effort_down": six_direction_effort(mesh, params, sdf, closer, frames, directions=1),
            "rank": surround + cfg.rank_effort_weight * np.log(six)}


def sample_grasps(mesh, cfg: SampleConfig | None = None, progress=None, sdf=None) -> SampleResult:
    """K grasps of a closed mesh (metres) from a learned sampler; see the module docstring. ``sdf``: the object's
    ``object_sdf`` when the caller has it (it does not depend on the seed)."""
    from graspkit.hand import HandModel, hand_model_info
    from graspkit.hand.params import GraspSet
    from graspkit.learn.data import DataConfig, object_cloud
    from graspkit.learn.grasp import ObjectBatch
    cfg = cfg or SampleConfig()
    if cfg.side == "left":
        from dataclasses import replace

        from graspkit.hand.mirror import left_grasp_set, mirror_mesh

        res = sample_grasps(mirror_mesh(mesh), replace(cfg, side="right"), progress)  # the mirrored mesh's own SDF
        res.grasps = left_grasp_set(res.grasps)
        return res
    t0 = time.perf_counter()
    net, tcfg, card, path = get_model(cfg.model)
    kind = tcfg["model"]["kind"]
    t_load = time.perf_counter() - t0
    v = np.asarray(mesh.vertices, dtype=np.float64)
    centre = (v.min(0) + v.max(0)) / 2
    import trimesh

    centred = trimesh.Trimesh(v - centre, np.asarray(mesh.faces), process=False)
    cloud = object_cloud(centred, DataConfig(points=cfg.points), cfg.seed)
    ob = ObjectBatch.from_clouds([cloud], need_hier=kind == "dvqvae2")
    draws = cfg.n * (cfg.oversample if cfg.up != "none" else 1) * (cfg.rank_oversample if cfg.refine else 1)
    g = torch.Generator().manual_seed(cfg.seed)
    t1 = time.perf_counter()
    with torch.no_grad():
        out = net.sample(ob, draws, generator=g, temperature=cfg.temperature)
    params = out.params.double().numpy()
    hand = HandModel(dtype=torch.float32)
    library = None
    if cfg.refine and cfg.retrieve > 0:  # the library's grasps of the nearest training objects, beside the draws
        from graspkit.learn.retrieve import load_library, retrieve

        library = load_library(cfg.library)
        query = cloud.points  # (P, 3) metres, centred
        if cfg.retrieve_points > 0:
            query = trimesh.sample.sample_surface(centred, cfg.retrieve_points, seed=cfg.seed)[0]
        params = np.concatenate([params, retrieve(query, cfg.retrieve, library, hand, cfg.retrieve_pool)])
    retrieved = np.arange(len(params)) >= draws  # (K,) from the library, not the model
    params[:, 58:61] += centre
    t_sample = time.perf_counter() - t1
    facts = None
    t2 = time.perf_counter()
    if cfg.refine and sdf is None:
        sdf = object_sdf(mesh, cfg, hand.v_template.dtype)
    hull = hull_planes(v) if cfg.refine and hull_ranks(cfg) else None
    if cfg.refine and cfg.prescreen_stride > 1 and cfg.rank_oversample > cfg.finalists:
        finalists = prescreen(mesh, params, hand, cfg, sdf, hull, keep=draws * cfg.finalists // cfg.rank_oversample)
        params, retrieved = params[finalists], retrieved[finalists]
    if cfg.refine:
        params, facts = refine_grasps(mesh, params, hand, cfg, sdf)
    t_refine = time.perf_counter() - t2
    keep = np.arange(len(params))
    if facts is not None and len(params) > cfg.n * (cfg.oversample if cfg.up != "none" else 1):
        keep = rank_refined(mesh, params, facts, hand, cfg, sdf, hull=hull)
    low = np.zeros(len(params), dtype=bool)
    if cfg.up != "none":
        p = torch.as_tensor(params, dtype=torch.float32)
        with torch.no_grad():
            hv = hand.pose_grasps(p).vertices.numpy()
        low = from_below(hv, v, cfg.up, cfg.low_fraction)
        height = hv.mean(1)[:, UP_AXES[cfg.up]]
        ok, bad = keep[~low[keep]], keep[low[keep]]  # the ranking's order kept within each group
        keep = np.concatenate([ok, bad[np.argsort(-height[bad], kind="stable")]])
    keep = keep[:cfg.n]
    metrics = {"from_below": low[keep].astype(np.float64)}
    if library is not None:
        metrics["retrieved"] = retrieved[keep].astype(np.float64)
    if facts is not None:
        metrics["touching_links"] = facts["touching"][keep].sum(1).astype(np.float64)
        metrics["approach_m"] = np.asarray(facts["approach_m"], dtype=np.float64)[keep]
    grasps = GraspSet(params[keep], hand_model_info(hand), [""] * len(keep), metrics)
    info = {"name": cfg.model, "kind": kind, "weights": str(path), "card": card and {k: card.get(k) for k in ("model", "command", "seed", "epochs", "data")}}
    if cfg.refine and cfg.ranker and facts is not None:
        _, rcard, rpath = get_ranker(cfg.ranker)
        info["ranker"] = {"name": cfg.ranker, "weights": str(rpath),
                          "card": rcard and {k: rcard.get(k) for k in ("model", "command", "seed", "epochs", "data")}}
    if library is not None:
        info["library"] = {"name": cfg.library, "weights": str(library.path), "neighbours": cfg.retrieve,
                           "card": library.card and {k: library.card.get(k) for k in ("model", "command", "data")}}
    return SampleResult(grasps, {"load": t_load, "sample": t_sample, "refine": t_refine, "total": time.perf_counter() - t0}, info)


def sample_validated(mesh, cfg: SampleConfig, max_rounds: int = 10, cache_dir: str | None = None, progress=None,
                     rank_oversample: int = 8, round_depth: int = 2, test_workers: int = 1) -> tuple[SampleResult, dict]:
    """``sample_grasps`` in rounds (seeds seed, seed + 1, ...) keeping only grasps that hold in the ``strict``
    six-direction test (``graspkit.metrics.simulate.strict_test``), until ``cfg.n`` hold or ``max_rounds`` are
    spent; a round's grasps are tested in the ranking's order and the testing stops once n have held. Each round
    ranks ``rank_oversample`` refined draws per grasp (at least ``cfg.rank_oversample``): physics is the cost here,
    and the best eighth holds more often than the best quarter (26 against 20 % on YCB, README). A round returns
    ``round_depth`` times n of its ranked grasps (the best ``round_depth`` of every ``rank_oversample`` draws), so
    the next-best of a round, already refined, are tested before a new round is drawn and refined: on the sample
    mug (20 grasps, seeds 0 and 1) 35-39 s with depth 1, 29-31 s with 2, 28-31 s with 4. The object's SDF is built
    once for all rounds. ``test_workers``: processes running the strict tests (``StrictTester``: the same grasps
    kept as with one, in the same order). Returns the result (at most n grasps, ``holds[strict]`` in its metrics) and
    counts {"rounds", "drawn", "held"}."""
    from dataclasses import replace

    from graspkit.cache import cache_dir as default_cache
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.metrics.simulate import ObjectDecomposition, StrictTester

    t0 = time.perf_counter()
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir or str(default_cache("vhacd")))
    hand = HandModel(side=cfg.side, dtype=torch.float64)
    faces = hand.faces.numpy()
    sdf = object_sdf(mesh, cfg, torch.float32) if cfg.refine and cfg.side == "right" else None  # once, not per round
    per_round = max(1, min(round_depth, rank_oversample))
    kept_p, kept_m, drawn, r, first = [], [], 0, 0, None
    with StrictTester(faces, dec, test_workers) as tester:
        while r < max_rounds and sum(len(p) for p in kept_p) < cfg.n:
            # the library's grasps in the first round only: they do not change with the seed, so later rounds would
            # rank the same ones again and keep duplicates
            res = sample_grasps(mesh, replace(cfg, n=cfg.n * per_round, seed=cfg.seed + r, retrieve=cfg.retrieve if r == 0 else 0,
                                              rank_oversample=max(cfg.rank_oversample, rank_oversample) // per_round), sdf=sdf)
            first = first or res
            g = res.grasps
            p = torch.as_tensor(g.params)
            with torch.no_grad():
                hv = hand.pose_grasps(p).vertices.numpy()
            need = cfg.n - sum(len(q) for q in kept_p)
            ok, tested = tester.first_holding(hv, need)  # best ranked first
            drawn += tested
            kept_p.append(g.params[ok])
            m = dict(g.metrics)
            if r > 0 and "retrieved" in first.grasps.metrics:  # a later round's grasps are all the model's
                m.setdefault("retrieved", np.zeros(len(g)))
            kept_m.append({k: np.asarray(v)[ok] for k, v in m.items()})
            r += 1
            if progress:
                progress(min(sum(len(q) for q in kept_p), cfg.n), cfg.n)
    params = np.concatenate(kept_p)[:cfg.n]
    metrics = {k: np.concatenate([m[k] for m in kept_m])[:cfg.n] for k in kept_m[0]}
    metrics["holds[strict]"] = np.ones(len(params))
    out = GraspSet(params, first.grasps.hand_model, [""] * len(params), metrics)
    seconds = {"total": time.perf_counter() - t0}
    return SampleResult(out, seconds, first.model), {"rounds": r, "drawn": drawn, "held": int(sum(len(q) for q in kept_p))}
