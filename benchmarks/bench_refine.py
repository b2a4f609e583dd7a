"""The learned sampler's refinement settings on held-out *training-library* objects (the validation split of
``data/grasps``, never the YCB evaluation objects): what the defaults of ``graspkit.grasp.learned.sampler.SampleConfig`` were
chosen on. Prints JSON and a table.

    python benchmarks/bench_refine.py [--model dvqvae2] [--objects 8] [--per-object 10] [--open 0.3,0.5,0.3r3] [--workers 2]

A setting is the refinement's pre-shape opening (``refine_open``), optionally with ``rK``: K refined draws per grasp,
the best kept by ``rank_refined``, ``fN``: the closing's fast-step factor (``close_fast``; f1: every step small), and
``tT``: the prior's sampling temperature (``temperature``; "rawt0.5" for unrefined samples at 0.5).

Per setting: the same objects, seeds and draws; the refined grasps measured by ``graspkit.metrics.evaluate`` (exact
penetration, contact [gtta], displacement [gtta], the strict hold test). ``raw`` is the unrefined sample.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(job: tuple) -> dict:
    import torch

    torch.set_num_threads(1)
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.grasp.synth.objects import build_object
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    model, recipe, setting, n, seed = job
    mesh = build_object(recipe)
    setting_base, _, temp = setting.partition("t")  # "0.15r4t0.7": the prior sampled at temperature 0.7
    base, _, fast = setting_base.partition("f")  # "0.15r4f1": the closing without fast steps
    opening, _, rank = ("0.5", "", "") if base == "raw" else base.partition("r")  # "0.3r3": open 0.3, 3 draws per grasp ranked
    cfg = SampleConfig(n=n, model=model, refine=base != "raw", refine_open=0.5 if base == "raw" else float(opening),
                       rank_oversample=int(rank) if rank else 1, close_fast=int(fast) if fast else SampleConfig.close_fast, seed=seed,
                       temperature=float(temp) if temp else SampleConfig.temperature)
    t0 = time.perf_counter()
    res = sample_grasps(mesh, cfg)
    secs = time.perf_counter() - t0
    ec = EvalConfig(volume_protocols=("exact",))
    obj = prepare_object(mesh, ec)
    from graspkit.hand import HandModel

    hand = HandModel(dtype=torch.float64)
    p = torch.as_tensor(res.grasps.params)
    with torch.no_grad():
        out = hand.pose_grasps(p)
    hv, hf = out.vertices.numpy(), out.faces.numpy()
    recs = [evaluate_hand(hv[i], hf, obj, ec) for i in range(len(hv))]
    return {"setting": setting, "n": len(recs), "seconds": secs,
            "vol_exact": float(np.mean([r["penetration_volume_cm3[exact]"] for r in recs])),
            "depth_mm": float(np.mean([r["penetration_depth_cm[exact]"] for r in recs]) * 10),
            "contact_gtta": float(np.mean([r["contact[gtta]"] for r in recs]) * 100),
            "disp_gtta": float(np.nanmean([r["sim_displacement_cm[gtta]"] for r in recs])),
            "hold_strict": float(np.mean([r["holds[strict]"] for r in recs]) * 100), "entropy": _entropy(res.grasps.params)}


def _entropy(params: np.ndarray) -> float:
    """The object's 61-D k-means entropy (``graspkit.metrics.diversity``; NaN below its 20 grasps)."""
    from graspkit.metrics.diversity import kmeans_diversity

    d = kmeans_diversity(params, "params61", seed=0)
    return d.entropy if d else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="dvqvae2")
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "grasps")
    ap.add_argument("--objects", type=int, default=8)
    ap.add_argument("--per-object", type=int, default=10)
    ap.add_argument("--open", default="0.3,0.5,0.8")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    import concurrent.futures
    import multiprocessing

    from graspkit.grasp.learned.data import validation_recipes

    recipes = validation_recipes(args.data, args.objects)
    settings = ["raw"] + args.open.split(",")
    jobs = [(args.model, r, s, args.per_object, k) for s in settings for k, r in enumerate(recipes)]
    with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = list(pool.map(run, jobs))
    summary = {}
    for s in settings:
        rs = [r for r in rows if r["setting"] == s]
        n = sum(r["n"] for r in rs)
        summary[s] = {k: sum(r[k] * r["n"] for r in rs) / n for k in ("vol_exact", "depth_mm", "contact_gtta", "disp_gtta", "hold_strict")}
        summary[s]["seconds_per_object"] = float(np.mean([r["seconds"] for r in rs]))
        summary[s]["entropy_object"] = float(np.mean([r["entropy"] for r in rs]))
        summary[s]["n"] = n
    print(json.dumps({"benchmark": "refine", "model": args.model, "objects": len(recipes), "per_object": args.per_object, "summary": summary}, indent=2))
    print("\n| refinement (open) | n | vol cm³ [exact] | depth mm | contact % [gtta] | disp cm [gtta] | hold % [strict] | entropy / object | s / object |",
          file=sys.stderr)
    print("|---|---|---|---|---|---|---|---|---|", file=sys.stderr)
    for s, v in summary.items():
        print(f"| {s} | {v['n']} | {v['vol_exact']:.2f} | {v['depth_mm']:.1f} | {v['contact_gtta']:.0f} | {v['disp_gtta']:.2f} | "
              f"{v['hold_strict']:.0f} | {v['entropy_object']:.2f} | {v['seconds_per_object']:.2f} |", file=sys.stderr)


if __name__ == "__main__":
    main()
