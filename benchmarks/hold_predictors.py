"""Which physics-free facts of a refined learned grasp predict that it holds? Measured on held-out *training-library*
objects (the validation split of ``data/grasps``, never YCB). Prints JSON and a table.

    python benchmarks/hold_predictors.py [--model dvqvae2] [--objects 10] [--per-object 24] [--squeeze 1,2,3] [--workers 2]

Per squeeze depth (``SampleConfig.squeeze_mm``): the same objects, seeds and draws, refined without ranking; each
refined hand measured by ``graspkit.evaluate`` (gtta displacement, the strict hold test) and described by the
physics-free scores of ``graspkit.learn.sampler.grasp_scores``. Per score: the area under the ROC curve for telling
held grasps from dropped ones (1: a perfect ranking, 0.5: chance), and the hold rate and displacement of the best quarter of each object's draws by it (what the
sampler's ranking keeps with ``rank_oversample=4``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(job: tuple) -> list[dict]:
    import torch

    torch.set_num_threads(1)
    from graspkit.evaluate import EvalConfig, evaluate_hand, prepare_object
    from graspkit.hand import HandModel
    from graspkit.learn.sampler import SampleConfig, grasp_scores, sample_grasps
    from graspkit.synth.objects import build_object

    model, recipe, squeeze, n, seed = job
    mesh = build_object(recipe)
    cfg = SampleConfig(n=n, model=model, rank_oversample=1, squeeze_mm=squeeze, seed=seed)
    t0 = time.perf_counter()
    res = sample_grasps(mesh, cfg)
    secs = time.perf_counter() - t0
    scores = grasp_scores(mesh, res.grasps.params, cfg)
    ec = EvalConfig(volume_protocols=("exact",))
    obj = prepare_object(mesh, ec)
    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        out = hand.pose_grasps(torch.as_tensor(res.grasps.params))
    hv, hf = out.vertices.numpy(), out.faces.numpy()
    rows = []
    for i in range(len(hv)):
        r = evaluate_hand(hv[i], hf, obj, ec)
        rows.append({"object": seed, "squeeze": squeeze, "seconds": secs / len(hv), "hold": bool(r["holds[strict]"]),
                     "disp_gtta": float(r["sim_displacement_cm[gtta]"]), "vol_exact": float(r["penetration_volume_cm3[exact]"]),
                     **{k: float(v[i]) for k, v in scores.items()}})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="dvqvae2")
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "grasps")
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--per-object", type=int, default=24)
    ap.add_argument("--squeeze", default="1,2,3")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import concurrent.futures
    import multiprocessing

    from graspkit.learn.data import validation_recipes
    from graspkit.learn.ranker import auc

    recipes = validation_recipes(args.data, args.objects)
    squeezes = [float(s) for s in args.squeeze.split(",")]
    jobs = [(args.model, r, s, args.per_object, k) for s in squeezes for k, r in enumerate(recipes)]
    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = [row for rs in pool.map(run, jobs) for row in rs]
    score_names = [k for k in rows[0] if k not in ("object", "squeeze", "seconds", "hold", "disp_gtta", "vol_exact")]
    summary = {}
    for s in squeezes:
        rs = [r for r in rows if r["squeeze"] == s]
        hold = np.array([r["hold"] for r in rs])
        objs = np.array([r["object"] for r in rs])
        disp = np.array([r["disp_gtta"] for r in rs])
        entry = {"n": len(rs), "hold_pct": float(hold.mean() * 100), "disp_gtta_cm": float(np.nanmean([r["disp_gtta"] for r in rs])),
                 "vol_exact_cm3": float(np.mean([r["vol_exact"] for r in rs])), "seconds_per_grasp": float(np.mean([r["seconds"] for r in rs])),
                 "scores": {}}
        for name in score_names:
            sc = np.array([r[name] for r in rs])
            best = np.concatenate([order_obj[: len(order_obj) // 4] for order_obj in
                                   (np.flatnonzero(objs == o)[np.argsort(sc[objs == o], kind="stable")] for o in np.unique(objs))])
            entry["scores"][name] = {"auc_hold": auc(sc, hold), "hold_pct_best_quarter": float(hold[best].mean() * 100),
                                     "disp_gtta_cm_best_quarter": float(np.nanmean(disp[best]))}
        summary[str(s)] = entry
    out = {"benchmark": "hold_predictors", "command": " ".join(["python", "benchmarks/hold_predictors.py", *sys.argv[1:]]),
           "model": args.model, "objects": len(recipes), "per_object": args.per_object, "wall_seconds": time.perf_counter() - t0,
           "summary": summary, "rows": rows}
    text = json.dumps(out, indent=2)
    if args.output:
        args.output.write_text(text)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=2))
    head = " | ".join(f"{n} AUC / best 25 % hold" for n in score_names)
    print(f"\n| squeeze mm | n | hold % | disp cm [gtta] | vol cm³ [exact] | {head} |", file=sys.stderr)
    print("|---" * (5 + len(score_names)) + "|", file=sys.stderr)
    for s, v in summary.items():
        cells = " | ".join(f"{v['scores'][n]['auc_hold']:.2f} / {v['scores'][n]['hold_pct_best_quarter']:.0f}" for n in score_names)
        print(f"| {s} | {v['n']} | {v['hold_pct']:.0f} | {v['disp_gtta_cm']:.2f} | {v['vol_exact_cm3']:.2f} | {cells} |", file=sys.stderr)


if __name__ == "__main__":
    main()
