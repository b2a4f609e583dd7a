"""sampler
=======

``sample_grasps``: K grasps of an object from a learned sampler in one batched forward pass, then (by default) a
cheap, physics-free refinement and, for assets that stand upright, a filter that keeps grasps a person would lift the
object with.

* The object is centred on its bounding box (the frame the models were trained in), sampled into ``points`` surface
  points with normals (seeded) and its voxel hierarchy; the grasps are moved back to the asset's own frame.
* Refinement (``refine``): the synthesizer's approach and closing (``graspkit.grasp.closing.Closer``) started from the
  learned hand: its bend opened to ``refine_open`` of itself (twist, spread and the thumb's opposition kept; the thumb
  swung open, ``refine_thumb_open_deg``, for the span of a wide object), backed off along the palm normal until
  nothing is inside the object, moved in until it touches, then every joint closed until its link presses
  ``squeeze_mm`` into the object. The object's signed distance grid is the only geometry it
  queries: no physics.
* Ranking (``rank_oversample``): that many learned draws per wanted grasp, the kept ones those whose thumb and at
  least three links touch the object, then those the learned hold ranker (``ranker``, ``graspkit.grasp.learned.rank``: a
  small MLP on physics-free features of the closed hand, trained on the strict test's verdicts of this sampler's
  draws on training-library objects) scores most likely to hold; with ``ranker=None``, those whose contacts surround
  it most evenly (the synthesizer's checks before its physics test). No physics at sampling time, except for a
  region (below). With more draws
  than ``finalists`` per grasp, a prescreen first closes every draw coarsely (every ``prescreen_stride``-th vertex,
  ``prescreen_steps`` steps) and ranks them (the ranker's "coarse" head); only the best ``finalists`` per grasp are
  closed on the full hand and ranked again (its "full" head). Whether a draw can hold is a property of
  where the model put it: ranking more fresh draws per grasp (24 by default) holds more often, and ranking 4 holds
  more often than ranking 4 rigid perturbations of one draw (``benchmarks/bench_rank.py``, README "Ranking").
* Upright assets (``up`` "z" or "y"): grasps whose hand centroid lies in the lowest ``low_fraction`` of the object's
  height (or below it) cup the base from below; a person lifts a carton by its side or top. ``oversample`` times as many
  grasps are drawn and the first K that pass are kept (the rest, if too few pass, are the highest ones).
* A region (``sample_grasps(region=...)``, ``graspkit.grasp.region``): the draws nearest it are refined, hands are
  placed on opposed chords in it, those in it come first; by default they are then tested in the strict hold test
  in rounds (``region_hold_rounds``, ``sample_validated(fill=True)``) and those that hold come first.
* A handle (``handles="auto"``, ``find_object_handle``): with no region, type or approach asked, a handle found on
  the object (``graspkit.grasp.handles``) is the region; the whole object when none is found or reached.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import torch

from graspkit.errors import InputError, ResultError
from graspkit.grasp.learned.config import SampleConfig, SampleResult
from graspkit.grasp.learned.models import get_model
from graspkit.grasp.learned.rank import get_ranker, hull_planes, hull_ranks, rank_refined
from graspkit.grasp.learned.refine import object_sdf, refine_grasps
from graspkit.grasp.patterns import CONTACT_M
from graspkit.grasp.region import MIN_SHARE
from graspkit.grasp.types import UP_AXES, from_below
from graspkit.hand.params import TRANSL

__all__ = ["SampleConfig", "SampleResult", "prescreen", "sample_grasps", "sample_validated"]


def prescreen(mesh, params: np.ndarray, hand, cfg: SampleConfig, sdf, hull=None, keep: int | None = None) -> np.ndarray:
    """(F,) sorted indices of the finalists among learned draws (K, 61): every draw closed coarsely (every
    ``prescreen_stride``-th vertex, ``prescreen_steps`` steps) and ranked by ``rank_refined``; the best
    ``finalists`` of every ``rank_oversample`` draws (F = K * finalists / rank_oversample) go on to the full closing."""
    coarse, facts = refine_grasps(mesh, params, hand, cfg, sdf, stride=cfg.prescreen_stride, close_steps=cfg.prescreen_steps)
    order = rank_refined(mesh, coarse, facts, hand, cfg, sdf, stride=cfg.prescreen_stride, hull=hull)
    return np.sort(order[:len(params) * cfg.finalists // cfg.rank_oversample if keep is None else keep])


def _palm_normals(params: np.ndarray) -> np.ndarray:
    """(K, 3) the way each hand's palm faces (the closing's approach direction) from params (K, 61)."""
    from graspkit.hand.lbs import axis_angle_to_matrix
    from graspkit.hand.params import GLOBAL_ORIENT

    with torch.no_grad():
        return -axis_angle_to_matrix(torch.as_tensor(params[:, GLOBAL_ORIENT], dtype=torch.float64))[:, :, 2].numpy()


def _region_scores(params: np.ndarray, hand, sdf, region, near_m: float = 0.01, stride: int = 4) -> np.ndarray:
    """(K,) how much of each unrefined hand (params (K, 61)) near the surface (within ``near_m``) is over the region:
    the share of those points on it, plus one when the thumb's are (the draws to refine first)."""
    from graspkit.hand.asset import FINGER_JOINTS

    ids = torch.arange(0, hand.num_vertices, stride)
    link = np.asarray(hand.asset.weights)[ids.numpy()].argmax(1)
    thumb = np.isin(link, FINGER_JOINTS["thumb"])
    out = np.zeros(len(params))
    for a in range(0, len(params), 512):
        with torch.no_grad():
            hv = hand.pose_grasps(torch.as_tensor(params[a:a + 512], dtype=torch.float32), vertex_ids=ids).vertices
            near = (sdf(hv.reshape(-1, 3)).reshape(hv.shape[:2]).abs() < near_m).numpy()  # (k, P)
        on = region.contains(hv.double().numpy()) & near
        out[a:a + 512] = on.sum(1) / np.maximum(near.sum(1), 1) + on[:, thumb].any(1)
    return out


