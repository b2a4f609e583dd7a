"""How much of the FEM's answer is set by what a learned model is not told: the press's Poisson ratio and the FEM's
held share of the far side (``synth-deform`` draws both per pair). Re-solves stored pairs of a synth-deform dataset
with other materials and prints, per pair and on average, the mean and max vertex distance from the stored answer.
Prints JSON and a table.

    python benchmarks/deform_material_spread.py [--dataset data/deform2] [--pairs 10] [-o OUT.json]

The stored pair itself is re-solved too ("same", expected 0: the FEM is deterministic). "mid" is the mid-range
material (nu 0.35, 12.5 % held), what a model that cannot tell materials apart would best aim at.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = (("same", None, None), ("held 5 %", None, 0.05), ("held 20 %", None, 0.20), ("nu 0.25", 0.25, None), ("nu 0.45", 0.45, None),
            ("mid", 0.35, 0.125))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--dataset", type=Path, default=ROOT / "data" / "deform2")
    ap.add_argument("--pairs", type=int, default=10)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import torch

    from graspkit.deform.api import DeformConfig, deform_object
    from graspkit.deform.dataset import DeformDatasetConfig, _ObjectContext, read_shards
    from graspkit.deform.objects import recipe_family
    from graspkit.hand import load_hand_model

    card = json.loads((args.dataset / "dataset_card.json").read_text())
    cfg = DeformDatasetConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in card["config"].items()})
    shards = [sh for sh in read_shards(args.dataset, arrays=True) if len(sh["pair"])]
    step = max(1, len(shards) // args.pairs)
    model = load_hand_model("bundled", dtype=torch.float64)
    rows = []
    for sh in shards[1::step][: args.pairs]:  # the first pair of every step-th shard: spread over the objects
        recipe = json.loads(str(sh["recipe"]))
        ctx = _ObjectContext(int(sh["object_index"]), recipe, cfg, None)
        with torch.no_grad():
            out = model.pose_grasps(sh["params"][:1])
        hv, hf = out.vertices[0].numpy(), out.faces.numpy().astype(np.int64)
        stored = sh["displacement_um"][0] * 1e-6
        nu0, held0 = float(sh["poisson"][0]), float(sh["anchor_fraction"][0])
        row = {"object": int(sh["object_index"]), "family": recipe_family(recipe), "poisson": nu0, "held": held0}
        for name, nu, held in VARIANTS:
            ctx.solver.set_material(cfg.young, nu0 if nu is None else nu)
            ctx.solver.cfg.anchor_fraction = held0 if held is None else held
            r = deform_object(ctx.v, ctx.f, hv, hf, DeformConfig(method="fem"), fem_solver=ctx.solver)
            d = np.linalg.norm((r.vertices - ctx.v) - stored, axis=1) * 1000.0
            row[name] = {"mean_mm": float(d.mean()), "max_mm": float(d.max())}
        rows.append(row)
    names = [n for n, _, _ in VARIANTS]
    summary = {n: {k: float(np.mean([r[n][k] for r in rows])) for k in ("mean_mm", "max_mm")} for n in names}
    out = {"benchmark": "deform_material_spread", "dataset": str(args.dataset), "pairs": len(rows), "summary": summary, "per_pair": rows}
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(out, indent=2) + "\n")
    sys.stdout.write(json.dumps({k: v for k, v in out.items() if k != "per_pair"}) + "\n")
    print(f"{'re-solved with':<12}{'mean mm':>10}{'max mm':>10}")
    for n in names:
        print(f"{n:<12}{summary[n]['mean_mm']:>10.3f}{summary[n]['max_mm']:>10.2f}")


if __name__ == "__main__":
    main()
