"""The learned deformation against the FEM ground truth on held-back pairs of a synth-deform dataset (objects never
trained on), beside the classical methods: the paper's Table 2 on graspkit's data. Prints JSON and a table.

    python benchmarks/bench_deform_heldout.py [--dataset data/deform] [--pairs 100]
        [--methods uformer,deform_pointnet=graspkit/assets/models/deform_pointnet.safetensors,graph,arap] [-o OUT.json] [--card]
        [--split heldout|all] [--max-shards N]

Pairs are taken round-robin over the held-back objects (``graspkit.deform.evaluate.heldout_pairs``), so every object
weighs the same; each method presses the pair's hand into the rest object and is measured against the FEM's result
by ``graspkit.metrics.deformation`` (what ``graspkit eval-deform`` runs). Seconds are per press, in this process,
with the learned models loaded before the clock starts. ``--card`` writes each shipped learned model's means into its
model card. Run it with nothing else on the CPU for the seconds to mean anything.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("gt_error_mean_mm", "gt_error_max_mm", "contact_distance_mm", "chamfer_noncontact_mm", "laplacian_mm", "contact_ratio_pct",
        "penetration_max_mm", "penetration_mean_mm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--dataset", type=Path, default=ROOT / "data" / "deform")
    ap.add_argument("--pairs", type=int, default=100)
    ap.add_argument("--methods", default="uformer,graph,arap")
    ap.add_argument("-o", "--output", type=Path)
    ap.add_argument("--card", action="store_true")
    ap.add_argument("--split", default="heldout", choices=("heldout", "all"),
                    help="all: every object's pairs, for models trained on another dataset (e.g. data/deform's on data/deform2)")
    ap.add_argument("--max-shards", type=int, help="the first N shards only: the same pairs from a folder that has grown since")
    args = ap.parse_args()
    from graspkit.deform.evaluate import evaluate_dataset

    if args.card and args.split != "heldout":
        ap.error("--card writes the held-back benchmark into the model cards: use it with --split heldout")
    methods = tuple(m for m in args.methods.split(",") if m)
    res = evaluate_dataset(args.dataset, args.pairs, methods, split=args.split, max_shards=args.max_shards)
    names = list(res.per_method)
    within = {n: float(np.mean([r[n]["gt_error_max_mm"] <= 4.0 for r in res.per_pair])) for n in names if n != "fem"}
    # the dataset's wholly held-back families (never trained on in any member) against held-back objects of families
    # the model has seen
    card_file = args.dataset / "dataset_card.json"
    unseen = set(json.loads(card_file.read_text()).get("heldout_families", [])) if card_file.is_file() else set()
    if args.split == "all":  # a model trained on data/deform (library 1) met library 1's families there, never the rest
        from graspkit.deform.objects import FAMILIES, PYBULLET_SOFT

        old = set(FAMILIES) | {f for f, _ in PYBULLET_SOFT}
        groups = {"library1_families": [r for r in res.per_pair if r["family"] in old],
                  "new_families": [r for r in res.per_pair if r["family"] not in old]}
    else:
        groups = {"unseen_family": [r for r in res.per_pair if r["family"] in unseen],
                  "seen_families": [r for r in res.per_pair if r["family"] not in unseen]}
    by_group = {g: {"pairs": len(rows), **{n: {k: float(np.mean([r[n][k] for r in rows])) for k in ("gt_error_mean_mm", "gt_error_max_mm")}
                                           for n in ("fem", *names[1:])}} for g, rows in groups.items() if rows}
    per_family = {fam: {n: float(np.mean([r[n]["gt_error_mean_mm"] for r in res.per_pair if r["family"] == fam])) for n in names if n != "fem"}
                  for fam in sorted({r["family"] for r in res.per_pair})}
    out = {"benchmark": "deform_heldout", "dataset": str(args.dataset), "split": args.split, "max_shards": args.max_shards, "pairs": len(res.pairs),
           "objects": sorted({r["object"] for r in res.per_pair}),
           "per_method": res.per_method, "pairs_max_error_within_4mm": within, "seconds_per_press": res.seconds,
           "heldout_families": sorted(unseen), "by_group": by_group, "gt_error_mean_mm_per_family": per_family, "per_pair": res.per_pair}
    text = json.dumps(out, indent=2)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    sys.stdout.write(json.dumps({k: v for k, v in out.items() if k != "per_pair"}) + "\n")
    print(f"{'metric':<26}" + "".join(f"{n:>16}" for n in names))
    for k in KEYS:
        print(f"{k:<26}" + "".join(f"{res.per_method[n].get(k):>16.3f}" if res.per_method[n].get(k) is not None else f"{'-':>16}" for n in names))
    print(f"{'max error <= 4 mm, pairs':<26}" + "".join(f"{within[n]:>16.2f}" if n in within else f"{'-':>16}" for n in names))
    print(f"{'seconds per press':<26}" + "".join(f"{res.seconds[n]:>16.2f}" if n in res.seconds else f"{'-':>16}" for n in names))
    for g, agg in by_group.items():
        print(f"{g + ' error mean':<26}" + "".join(f"{agg[n]['gt_error_mean_mm']:>16.3f}" for n in names) + f"   ({agg['pairs']} pairs)")
    if args.card:
        from graspkit.nn.weights import card_path, models_dir

        # one entry per test: the dataset (data/deform's and data/deform2's held-back objects differ) and its pairs
        data = args.dataset.resolve()
        folder = str(data.relative_to(ROOT)) if data.is_relative_to(ROOT) else str(data)
        key = f"{folder} ({len(res.pairs)} pairs" + (f", first {args.max_shards} shards)" if args.max_shards else ")")
        for spec in methods:
            label, _, path = spec.partition("=")
            weights = Path(path) if path else models_dir() / f"{label}.safetensors"
            if label in ("graph", "arap", "fem") or not weights.is_file() or weights.parent.resolve() != models_dir().resolve():
                continue
            cp = card_path(weights)
            card = json.loads(cp.read_text())
            benches = card.get("benchmarks", {})
            benches[key] = {
                "what": f"python benchmarks/bench_deform_heldout.py --dataset {folder} --pairs {args.pairs}"
                        + (f" --max-shards {args.max_shards}" if args.max_shards else "") + ": round-robin held-back pairs, "
                        "means over the pairs, against the FEM",
                "pairs": len(res.pairs), "objects": out["objects"], label: res.per_method[label], "graph": res.per_method.get("graph"),
                "arap": res.per_method.get("arap"), "none": res.per_method.get("none"), "pairs_max_error_within_4mm": within.get(label),
                "seconds_per_press": res.seconds.get(label), "by_group": {g: {"pairs": agg["pairs"], label: agg[label]} for g, agg in by_group.items()},
            }
            card["benchmarks"] = benches
            cp.write_text(json.dumps(card, indent=2) + "\n")
            print(f"{cp}: benchmark written")


if __name__ == "__main__":
    main()