def _region_fits(params: np.ndarray, hand, sdf, region, chunk: int = 256):
    """``graspkit.grasp.region.region_fit`` of closed hands (params (K, 61)), contacts from the SDF grid."""
    from graspkit.grasp.region import RegionFit, region_fit

    parts = []
    for a in range(0, len(params), chunk):
        with torch.no_grad():
            hv = hand.pose_grasps(torch.as_tensor(params[a:a + chunk], dtype=torch.float32)).vertices
            touch = (sdf(hv.reshape(-1, 3)).reshape(hv.shape[:2]) < CONTACT_M).numpy()  # (k, V) within CONTACT_M, or inside
        parts.append(region_fit(hv.double().numpy(), touch, np.asarray(hand.asset.weights), region))
    return RegionFit.concat(parts)


def _region_placements(mesh, sdf, hand, region, n: int, seed: int, precision: bool = False, fast: bool = False) -> tuple[np.ndarray, dict]:
    """Up to ``n`` hands placed on opposed chords with both ends in the region and closed there, by the
    synthesizer's placement and closing (``graspkit.grasp.synth.placement``; the types the region's size takes, or
    with ``precision`` the fingertip ones, whose contacts stay on a small part): (M, 61) params and the closing's
    facts, ranked beside the refined draws. A small region (a mug's handle) is where few learned draws go. ``fast``:
    each chord's least penetrating roll, closed once in graded steps (``SampleConfig.region_placement``)."""
    from graspkit.grasp.closing import CloseConfig, Closer
    from graspkit.grasp.synth.placement import PlaceConfig, antipodal_placements
    from graspkit.grasp.types import types_for_object

    closer = Closer(hand, CloseConfig(graded=True, lever_steps=True, fast_factor=16, fast_clearance_mm=24.0) if fast else None)
    types = ("pinch", "lateral_pinch", "precision", "tripod") if precision else types_for_object(np.ptp(region.points, axis=0))
    place = PlaceConfig(roll_choice="penetration" if fast else "wrap")
    g, _ = antipodal_placements(mesh, sdf, closer, n, np.random.default_rng(seed), types, place, where=region.contains)
    return closer.close(sdf, g.params, g.grasp_type, g.metrics["thumb_open_rad"])


def _mirrored(cfg: SampleConfig, region):
    """The config and region of a left-hand request, for the right hand on the mirrored object."""
    from graspkit.grasp.region import APPROACH_WORDS, approach_direction
    from graspkit.hand.mirror import OBJECT_MIRROR

    approach = cfg.approach
    if approach and approach.strip().lower() not in APPROACH_WORDS:
        approach = ",".join(f"{c:.9g}" for c in approach_direction(approach, cfg.up)[0] @ OBJECT_MIRROR)
    if region is not None:
        region = replace(region, points=region.points @ OBJECT_MIRROR)
    return replace(cfg, side="right", approach=approach), region


