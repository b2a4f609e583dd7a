"""dataset
=======

The synthesis dataset: resumable and sharded. Objects come from the training library by recipe
(``graspkit.grasp.synth.objects``); shard ``s`` covers exactly the objects ``[s * shard_size, (s + 1) * shard_size)`` and is
written atomically once all of them are done, so a killed run resumes at the first missing shard with no duplicates
and no gaps. Each shard (``shard_00000.npz``) holds per grasp: the object's index and recipe id, the 61-D parameters,
the grasp type and the validation metrics; per object: its recipe (JSON), candidates and rejection counts.
``dataset_card.json`` (recipe, seeds, counts, yield, metric distributions) is rewritten after every shard.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspkit.errors import GraspkitError
from graspkit.geometry.meshio import save_npz_atomic, write_bytes_atomic
from graspkit.metrics.simulate import STRICT_HAND_MODEL

SCHEMA = "graspkit.grasp_dataset"
SCHEMA_VERSION = 1


@dataclass
class DatasetConfig:
    """What the dataset holds."""

    #: Training objects (recipes ``training_recipes(n_objects, seed)``).
    n_objects: int = 600
    #: Candidates optimised per object.
    candidates_per_object: int = 40
    #: Objects per shard.
    shard_size: int = 10
    #: Seed of the recipes and of every object's synthesis (object i uses seed + i).
    seed: int = 0
    #: Synthesis settings (graspkit.grasp.synth.api.SynthConfig fields).
    synth: dict = field(default_factory=dict)


def _version() -> str:
    from graspkit import __version__

    return __version__


def shard_path(out_dir: Path, s: int) -> Path:
    return out_dir / f"shard_{s:05d}.npz"


def n_shards(cfg: DatasetConfig) -> int:
    return -(-cfg.n_objects // cfg.shard_size)


def build_shard(s: int, cfg: DatasetConfig, out_dir: Path, cache_dir: str | None = None, progress=None) -> Path:
    """Synthesize every object of shard ``s`` and write it atomically; returns its path."""
    from graspkit.grasp.synth.api import synthesize
    from graspkit.grasp.synth.config import SynthConfig
    from graspkit.grasp.synth.objects import build_object, recipe_id, training_recipes

    recipes = training_recipes(cfg.n_objects, cfg.seed)
    lo, hi = s * cfg.shard_size, min((s + 1) * cfg.shard_size, cfg.n_objects)
    params, types, obj_index, obj_rid, metrics = [], [], [], [], {}
    per_object = []
    for i in range(lo, hi):
        t0 = time.perf_counter()
        entry = {"index": i, "recipe": recipes[i], "recipe_id": recipe_id(recipes[i])}
        try:
            mesh = build_object(recipes[i])
            res = synthesize(mesh, cfg.candidates_per_object, seed=cfg.seed + i, config=SynthConfig(**cfg.synth), cache_dir=cache_dir)
        except GraspkitError as exc:  # one bad object is recorded in the shard and counted in the card, the shard goes on
            per_object.append({**entry, "candidates": 0, "accepted": 0, "reject_reasons": {}, "error": str(exc),
                               "seconds": time.perf_counter() - t0})
            if progress:
                progress(i - lo + 1, hi - lo)
            continue
        per_object.append({**entry, "candidates": res.n_candidates, "accepted": res.n_accepted, "reject_reasons": res.reject_reasons,
                           "seconds": time.perf_counter() - t0})
        if res.grasps is not None:
            g = res.grasps
            params.append(g.params)
            types += g.grasp_type
            obj_index += [i] * len(g)
            obj_rid += [recipe_id(recipes[i])] * len(g)
            for k, v in g.metrics.items():
                metrics.setdefault(k, []).append(np.asarray(v, dtype=np.float64))
        if progress:
            progress(i - lo + 1, hi - lo)
    arrays = {
        "schema": np.array(SCHEMA), "schema_version": np.array(SCHEMA_VERSION), "shard": np.array(s),
        "params": np.concatenate(params) if params else np.zeros((0, 61)), "grasp_type": np.array(types, dtype=str),
        "object_index": np.array(obj_index, dtype=np.int64), "recipe_id": np.array(obj_rid, dtype=str),
        "objects": np.array(json.dumps(per_object)), "config": np.array(json.dumps(asdict(cfg))),
        "synth_config": np.array(json.dumps(asdict(SynthConfig(**cfg.synth)))), "graspkit_version": np.array(_version()),
        "strict_hand": np.array(STRICT_HAND_MODEL),
    }
    arrays.update({f"metric_{k}": np.concatenate(v) for k, v in metrics.items()})
    return save_npz_atomic(shard_path(out_dir, s), arrays)


def shard_strict_hand(arrays: dict) -> str:
    """The strict hand that validated a shard's grasps (shards written before it was recorded used "pieces")."""
    return str(arrays["strict_hand"]) if "strict_hand" in arrays else "pieces"


