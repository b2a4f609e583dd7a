"""Benchmark one press per deformation method on the sample toy meshed at about 5k, 10k and 20k vertices.

    python benchmarks/bench_deform.py [--methods uformer,fem,graph,arap] [--model uformer]

The hand is samples/hand.ply. ``uformer`` (the learned model; ``--model``: a shipped name or a weights path) is timed
warm: its weights are loaded before the clock starts, and its time includes the contact quantification, the hierarchy
and the post-processing. Prints one JSON object, then a table (seconds per press, contact residual). The FEM row
excludes tetrahedralization (cached per mesh; its time is printed separately) and runs with the default 5 Newton steps.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np
import trimesh

from graspkit.deform.api import DeformConfig, deform_object
from graspkit.samples import make_toy

ROOT = Path(__file__).resolve().parents[1]
#: Surface edge (metres) giving about 5k, 10k and 20k vertices.
EDGES = {"5k": 0.0078, "10k": 0.0053, "20k": 0.0037}


def main() -> None:
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--methods", default="uformer,fem,graph,arap")
    ap.add_argument("--model", default="uformer")
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    if "uformer" in methods:
        from graspkit.deform.learned.uformer import get_deform_model

        get_deform_model(args.model)

    hand = trimesh.load(ROOT / "samples" / "hand.ply", process=False)
    cache = tempfile.mkdtemp(prefix="graspkit-bench-tets-")
    rows = []
    for label, edge in EDGES.items():
        mesh = make_toy(edge)
        from graspkit.deform.tetmesh import tetrahedralize

        tet_s, tets = None, None
        if "fem" in methods:
            t0 = time.perf_counter()
            tets = tetrahedralize(mesh.vertices, mesh.faces, cache_dir=cache)
            tet_s = time.perf_counter() - t0
        for method in methods:
            t0 = time.perf_counter()
            res = deform_object(mesh.vertices, mesh.faces, np.asarray(hand.vertices), np.asarray(hand.faces),
                                DeformConfig(method=method, model=args.model, cache_dir=cache))
            rows.append({"mesh": label, "vertices": len(mesh.vertices), "method": method, "seconds": round(time.perf_counter() - t0, 3),
                         "contact_vertices": res.n_constraints, "contact_residual_mm": round(res.contact_residual_mm, 3),
                         **({"tetrahedralize_s": round(tet_s, 3), "tets": len(tets.tets)} if method == "fem" else {})})
    print(json.dumps({"benchmark": "deform_press", "machine": platform.machine(), "results": rows}))
    print(f"{'mesh':>5} {'vertices':>9} {'method':>7} {'s/press':>8} {'contacts':>9} {'residual mm':>12} {'tetgen s':>9}")
    for r in rows:
        tg = f"{r['tetrahedralize_s']:>9.2f}" if "tetrahedralize_s" in r else f"{'':>9}"
        print(f"{r['mesh']:>5} {r['vertices']:>9} {r['method']:>7} {r['seconds']:>8.2f} {r['contact_vertices']:>9} {r['contact_residual_mm']:>12.2f} {tg}")


if __name__ == "__main__":
    main()
