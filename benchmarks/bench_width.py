"""How the learned sampler's grasps hold as objects get wider: procedural cylinders (14 cm tall) and boxes (12 x 16
cm faces) of 5-11 cm across, never YCB, the default ``graspkit sample`` output measured by ``graspkit.metrics.evaluate``
(strict hold test, displacement [gtta]). Prints JSON and a table.

    python benchmarks/bench_width.py [--model dvqvae2] [--n 30] [--widths 0.05,0.065,0.08,0.095,0.11] [-o OUT.json]

The training library (``graspkit.grasp.synth.objects``) scales every object until its thinnest side is at most
``MAX_MINOR_EXTENT_M`` (8 cm); this measures what happens beyond it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="dvqvae2")
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--widths", default="0.05,0.065,0.08,0.095,0.11")
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import torch
    import trimesh

    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.hand import HandModel
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    hand = HandModel(dtype=torch.float64)
    ec = EvalConfig(volume_protocols=("exact",))
    rows = []
    for shape in ("cylinder", "box"):
        for d in (float(w) for w in args.widths.split(",")):
            mesh = trimesh.creation.cylinder(radius=d / 2, height=0.14, sections=64) if shape == "cylinder" else trimesh.creation.box((d, 0.12, 0.16))
            res = sample_grasps(mesh, SampleConfig(n=args.n, model=args.model, seed=args.seed))
            obj = prepare_object(mesh, ec)
            with torch.no_grad():
                out = hand.pose_grasps(torch.as_tensor(res.grasps.params))
            recs = [evaluate_hand(v, out.faces.numpy(), obj, ec) for v in out.vertices.numpy()]
            rows.append({"shape": shape, "width_m": d, "n": len(recs), "hold_rate_pct[strict]": 100.0 * float(np.mean([r["holds[strict]"] for r in recs])),
                         "sim_displacement_cm[gtta]": float(np.nanmean([r["sim_displacement_cm[gtta]"] for r in recs])),
                         "penetration_volume_cm3[exact]": float(np.mean([r["penetration_volume_cm3[exact]"] for r in recs]))})
    out = {"benchmark": "width", "model": args.model, "n": args.n, "seed": args.seed, "rows": rows}
    text = json.dumps(out, indent=2)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    sys.stdout.write(text + "\n")
    print("\n| shape | across cm | hold % [strict] | disp cm [gtta] | vol cm³ [exact] |\n|---|---|---|---|---|", file=sys.stderr)
    for r in rows:
        print(f"| {r['shape']} | {r['width_m'] * 100:.1f} | {r['hold_rate_pct[strict]']:.0f} | {r['sim_displacement_cm[gtta]']:.2f} | "
              f"{r['penetration_volume_cm3[exact]']:.2f} |", file=sys.stderr)


if __name__ == "__main__":
    main()
