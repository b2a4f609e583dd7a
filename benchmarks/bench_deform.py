"""Benchmark one press per deformation method on the sample toy refined to about 5k, 10k and 20k vertices.

    python benchmarks/bench_deform.py

The hand is samples/hand.ply. Prints one JSON object, then a table (seconds per press, contact residual).
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np
import trimesh

from graspkit.deform.api import DeformConfig, deform_object
from graspkit.samples import _toy_solid, to_trimesh

ROOT = Path(__file__).resolve().parents[1]
#: Longest edge (metres) giving about 5k, 10k and 20k vertices.
EDGES = {"5k": 0.0105, "10k": 0.0064, "20k": 0.0038}


def main() -> None:
    hand = trimesh.load(ROOT / "samples" / "hand.ply", process=False)
    rows = []
    for label, edge in EDGES.items():
        mesh = to_trimesh(_toy_solid().refine_to_length(edge))
        for method in ("graph", "arap"):
            t0 = time.perf_counter()
            res = deform_object(mesh.vertices, mesh.faces, np.asarray(hand.vertices), np.asarray(hand.faces), DeformConfig(method=method))
            rows.append({"mesh": label, "vertices": len(mesh.vertices), "method": method, "seconds": round(time.perf_counter() - t0, 3),
                         "contact_vertices": res.n_constraints, "contact_residual_mm": round(res.contact_residual_mm, 3)})
    print(json.dumps({"benchmark": "deform_press", "machine": platform.machine(), "results": rows}))
    print(f"{'mesh':>5} {'vertices':>9} {'method':>6} {'s/press':>8} {'contacts':>9} {'residual mm':>12}")
    for r in rows:
        print(f"{r['mesh']:>5} {r['vertices']:>9} {r['method']:>6} {r['seconds']:>8.2f} {r['contact_vertices']:>9} {r['contact_residual_mm']:>12.2f}")


if __name__ == "__main__":
    main()
