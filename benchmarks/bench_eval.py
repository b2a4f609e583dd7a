"""Benchmark evaluation throughput: grasps per second for each protocol, on one object.

    python benchmarks/bench_eval.py [--object ../shared/objects/ycb/mustardbottle.obj] [--grasps 10] [--seed 0]

The grasps are initial placements (graspkit.grasp.synth.init) around the object. Prints one JSON object, then a table.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from graspkit.geometry.meshio import load_mesh
from graspkit.grasp.synth.init import initial_placements
from graspkit.hand import HandModel
from graspkit.metrics.penetration import contact_flags, penetration
from graspkit.metrics.simulate import ObjectDecomposition, gtta_displacement, strict_test

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--object", type=Path, default=ROOT.parent / "shared" / "objects" / "ycb" / "mustardbottle.obj")
    ap.add_argument("--grasps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    mesh = load_mesh(args.object).require_mesh()
    model = HandModel(dtype=torch.float64)
    gs = initial_placements(mesh, model, args.grasps, np.random.default_rng(args.seed))
    p = torch.as_tensor(gs.params)
    with torch.no_grad():
        out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    hands = [(out.vertices[i].numpy(), out.faces.numpy()) for i in range(len(gs))]
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    rows = []

    def bench(name, fn, setup_s=0.0):
        t0 = time.perf_counter()
        for hv, hf in hands:
            fn(hv, hf)
        dt = time.perf_counter() - t0
        rows.append({"metric": name, "grasps_per_s": round(len(hands) / dt, 3), "s_per_grasp": round(dt / len(hands), 4),
                     "setup_s": round(setup_s, 3)})

    for proto in ("exact", "dvq", "gtta"):
        cache: dict = {}
        t0 = time.perf_counter()
        penetration(hands[0][0], hands[0][1], v, f, proto, True, cache)  # builds the per-object structures
        setup = time.perf_counter() - t0
        bench(f"penetration[{proto}]", lambda hv, hf, c=cache, pr=proto: penetration(hv, hf, v, f, pr, True, c), setup)
    cache = {}
    bench("contact[gtta,halo]", lambda hv, hf: contact_flags(hv, v, f, None, cache))
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        dec = ObjectDecomposition(v, f, d)
        setup = time.perf_counter() - t0
        bench("simulation[gtta]", lambda hv, hf: gtta_displacement(hv, hf, dec), setup)
        bench("simulation[strict, 6 x 1 s]", lambda hv, hf: strict_test(hv, hf, dec), setup)
    result = {"benchmark": "eval_throughput", "object": str(args.object), "grasps": len(hands), "machine": platform.machine(),
              "torch_threads": torch.get_num_threads(), "results": rows}
    print(json.dumps(result))
    print(f"{'metric':<30}{'grasps/s':>10}{'s/grasp':>10}{'setup s':>10}")
    for r in rows:
        print(f"{r['metric']:<30}{r['grasps_per_s']:>10.3f}{r['s_per_grasp']:>10.4f}{r['setup_s']:>10.3f}")


if __name__ == "__main__":
    main()
