"""How many learned draws per grasp the sampler's ranking should choose from, and whether the prescreen (a coarse
closing of every draw, the full closing for the finalists) ranks as well as closing every draw on the full hand.
Measured on held-out *training-library* objects (the validation split of ``data/grasps``, never YCB). Prints JSON and
a table.

    python benchmarks/bench_rank.py [--objects 50] [--per-object 12] [--workers 2]
        [--variants "old=rank_oversample=4+prescreen_stride=1,default=,full8=rank_oversample=8+prescreen_stride=1"]
        [--perturb 30,6] [-o OUT.json]

A variant is ``LABEL=FIELD=VALUE+...`` (``SampleConfig`` fields; empty: the defaults). Each variant samples
``--per-object`` refined, ranked grasps per object with the same seeds; each grasp is measured by the strict
six-direction hold test and the gtta displacement (``graspkit.metrics.simulate``), and its penetration by the exact
intersection volume, the exact volume inside its convex hull (what the paper's dvq volume approximates) and the deepest
hand vertex inside the object (``graspkit.metrics.penetration``). ``--perturb ANG,SIG`` adds a
variant that ranks, instead of fresh draws, ``rank_oversample`` rigid perturbations of each single draw (rotations
about the palm normal through the palm centre, uniform within +-ANG degrees, and shifts in the palm's plane, normal
with SIG mm): whether a local search around a draw finds holding grasps as fresh draws do. ``--dataset`` adds two
rows that need no sampler: each object's own validated grasps of the dataset (the first ``--per-object``, as
``synth-dataset`` kept them) and the same grasps closed again by the sampler's refinement (pre-shape, approach,
closing; ``refine_grasps`` at the defaults): what the refinement keeps of a grasp that holds, beside what the learned
draws reach (``single=rank_oversample=1``: one draw per grasp, closed, no ranking).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from bench_sample import config_fields  # "k=v+k=v" -> SampleConfig fields, as bench_sample's methods take them

ROOT = Path(__file__).resolve().parents[1]


def _perturbed(mesh, cfg, sdf, hand, rng, ang_deg: float, sig_mm: float) -> np.ndarray:
    """(n, 61) the best of ``cfg.rank_oversample`` refined rigid perturbations of each of n raw draws."""
    from dataclasses import replace

    import torch
    from scipy.spatial.transform import Rotation

    from graspkit.grasp.learned.rank import rank_refined
    from graspkit.grasp.learned.refine import refine_grasps
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.metrics.simulate import hand_link_groups

    n, m = cfg.n, cfg.rank_oversample
    raw = sample_grasps(mesh, replace(cfg, refine=False, rank_oversample=1), sdf=sdf).grasps.params  # (n, 61)
    p = torch.as_tensor(raw, dtype=torch.float32)
    with torch.no_grad():
        posed = hand(hand_pose=p[:, 13:58], global_orient=p[:, 10:13], transl=p[:, 58:61], betas=p[:, :10])
        rest = hand(hand_pose=torch.zeros(n, 45), global_orient=torch.zeros(n, 3), transl=torch.zeros(n, 3), betas=p[:, :10])
    root = rest.joints[:, 0].double().numpy()  # (n, 3) the joint the global rotation turns about
    palm = posed.vertices[:, hand_link_groups(hand.num_vertices)[0]].mean(1).double().numpy()  # (n, 3) metres
    variants = []
    for i in range(n):
        R = Rotation.from_rotvec(raw[i, 10:13]).as_matrix()
        normal, a1 = -R[:, 2], R[:, 0]
        a2 = np.cross(normal, a1)
        for k in range(m):
            q = raw[i].copy()
            if k:  # x' = dR (x - palm) + palm + shift, as parameters
                dR = Rotation.from_rotvec(normal * np.radians(rng.uniform(-ang_deg, ang_deg))).as_matrix()
                shift = (rng.normal(0, sig_mm) * a1 + rng.normal(0, sig_mm) * a2) / 1000.0
                q[10:13] = Rotation.from_matrix(dR @ R).as_rotvec()
                q[58:61] = dR @ (root[i] + raw[i, 58:61] - palm[i]) + palm[i] - root[i] + shift
            variants.append(q)
    closed, facts = refine_grasps(mesh, np.asarray(variants), hand, cfg, sdf)
    best = [i * m + rank_refined(mesh, closed[i * m:(i + 1) * m], {k: v[i * m:(i + 1) * m] for k, v in facts.items()}, hand, cfg, sdf)[0]
            for i in range(n)]
    return closed[best]


def run(job: tuple) -> list[dict]:
    import torch

    torch.set_num_threads(1)
    from graspkit.geometry.solid import Solid
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.refine import object_sdf
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.grasp.synth.objects import build_object
    from graspkit.hand import HandModel
    from graspkit.metrics.penetration import exact_volume
    from graspkit.metrics.simulate import ObjectDecomposition, gtta_displacement, hand_link_groups, strict_test

    label, fields, perturb, recipe, n, seed, cache = job
    mesh = build_object(recipe)
    cfg = SampleConfig(n=n, seed=seed, **fields)
    sdf = object_sdf(mesh, cfg)
    t0 = time.perf_counter()
    if perturb and perturb[0] == "dataset":  # ("dataset", reclose, (k, 61) the object's validated grasps)
        params = np.asarray(perturb[2])[:n]
        if perturb[1]:
            from graspkit.grasp.learned.refine import refine_grasps

            params = refine_grasps(mesh, params, HandModel(dtype=torch.float32), cfg, sdf)[0]
    elif perturb:
        params = _perturbed(mesh, cfg, sdf, HandModel(dtype=torch.float32), np.random.default_rng(seed), *perturb)
    else:
        params = sample_grasps(mesh, cfg, sdf=sdf).grasps.params
    secs = time.perf_counter() - t0
    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        hv = hand.pose_grasps(torch.as_tensor(params)).vertices.numpy()
    hf = hand.faces.numpy()
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces), cache)
    groups = hand_link_groups(hv.shape[1])
    ov, of = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    solid = Solid(ov, of)
    hull = mesh.convex_hull
    return [{"variant": label, "object": seed, "seconds": secs / len(hv),
             "hold": bool(strict_test(v, hf, dec, stop_early=True, link_groups=groups).holds),
             "disp_gtta_cm": 100.0 * gtta_displacement(v, hf, dec),
             "vol_exact_cm3": exact_volume(v, hf, ov, of),
             "vol_hull_cm3": exact_volume(v, hf, np.asarray(hull.vertices), np.asarray(hull.faces)),
             "depth_mm": float(max(0.0, -solid.signed_distance(v).min()) * 1000.0)} for v in hv]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "grasps")
    ap.add_argument("--objects", type=int, default=50)
    ap.add_argument("--wide", type=int, default=0, help="Also the first N wide validation objects (8-12 cm thinnest side).")
    ap.add_argument("--per-object", type=int, default=12)
    ap.add_argument("--variants", default="old=rank_oversample=4+prescreen_stride=1,default=")
    ap.add_argument("--perturb", default=None, help="ANG,SIG: also rank rigid perturbations of single draws (degrees, mm).")
    ap.add_argument("--dataset", action="store_true", help="Also the objects' own validated grasps, as they are and closed again by the refinement.")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import concurrent.futures
    import multiprocessing
    import tempfile

    from graspkit.grasp.learned.data import validation_recipes

    cache = args.cache_dir or str(Path(tempfile.gettempdir()) / "graspkit-bench-rank")
    recipes = validation_recipes(args.data, args.objects)
    recipes += [r for r in validation_recipes(args.data) if "minor_m" in r and r not in recipes][:args.wide]
    variants = [(label, config_fields(spec), None) for label, _, spec in (v.partition("=") for v in args.variants.split(",") if v)]
    if args.perturb:
        ang, sig = (float(x) for x in args.perturb.split(","))
        variants.append((f"perturb {ang:g} deg / {sig:g} mm", config_fields(""), (ang, sig)))
    jobs = [(label, fields, pert, r, args.per_object, 100 + k, cache) for label, fields, pert in variants for k, r in enumerate(recipes)]
    if args.dataset:
        from graspkit.grasp.synth.dataset import read_shards

        own: dict = {}  # recipe (sorted JSON) -> its object's validated grasps
        for sh in read_shards(args.data):
            ids = {o["recipe_id"]: json.dumps(o["recipe"], sort_keys=True) for o in json.loads(str(sh["objects"]))}
            for i, rid in enumerate(sh["recipe_id"]):
                own.setdefault(ids[str(rid)], []).append(sh["params"][i])
        for label, reclose in (("dataset", False), ("dataset re-closed", True)):
            variants.append((label, {}, None))
            jobs += [(label, {}, ("dataset", reclose, np.asarray(own[json.dumps(r, sort_keys=True)])), r, args.per_object, 100 + k, cache)
                     for k, r in enumerate(recipes)]
    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        rows = [row for rs in pool.map(run, jobs) for row in rs]
    summary = {}
    wide = {100 + k for k, r in enumerate(recipes) if "minor_m" in r}
    groups = [(label, fields, label, lambda r: True) for label, fields, _ in variants]
    if wide:
        groups += [(f"{label} [{part}]", fields, label, (lambda r: r["object"] in wide) if part == "wide" else (lambda r: r["object"] not in wide))
                   for label, fields, _ in variants for part in ("narrow", "wide")]
    for name, fields, label, keep in groups:
        rs = [r for r in rows if r["variant"] == label and keep(r)]
        hold = np.array([r["hold"] for r in rs])
        summary[name] = {"fields": fields, "n": len(rs), "hold_pct[strict]": float(100 * hold.mean()),
                          "hold_pct_stderr": float(100 * np.sqrt(hold.mean() * (1 - hold.mean()) / len(rs))),
                          "disp_gtta_cm": float(np.mean([r["disp_gtta_cm"] for r in rs])),
                          "vol_exact_cm3": float(np.mean([r["vol_exact_cm3"] for r in rs if r.get("vol_exact_cm3") is not None] or [np.nan])),
                          "vol_hull_cm3": float(np.nanmean([r.get("vol_hull_cm3") if r.get("vol_hull_cm3") is not None else np.nan for r in rs] or [np.nan])),
                          "depth_mm": float(np.mean([r["depth_mm"] for r in rs])),
                          "seconds_per_grasp": float(np.mean([r["seconds"] for r in rs]))}
    out = {"benchmark": "rank", "command": " ".join(["python", "benchmarks/bench_rank.py", *sys.argv[1:]]), "objects": len(recipes), "wide_objects": len(wide),
           "per_object": args.per_object, "wall_seconds": time.perf_counter() - t0, "summary": summary, "rows": rows}
    if args.output:
        args.output.write_text(json.dumps(out, indent=2))
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=2))
    print("\n| variant | n | hold % [strict] | disp cm [gtta] | vol cm³ [exact] | vol cm³ [hull] | depth mm | s / grasp (sampling + refinement, one thread) |",
          file=sys.stderr)
    print("|---|---|---|---|---|---|---|---|", file=sys.stderr)
    for label, v in summary.items():
        hold = f"{v['hold_pct[strict]']:.1f} ± {v['hold_pct_stderr']:.1f}"
        print(f"| {label} | {v['n']} | {hold} | {v['disp_gtta_cm']:.2f} | {v['vol_exact_cm3']:.2f} | {v['vol_hull_cm3']:.2f} | {v['depth_mm']:.2f} | "
              f"{v['seconds_per_grasp']:.3f} |", file=sys.stderr)


if __name__ == "__main__":
    main()