def find_object_handle(mesh, cfg: SampleConfig, region=None):
    """With ``cfg.handles == "auto"``, refined grasps, no region, no ``grasp_type`` and no ``approach``: the handle
    ``graspkit.grasp.handles.find_handle`` finds on the object (a ``Handle``; None when it does not look or finds
    none). The caller grasps ``handle.region`` as a region."""
    if cfg.handles != "auto" or not cfg.refine or region is not None or cfg.grasp_type or cfg.approach:
        return None
    from graspkit.grasp.handles import find_handle

    h = find_handle(mesh, seed=cfg.seed)
    return h if h.found else None


def _on_handle(handle, run):
    """``run(region)`` with the handle's region, or with none when no grasp reaches it (``ResultError``); what was
    found and whether it was used go into the result's ``model["handle"]``. Returns what ``run`` returned."""
    try:
        out, used = run(handle.region), True
    except ResultError:
        out, used = run(None), False
    res = out[0] if isinstance(out, tuple) else out
    res.model["handle"] = {"found": handle.reason, "length_cm": round(handle.length_m * 100, 1),
                           "width_cm": round(handle.width_m * 100, 1), "used": used}
    return out


def sample_grasps(mesh, cfg: SampleConfig | None = None, progress=None, sdf=None, region=None) -> SampleResult:
    """K grasps of a closed mesh (metres) from a learned sampler; see the module docstring. ``sdf``: the object's
    ``object_sdf`` when the caller has it (it does not depend on the seed). ``region``: a
    ``graspkit.grasp.region.Region`` of the object (asset frame): the draws nearest it are refined, and the grasps in
    it (``region_fit``) come first, the others after them by their share of contacts on it; ``ResultError`` when
    none reaches it."""
    from graspkit.grasp.learned.data import DataConfig, object_cloud
    from graspkit.grasp.learned.models import ObjectBatch
    from graspkit.hand import HandModel, hand_model_info
    from graspkit.hand.params import GraspSet
    cfg = cfg or SampleConfig()
    handle = find_object_handle(mesh, cfg, region)
    if handle is not None:  # grasp the handle found as a region; the whole object when no grasp reaches it
        return _on_handle(handle, lambda where: sample_grasps(mesh, replace(cfg, handles="off"), progress, sdf, where))
    if cfg.grasp_type:
        from graspkit.grasp.taxonomy import check_type, type_misfit

        check_type(cfg.grasp_type)
        why = type_misfit(cfg.grasp_type, mesh.bounding_box_oriented.primitive.extents)
        if why:
            raise ResultError(f"--type {cfg.grasp_type} cannot fit this object: {why}; try another --type")
    if region is not None and cfg.region_hold_rounds > 0:
        # the region's grasps that hold first; left hands are tested as themselves on the object (the convex
        # decomposition of a mirrored object is not the mirror of the object's). The fast placements: with the test
        # judging and the graded closing, the least penetrating roll against all eight closed gave the drill's grip 14
        # against 13 of 20 holding in 59 against 73 s, a hammer's handle 20 of 20 in 25 against 36 s
        how = "fast" if cfg.region_placement == "auto" else cfg.region_placement
        res, counts = sample_validated(mesh, replace(cfg, region_placement=how), cfg.region_hold_rounds, region=region, fill=True, sdf=sdf,
                                       round_depth=2)
        res.model["hold_test"] = counts
        return res
    if cfg.side == "left":
        from graspkit.hand.mirror import left_grasp_set, mirror_mesh

        right_cfg, right_region = _mirrored(cfg, region)
        res = sample_grasps(mirror_mesh(mesh), right_cfg, progress, region=right_region)  # the mirrored mesh's own SDF
        res.grasps = left_grasp_set(res.grasps)
        return res
    t0 = time.perf_counter()
    net, tcfg, card, path = get_model(cfg.model)
    kind = tcfg["model"]["kind"]
    if cfg.refine and cfg.ranker:  # read (and checked) before any work; cached for the ranking
        get_ranker(cfg.ranker)
    t_load = time.perf_counter() - t0
    v = np.asarray(mesh.vertices, dtype=np.float64)
    centre = (v.min(0) + v.max(0)) / 2
    import trimesh

    centred = trimesh.Trimesh(v - centre, np.asarray(mesh.faces), process=False)
    cloud = object_cloud(centred, DataConfig(points=cfg.points), cfg.seed)
    ob = ObjectBatch.from_clouds([cloud], need_hier=kind == "dvqvae2")
    if (region is not None or cfg.approach) and not cfg.refine:
        raise InputError("a region or an approach (--near, --region, --part, --approach) is met by refined grasps only: drop --no-refine")
    base = cfg.n * (cfg.oversample if cfg.up != "none" else 1) * (cfg.rank_oversample if cfg.refine else 1) * (cfg.type_oversample if cfg.grasp_type else 1)
    draws = base * (cfg.region_oversample if region is not None else 1) * (cfg.approach_oversample if cfg.approach else 1)
    g = torch.Generator().manual_seed(cfg.seed)
    t1 = time.perf_counter()
    with torch.no_grad():
        out = net.sample(ob, draws, generator=g, temperature=cfg.temperature)
    params = out.params.double().numpy()
    hand = HandModel(dtype=torch.float32)
    library = None
    if cfg.refine and cfg.retrieve > 0:  # the library's grasps of the nearest training objects, beside the draws
        from graspkit.grasp.learned.retrieve import load_library, retrieve

        library = load_library(cfg.library)
        params = np.concatenate([params, retrieve(cloud.points, cfg.retrieve, library, hand)])  # cloud: (P, 3) metres, centred
    retrieved = np.arange(len(params)) >= draws  # (K,) from the library, not the model
    params[:, TRANSL] += centre
    t_sample = time.perf_counter() - t1
    facts = None
    t2 = time.perf_counter()
    if cfg.refine and sdf is None:
        sdf = object_sdf(mesh, cfg, hand.v_template.dtype)
    if cfg.approach:  # the palm's direction is the draw's own: the closing moves the hand along it
        from graspkit.grasp.region import approach_ok

        ok = approach_ok(_palm_normals(params), cfg.approach, cfg.up, cfg.approach_deg)
        if not ok.any():
            raise ResultError(f"none of {len(params)} draws approaches along {cfg.approach} (within {cfg.approach_deg:g} degrees); the "
                              "object may not be reachable that way: try another --approach, or more --draws")
        params, retrieved = params[ok], retrieved[ok]
    if region is not None:  # the draws nearest the region, before any is refined, and hands placed on it
        score = _region_scores(params, hand, sdf, region)
        if not (score > 0).any():
            raise ResultError(f"{region.label}: none of {len(params)} draws comes near the region; it may be out of a hand's reach "
                              "(inside a cavity, under the object): try a larger or another region")
        order = np.argsort(-score, kind="stable")
        params, retrieved = params[order[:base]], retrieved[order[:base]]
    elif cfg.approach:
        sel = np.sort(np.concatenate([np.flatnonzero(~retrieved)[:base], np.flatnonzero(retrieved)]))
        params, retrieved = params[sel], retrieved[sel]
    drawn = int((~retrieved).sum())  # the model's draws that go on
    hull = hull_planes(v) if cfg.refine and hull_ranks(cfg) else None
    if cfg.refine and cfg.prescreen_stride > 1 and cfg.rank_oversample > cfg.finalists:
        finalists = prescreen(mesh, params, hand, cfg, sdf, hull, keep=max(1, min(drawn, base) * cfg.finalists // cfg.rank_oversample))
        params, retrieved = params[finalists], retrieved[finalists]
    if cfg.refine:
        params, facts = refine_grasps(mesh, params, hand, cfg, sdf)
    placed = np.zeros(len(params), dtype=bool)
    fits = None
    if region is not None:  # hands placed on the region, in rounds until region_candidates * n of all candidates hold it
        fits = _region_fits(params, hand, sdf, region)
        for r in range(cfg.region_rounds):
            if fits.ok.sum() >= cfg.region_candidates * cfg.n:
                break
            pp, pf = _region_placements(mesh, sdf, hand, region, max(cfg.n * cfg.region_placed, 24), cfg.seed + 7919 * r,
                                         precision=r % 2 == 1,  # the region's size's types and the fingertip ones in turn
                                         fast=cfg.region_placement == "fast")
            params, retrieved, placed = np.concatenate([params, pp]), np.r_[retrieved, np.zeros(len(pp), bool)], np.r_[placed, np.ones(len(pp), bool)]
            facts = {k: np.concatenate([np.asarray(facts[k]), np.asarray(pf[k])]) for k in facts}
            fits = type(fits).concat([fits, _region_fits(pp, hand, sdf, region)])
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
    flagged = np.zeros(len(params), dtype=bool)
    kp = None  # (K, 21, 3) metres: the keypoints of every ranked candidate, for the patterns and the labels
    if facts is not None and len(keep):
        kp = np.zeros((len(params), 21, 3))
        with torch.no_grad():
            kp[keep] = hand.pose_grasps(torch.as_tensor(params[keep], dtype=torch.float32)).keypoints.double().numpy()
    if cfg.demote_cavity and kp is not None:  # fingers in a cavity, palms into an opening: after the others
        from graspkit.grasp.patterns import cavity_patterns

        found = cavity_patterns(kp[keep], sdf, hull if hull is not None else hull_planes(v))
        flagged[keep] = found["fingers_in_cavity"] | found["palm_into_opening"]
        first = ~flagged[keep] & ~low[keep]  # the up filter's own order kept: unflagged, flagged, then from below
        keep = np.concatenate([keep[first], keep[flagged[keep] & ~low[keep]], keep[low[keep]]])
    labels = np.full(len(params), "", dtype=object)
    if kp is not None:  # what each candidate is (graspkit.grasp.taxonomy), from the links the closing found touching
        from graspkit.grasp.taxonomy import TOUCH_MM, coarse_class, label_grasps, type_counts

        labels[keep] = label_grasps(np.asarray(facts["depth_mm"])[keep] > TOUCH_MM, kp[keep])
        if cfg.grasp_type:
            match = np.array([t == cfg.grasp_type or coarse_class(t) == cfg.grasp_type for t in labels[keep]], dtype=bool)
            if not match.any():
                found = ", ".join(f"{t or 'none'} {c}" for t, c in type_counts(list(labels[keep])).items() if c)
                raise ResultError(f"none of the {len(keep)} refined grasps is a {cfg.grasp_type} grasp (they are: {found}); the object may "
                                  "not take one (a tripod on a wide box): try another --type, or more --draws")
            keep = keep[match]
    elif cfg.grasp_type:
        raise InputError("a grasp type (--type) is known of refined grasps only: drop --no-refine")
    fit = None
    if fits is not None and len(keep):  # the grasps in the region first, in the ranking's order; then by their share on it
        ok, share = fits.ok[keep], fits.share[keep]
        if not ok.any():
            raise ResultError(f"{region.label}: none of the {len(keep)} refined grasps holds the region with the thumb and a finger and "
                              f"{MIN_SHARE:.0%} of its contacts (the best had {share.max():.0%} of them there); the region may be too small "
                              "or out of reach: try a larger one, or more --draws")
        rest = np.flatnonzero(~ok)
        order = np.concatenate([np.flatnonzero(ok), rest[np.argsort(-share[rest], kind="stable")]])
        keep, fit = keep[order], {"share": share[order], "ok": ok[order]}
    keep = keep[:cfg.n]
    metrics = {"from_below": low[keep].astype(np.float64)}
    if cfg.demote_cavity and facts is not None:
        metrics["cavity_or_opening"] = flagged[keep].astype(np.float64)
    if fit is not None:
        metrics["placed"] = placed[keep].astype(np.float64)
        metrics["region_share"] = fit["share"][:cfg.n].astype(np.float64)
        metrics["in_region"] = fit["ok"][:cfg.n].astype(np.float64)
    if library is not None:
        metrics["retrieved"] = retrieved[keep].astype(np.float64)
    if facts is not None:
        metrics["touching_links"] = facts["touching"][keep].sum(1).astype(np.float64)
        metrics["approach_m"] = np.asarray(facts["approach_m"], dtype=np.float64)[keep]
    grasps = GraspSet(params[keep], hand_model_info(hand), [str(t) for t in labels[keep]], metrics)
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
                     rank_oversample: int = 8, round_depth: int = 2, test_workers: int = 1, region=None, fill: bool = False,
                     sdf=None) -> tuple[SampleResult, dict]:
    """``sample_grasps`` in rounds (seeds seed, seed + 1, ...) keeping only grasps that hold in the ``strict``
    six-direction test (``graspkit.metrics.simulate.strict_test``), until ``cfg.n`` hold or ``max_rounds`` are
    spent; a round's grasps are tested in the ranking's order and the testing stops once n have held. Each round
    ranks ``rank_oversample`` refined draws per grasp (at least ``cfg.rank_oversample``): physics is the cost here,
    and the best eighth holds more often than the best quarter (26 against 20 % on YCB, README). A round returns
    ``round_depth`` times n of its ranked grasps (the best ``round_depth`` of every ``rank_oversample`` draws), so
    the next-best of a round, already refined, are tested before a new round is drawn and refined: on the sample
    mug (20 grasps, seeds 0 and 1) 35-39 s with depth 1, 29-31 s with 2, 28-31 s with 4. The object's SDF is built
    once for all rounds. ``test_workers``: processes running the strict tests (``StrictTester``: the same grasps
    kept as with one, in the same order). ``region``: as ``sample_grasps``'s; only grasps in it are tested.
    ``fill``: when fewer than n hold, those that dropped make up n, round by round in the ranking's order
    (``holds[strict]`` 0; a round that is not the last had all its grasps tested). ``sdf``: the object's ``object_sdf`` when the caller has it.
    Returns the result (at most n grasps, ``holds[strict]`` in its metrics) and
    counts {"rounds", "drawn", "held"}."""
    from graspkit.cache import cache_dir as default_cache
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.metrics.simulate import ObjectDecomposition, StrictTester

    t0 = time.perf_counter()
    handle = find_object_handle(mesh, cfg, region)
    if handle is not None:  # only grasps on the handle found are tested (the whole object when none reaches it)
        return _on_handle(handle, lambda where: sample_validated(mesh, replace(cfg, handles="off"), max_rounds, cache_dir, progress,
                                                                  rank_oversample, round_depth, test_workers, where, fill, sdf))
    cfg = replace(cfg, region_hold_rounds=0, handles="off")  # these rounds test the region's grasps themselves
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir or str(default_cache("vhacd")))
    hand = HandModel(side=cfg.side, dtype=torch.float64)
    faces = hand.faces.numpy()
    if sdf is None and cfg.refine and cfg.side == "right":
        sdf = object_sdf(mesh, cfg, torch.float32)  # once, not per round
    per_round = max(1, min(round_depth, rank_oversample))
    kept_p, kept_m, kept_t, drawn, r, first = [], [], [], 0, 0, None
    dropped = []  # with fill: each round's tested grasps that did not hold
    with StrictTester(faces, dec, test_workers) as tester:
        while r < max_rounds and sum(len(p) for p in kept_p) < cfg.n:
            # the library's grasps in the first round only: they do not change with the seed, so later rounds would
            # rank the same ones again and keep duplicates
            res = sample_grasps(mesh, replace(cfg, n=cfg.n * per_round, seed=cfg.seed + r, retrieve=cfg.retrieve if r == 0 else 0,
                                              rank_oversample=max(cfg.rank_oversample, rank_oversample) // per_round), sdf=sdf, region=region)
            first = first or res
            g = res.grasps
            if region is not None:  # the grasps in the region only
                g = g.subset(np.asarray(g.metrics["in_region"]) > 0)
            p = torch.as_tensor(g.params)
            with torch.no_grad():
                hv = hand.pose_grasps(p).vertices.numpy()
            need = cfg.n - sum(len(q) for q in kept_p)
            ok, tested = tester.first_holding(hv, need)  # best ranked first
            drawn += tested
            kept_p.append(g.params[ok])
            kept_t += [g.grasp_type[i] for i in np.flatnonzero(ok)]
            m = dict(g.metrics)
            if r > 0 and "retrieved" in first.grasps.metrics:  # a later round's grasps are all the model's
                m.setdefault("retrieved", np.zeros(len(g)))
            kept_m.append({k: np.asarray(v)[ok] for k, v in m.items()})
            if fill:
                dropped.append(GraspSet(g.params, g.hand_model, g.grasp_type, m | {"holds[strict]": np.zeros(len(g))}).subset(np.flatnonzero(~ok[:tested])))
            r += 1
            if progress:
                progress(min(sum(len(q) for q in kept_p), cfg.n), cfg.n)
    params = np.concatenate(kept_p)[:cfg.n]
    metrics = {k: np.concatenate([m[k] for m in kept_m])[:cfg.n] for k in kept_m[0]}
    metrics["holds[strict]"] = np.ones(len(params))
    out = GraspSet(params, first.grasps.hand_model, kept_t[:cfg.n], metrics)
    if fill and len(out) < cfg.n:
        out = GraspSet.concat([out, *dropped]).subset(slice(0, cfg.n))
    seconds = {"total": time.perf_counter() - t0}
    return SampleResult(out, seconds, first.model), {"rounds": r, "drawn": drawn, "held": int(sum(len(q) for q in kept_p))}
