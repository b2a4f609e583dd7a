"""api
===

``synthesize``, the entry point of grasp synthesis, and its rounds (``synthesize_rounds``): candidates from
``SynthConfig.method`` ("close", the default: opposed placement, approach and closing, ``graspkit.grasp.closing``; or
"optimize": the energy optimiser of ``graspkit.grasp.synth.optimize``), then validation of every candidate (penetration,
contact, opposition, the strict physics test) and a per-type cap. Both generators are imported from here only, so they
do not import each other.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.grasp.synth.config import SynthConfig, SynthResult
from graspkit.grasp.types import TYPE_CONTACTS, types_for_object  # noqa: F401 - TYPE_CONTACTS re-exported for callers
from graspkit.hand.asset import FINGER_JOINTS


def cap_types(types: list[str], keep: np.ndarray, score: np.ndarray, max_share: float) -> np.ndarray:
    """(N,) bool: ``keep`` with each grasp type limited to ``max_share`` of the kept grasps (at least one each), the
    grasps with the lowest ``score`` (N,) kept first; no cap when only one type is kept (nothing else to balance)."""
    keep = np.asarray(keep, dtype=bool).copy()
    kept_types = {types[i] for i in np.flatnonzero(keep)}
    if len(kept_types) < 2 or max_share >= 1:
        return keep
    limit = max(1, int(np.ceil(max_share * keep.sum())))
    for t in kept_types:
        idx = [i for i in np.flatnonzero(keep) if types[i] == t]
        if len(idx) > limit:
            order = sorted(idx, key=lambda i: (np.nan_to_num(score[i], nan=np.inf), i))
            keep[order[limit:]] = False
    return keep


def synthesize(mesh, n: int, seed: int = 0, config: SynthConfig | None = None, model=None, cache_dir: str | None = None,
               progress=None) -> SynthResult:
    """Synthesize ``n`` candidate grasps on ``mesh`` (metres, closed), validate them, return the accepted ones.

    ``progress(stage, done, total)`` is called as work advances (for the CLI's progress bar).
    """
    if config is not None and config.side == "left":
        from dataclasses import replace

        from graspkit.hand.mirror import left_grasp_set, mirror_mesh

        res = synthesize(mirror_mesh(mesh), n, seed, replace(config, side="right"), model, cache_dir, progress)
        res.grasps, res.all_grasps = left_grasp_set(res.grasps), left_grasp_set(res.all_grasps)
        return res
    from graspkit.grasp.synth.init import InitConfig, initial_placements
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.metrics.penetration import contact_flags, penetration
    from graspkit.metrics.simulate import ObjectDecomposition, SimulationError, gtta_displacement, strict_test

    cfg = config or SynthConfig()
    from graspkit.grasp.synth import METHODS

    if cfg.method not in METHODS:
        raise InputError(f"unknown synthesis method {cfg.method!r}; use {' or '.join(METHODS)}")
    model = model or HandModel(dtype=torch.float32)
    rng = np.random.default_rng(seed)
    types = cfg.grasp_types or types_for_object(mesh.extents)
    t0 = time.perf_counter()
    touching, decomposition = None, None
    if cfg.method == "close":
        from graspkit.geometry.sdf import SDFGrid
        from graspkit.grasp.closing import Closer
        from graspkit.grasp.synth.placement import placements

        closer = Closer(model, cfg.close)
        sdf = SDFGrid.from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg.sdf_resolution, cfg.sdf_margin, dtype=model.v_template.dtype)
        decomposition = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir) if cfg.place.roll_choice == "kick" else None
        init = placements(mesh, sdf, closer, n, rng, tuple(types), cfg.place, decomposition)
        params, facts = closer.close(sdf, init.params, init.grasp_type, init.metrics["thumb_open_rad"])
        touching = facts["touching"]
        terms = {"total": np.full(len(params), np.nan)}
    else:
        from graspkit.grasp.synth.optimize import _Problem, optimise

        problem = _Problem(model, mesh, cfg, rng)
        init = initial_placements(mesh, model, n, rng, InitConfig(standoff_m=cfg.init_standoff_m, grasp_types=tuple(types)))
        params, terms = optimise(problem, init, rng)
    n_asked, n = n, len(params)
    t_opt = time.perf_counter() - t0
    if n == 0:  # no chord of the object fits a hand: nothing to validate
        return SynthResult(None, 0, 0, {"no_placement": n_asked}, t_opt, 0.0, None)
    if progress:
        progress("optimised", n, n)
    t1 = time.perf_counter()
    p = torch.as_tensor(params, dtype=torch.float64)
    model64 = HandModel(asset=model.asset, dtype=torch.float64)
    with torch.no_grad():
        out = model64.pose_grasps(p)
    faces = out.faces.numpy()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if decomposition is None:
        decomposition = ObjectDecomposition(v, f, cache_dir)
    cache: dict = {}
    metrics = {k: np.full(n, np.nan) for k in ("penetration_volume_cm3[exact]", "penetration_depth_cm[exact]", "sim_displacement_cm[gtta]",
                                                "holds[strict]", "contact[gtta]", "accepted", "energy")}
    reasons = {"no_placement": n_asked - n, "penetration": 0, "no_contact": 0, "no_opposition": 0, "does_not_hold": 0, "simulation_failed": 0}
    if cfg.up != "none":
        from graspkit.grasp.types import from_below

        low = from_below(out.vertices.numpy(), v, cfg.up, cfg.low_fraction)
        reasons["from_below"] = 0
    for i in range(n):
        hv = out.vertices[i].numpy()
        pen = penetration(hv, faces, v, f, "exact", True, cache)
        metrics["penetration_volume_cm3[exact]"][i] = pen.volume_cm3
        metrics["penetration_depth_cm[exact]"][i] = pen.depth_cm
        metrics["energy"][i] = float(terms["total"][i])
        contact = contact_flags(hv, v, f, None, cache)["gtta"]
        metrics["contact[gtta]"][i] = contact
        ok = True
        if cfg.up != "none" and low[i]:
            reasons["from_below"] += 1
            ok = False
        elif pen.depth_cm > cfg.max_depth_cm or pen.volume_cm3 > cfg.max_volume_cm3:
            reasons["penetration"] += 1
            ok = False
        elif not contact:
            reasons["no_contact"] += 1
            ok = False
        elif touching is not None and not (touching[i, list(FINGER_JOINTS["thumb"])].any() and touching[i].sum() >= cfg.min_touching_links):
            reasons["no_opposition"] += 1  # the thumb does not touch, or too few links do: no physics for it
            ok = False
        if ok:
            try:
                metrics["sim_displacement_cm[gtta]"][i] = gtta_displacement(hv, faces, decomposition) * 100
            except SimulationError:
                reasons["simulation_failed"] += 1
                ok = False
        if ok and cfg.require_hold:
            s = strict_test(hv, faces, decomposition, stop_early=True)
            metrics["holds[strict]"][i] = s.holds
            if s.failed:
                reasons["simulation_failed"] += 1
                ok = False
            elif not s.holds:
                reasons["does_not_hold"] += 1
                ok = False
        metrics["accepted"][i] = ok
        if progress:
            progress("validated", i + 1, n)
    t_val = time.perf_counter() - t1
    from graspkit.hand import hand_model_info

    keep = metrics["accepted"] == 1
    capped = cap_types(list(init.grasp_type), keep, metrics["sim_displacement_cm[gtta]"], cfg.max_type_share)
    reasons["type_cap"] = int(keep.sum() - capped.sum())
    metrics["accepted"][keep & ~capped] = 0
    keep = capped
    everything = GraspSet(params, hand_model_info(model), list(init.grasp_type), metrics)
    accepted = GraspSet(params[keep], hand_model_info(model), [t for t, k in zip(init.grasp_type, keep) if k],
                        {k: a[keep] for k, a in metrics.items()}) if keep.any() else None
    return SynthResult(accepted, n, int(keep.sum()), reasons, t_opt, t_val, everything)


def synthesize_rounds(mesh, want: int, batch: int, max_rounds: int, seed: int = 0, config: SynthConfig | None = None, model=None,
                      cache_dir: str | None = None, progress=None, patience: int | None = 10) -> SynthResult:
    """``synthesize`` in rounds of ``batch`` candidates (seeds ``seed``, ``seed + 1``, ...) until ``want`` grasps are
    validated or ``max_rounds`` rounds are made: for objects whose yield is low (a 10 cm can: a few % of its
    candidates hold), a number of validated grasps instead of a number of candidates. Returns the first ``want``
    validated grasps (fewer when the rounds run out; the surplus of the last round is counted as
    ``reject_reasons["surplus"]``) and every candidate made in ``all_grasps``; counts and seconds summed over rounds.
    Each round's per-type cap (``SynthConfig.max_type_share``) applies within that round. ``patience``: give up once
    the first this many rounds have validated nothing (an object no hand holds, e.g. one far wider than the hand, would
    otherwise use up every round); None: never.

    ``progress(stage, done, total)``: as ``synthesize``, plus ("rounds", validated so far, want) after each round.
    """
    if want < 1 or batch < 1 or max_rounds < 1:
        raise InputError(f"want, batch and max_rounds must be at least 1, not {want}, {batch} and {max_rounds}")
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet

    model = model or HandModel(dtype=torch.float32)
    accepted, everything, reasons = [], [], {}
    n_cand = n_acc = 0
    t_opt = t_val = 0.0
    r = 0
    while r < max_rounds and n_acc < want and not (patience is not None and r >= patience and n_acc == 0):
        res = synthesize(mesh, batch, seed=seed + r, config=config, model=model, cache_dir=cache_dir, progress=progress)
        r += 1
        n_cand += res.n_candidates
        n_acc += res.n_accepted
        t_opt += res.seconds_optimise
        t_val += res.seconds_validate
        for k, v in res.reject_reasons.items():
            reasons[k] = reasons.get(k, 0) + v
        accepted.append(res.grasps)
        everything.append(res.all_grasps)
        if progress:
            progress("rounds", min(n_acc, want), want)
    grasps = GraspSet.concat(accepted)
    if grasps is not None and len(grasps) > want:
        reasons["surplus"] = len(grasps) - want
        grasps = grasps.subset(slice(want))
    every = GraspSet.concat(everything)
    if every is not None and "accepted" in every.metrics:  # the surplus is not among the returned grasps: not accepted
        ok = np.flatnonzero(every.metrics["accepted"] == 1)
        every.metrics["accepted"][ok[want:]] = 0
    return SynthResult(grasps, n_cand, 0 if grasps is None else len(grasps), reasons, t_opt, t_val, every, rounds=r)
