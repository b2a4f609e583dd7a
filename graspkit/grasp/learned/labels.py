"""labels
======

Training the learned hold ranker (``graspkit.grasp.learned.rank``): the sampler's draws on training-split objects
closed and put through the strict six-direction test (``labelled_draws``, ``label_objects``), a ``HoldRanker`` fitted
on their verdicts (``fit_ranker``) and evaluated on held-back objects (``evaluate_ranker``).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from graspkit.grasp.learned.rank import STAGES, HoldRanker, RankerConfig, evenness, gtta_label, hold_features, rank_score

logger = logging.getLogger(__name__)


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

    from graspkit.grasp.closing import CloseConfig, Closer
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.refine import object_sdf, refine_grasps
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.hand import HandModel
    from graspkit.metrics.simulate import ObjectDecomposition, hand_link_groups, strict_test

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
    from graspkit.grasp.synth.objects import build_object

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
    from graspkit.grasp.learned.config import SampleConfig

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


def evaluate_ranker(ranker: HoldRanker, data: dict[str, np.ndarray], keep: tuple[int, ...] = (1, 2, 4), evenness_weight: float = 1.0) -> dict:
    """How a ranker, the sampler's ranking with it (``rank_score`` with this weight) and the evenness alone (the
    ranking without a ranker) order labelled draws of held-out objects: per stage the AUC of telling held from
    dropped draws and the hold rate of each object's best k draws (``top_hold``), both with the opposition check
    first as the sampler ranks; with gtta labels, also the best k draws' gtta displacement (cm, ``top_mean``) and
    the gtta heads' correlation with the label."""
    out = {"draws": int(len(data["hold"])), "objects": int(len(np.unique(data["object"]))), "hold_pct_all": float(100 * np.mean(data["hold"])),
           "weights": {"evenness": evenness_weight}}
    label = gtta_label(data["gtta"]) if "gtta" in data else None
    if label is not None:
        out["gtta_cm_all"] = float(np.nanmean(label))
    for stage in STAGES:
        opp = 1e3 * (data[stage][:, -1] > 0.5)
        scores = {"ranker": ranker.score(stage, data[stage]), "evenness": data[f"surround_{stage}"],
                  "sampler": rank_score(ranker, stage, data[stage], evenness_weight)}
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


def ranker_card(net: HoldRanker, cfg: RankerConfig, history: list[dict], config: dict, data_folder, sampler: str, train: list[dict],
                val: list[dict], step: int, draws: int, tdata: dict, vdata: dict, measured: dict, measured_wide: dict | None, command: str,
                seconds: float, gtta_dirs: int = 0) -> dict:
    """The model card of a trained hold ranker: the labelled data (the dataset's hash, the sampler, the objects and
    draws), the labels, the command that reproduces it, the seed, epochs, time, the machine, the final losses and the
    validation (``evaluate_ranker``) on held-out objects."""
    from graspkit import __version__
    from graspkit.grasp.learned.data import shards_hash
    from graspkit.nn.training import machine

    return {
        "model": "hold_ranker", "graspkit_version": __version__, "parameters": int(sum(p.numel() for p in net.parameters())),
        "data": {"folder": str(data_folder), "sha256": shards_hash(data_folder), "sampler": sampler, "training_objects": len(train),
                 "validation_objects": len(val), "draws_per_object": draws, "training_draws": int(len(tdata["hold"])),
                 "training_hold_pct": float(100 * tdata["hold"].mean()),
                 "split": f"by object: sha256('split:' + recipe_id) < 10 % is validation; the training objects every {step} of the "
                          "training split's, in shard order",
                 "wide_training_objects": sum("minor_m" in r for r in train), "wide_validation_objects": sum("minor_m" in r for r in val),
                 "labels": "the strict six-direction hold test of each draw's full closing (graspkit.metrics.simulate.strict_test)"
                           + (f"; its gtta displacement with gravity from {gtta_dirs} random directions (graspkit.metrics.simulate.gtta_displacement),"
                              " mean over them, clipped at 10 cm" if cfg.gtta else ""),
                 "recipe": "graspkit synth-dataset (graspkit.grasp.synth.objects.training_recipes); YCB objects never used"},
        "command": command, "seed": cfg.seed, "epochs": cfg.epochs, "training_seconds": round(seconds, 1),
        "labelling": {"strict_test_cpu_seconds": round(float(tdata["seconds"].sum() + vdata["seconds"].sum()), 1),
                      "note": "training_seconds counts this invocation only; labelled objects found in the run folder are not relabelled"},
        "machine": machine("cpu", 1), "final_loss": {s: [h["loss"] for h in history if h["stage"] == s][-1] for s in net.heads},
        "validation": measured, "validation_wide": measured_wide, "config": config,
    }