def revalidate_shard(path: Path, cache_dir: str | None = None) -> dict:
    """Run the current ``strict`` test again on every grasp of a shard validated with another strict hand, drop the
    grasps that no longer hold, and rewrite the shard atomically (its objects' ``accepted`` and ``does_not_hold``
    counts updated, ``revalidated`` added). Returns {"kept": k, "dropped": d, "seconds": s}; a shard already
    validated with the current hand is left alone (0 dropped)."""
    import torch

    from graspkit.grasp.synth.objects import build_object
    from graspkit.hand import HandModel
    from graspkit.metrics.simulate import ObjectDecomposition, strict_test

    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    if shard_strict_hand(arrays) == STRICT_HAND_MODEL:
        return {"kept": len(arrays["params"]), "dropped": 0, "seconds": 0.0}
    t0 = time.perf_counter()
    objects = json.loads(str(arrays["objects"]))
    keep = np.ones(len(arrays["params"]), dtype=bool)
    model = HandModel(dtype=torch.float64)
    for entry in objects:
        rows = np.flatnonzero(arrays["object_index"] == entry["index"])
        dropped = 0
        if len(rows):
            mesh = build_object(entry["recipe"])
            dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache_dir)
            p = torch.as_tensor(arrays["params"][rows], dtype=torch.float64)
            with torch.no_grad():
                out = model.pose_grasps(p)
            faces = out.faces.numpy()
            for k, r in enumerate(rows):  # a failed simulation is recorded in the result, not raised: holds is False
                keep[r] = strict_test(out.vertices[k].numpy(), faces, dec, stop_early=True).holds
                dropped += int(not keep[r])
        entry["accepted"] -= dropped
        entry["reject_reasons"]["does_not_hold"] = entry["reject_reasons"].get("does_not_hold", 0) + dropped
        entry["revalidated"] = {"strict_hand": STRICT_HAND_MODEL, "from": shard_strict_hand(arrays), "dropped": dropped}
    per_grasp = [k for k in arrays if k in ("params", "grasp_type", "object_index", "recipe_id") or k.startswith("metric_")]
    for k in per_grasp:
        arrays[k] = arrays[k][keep]
    arrays["objects"] = np.array(json.dumps(objects))
    arrays["strict_hand"] = np.array(STRICT_HAND_MODEL)
    save_npz_atomic(path, arrays)
    return {"kept": int(keep.sum()), "dropped": int((~keep).sum()), "seconds": time.perf_counter() - t0}


def read_shards(out_dir: Path) -> list[dict]:
    shards = []
    for p in sorted(out_dir.glob("shard_*.npz")):
        with np.load(p, allow_pickle=False) as z:
            shards.append({k: z[k] for k in z.files})
    return shards


def write_card(out_dir: Path, cfg: DatasetConfig) -> dict:
    """Summarise every shard into dataset_card.json: counts, yield, rejection reasons, metric distributions. An
    ``evaluation`` entry of an existing card (the synthesizer measured against the issue's targets on the YCB
    objects, written by ``benchmarks/bench_synth.py --card``) is kept."""
    shards = read_shards(out_dir)
    objects = [o for sh in shards for o in json.loads(str(sh["objects"]))]
    grasps = int(sum(len(sh["params"]) for sh in shards))
    cand = sum(o["candidates"] for o in objects)
    reasons: dict = {}
    for o in objects:
        for k, v in o["reject_reasons"].items():
            reasons[k] = reasons.get(k, 0) + v
    dist = {}
    keys = sorted({k for sh in shards for k in sh if k.startswith("metric_")})
    for k in keys:
        a = np.concatenate([sh[k] for sh in shards if k in sh])
        a = a[np.isfinite(a)]
        if len(a):
            dist[k[7:]] = {"mean": float(a.mean()), "p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)), "n": int(len(a))}
    types: dict = {}
    per_object: dict = {}  # object index -> the grasp types it has
    for sh in shards:
        for i, t in zip(sh["object_index"], sh["grasp_type"]):
            types[str(t)] = types.get(str(t), 0) + 1
            per_object.setdefault(int(i), set()).add(str(t))
    secs = sum(o["seconds"] for o in objects)
    fresh = [o for o in objects if "revalidated" not in o]
    fresh_secs = sum(o["seconds"] for o in fresh)
    card = {
        "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "config": asdict(cfg),
        "synth_config": [json.loads(c) for c in sorted({str(sh["synth_config"]) for sh in shards if "synth_config" in sh})],
        "graspkit_versions": sorted({str(sh["graspkit_version"]) for sh in shards if "graspkit_version" in sh}),
        "strict_hands": {h: sum(shard_strict_hand(sh) == h for sh in shards) for h in sorted({shard_strict_hand(sh) for sh in shards})},
        "revalidated_dropped": sum(o.get("revalidated", {}).get("dropped", 0) for o in objects),
        "recipe": "graspkit.grasp.synth.objects.training_recipes(n_objects, seed)",
        "shards_done": len(shards), "shards_total": n_shards(cfg), "objects_done": len(objects), "objects_with_grasps": sum(o["accepted"] > 0 for o in objects),
        "objects_failed": sum("error" in o for o in objects),
        "objects_with_several_types": sum(len(v) >= 2 for v in per_object.values()),
        "candidates": cand, "validated_grasps": grasps, "yield_pct": 100.0 * grasps / cand if cand else None,
        "reject_reasons": reasons, "grasp_types": types, "metric_distributions": dist,
        "seconds_total": secs, "validated_per_hour": 3600.0 * grasps / secs if secs else None,
        "candidates_per_hour": 3600.0 * cand / secs if secs else None,
        # the same over the objects synthesized with the current strict test (not revalidated): the present rate
        "validated_per_hour_current": 3600.0 * sum(o["accepted"] for o in fresh) / fresh_secs if fresh_secs else None,
    }
    path = out_dir / "dataset_card.json"
    if path.is_file():  # the synthesizer's measured targets (``benchmarks/bench_synth.py --card``) are not the shards'
        old = json.loads(path.read_text())
        if "evaluation" in old:
            card["evaluation"] = old["evaluation"]
    write_bytes_atomic(path, (json.dumps(card, indent=2) + "\n").encode())
    return card
