"""Benchmark the hand layer: forward and forward+backward wall time for B = 1, 64, 256 (float32, CPU).

    python benchmarks/bench_hand.py [--repeats 20] [--threads N]

Prints one JSON object, then a table. Target (issue): forward+backward of 256 hands under 30 ms on the 2-core machine.
"one shape": all hands of the batch share their betas (as in synthesis); both paths skin with one GEMM.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import torch

from graspkit.hand import HandModel


def _time(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[len(ts) // 2] * 1000  # median, ms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = HandModel(dtype=torch.float32)
    rows = []
    for B in (1, 64, 256):
        params = [torch.randn(B, n) * s for n, s in ((45, 0.3), (10, 1.0), (3, 0.5), (3, 0.05))]

        def fwd(params=params):
            with torch.no_grad():
                model(*params)

        leaves = [p.clone().requires_grad_() for p in params]

        def fwd_bwd(leaves=leaves):
            out = model(*leaves)
            (out.vertices.square().sum() + out.keypoints.sum()).backward()

        def fwd_bwd_normals(leaves=leaves):
            out = model(*leaves)
            (out.vertices.square().sum() + out.vertex_normals.sum()).backward()

        # one hand shape for the whole batch (synthesis)
        shared_leaves = [p.clone().requires_grad_() for p in (params[0], params[1][:1], params[2], params[3])]

        def fwd_bwd_shared(leaves=shared_leaves):
            out = model(*leaves)
            (out.vertices.square().sum() + out.keypoints.sum()).backward()

        rows.append({"batch": B, "forward_backward_shared_shape_ms": round(_time(fwd_bwd_shared, args.repeats), 3),
                     "forward_ms": round(_time(fwd, args.repeats), 3), "forward_backward_ms": round(_time(fwd_bwd, args.repeats), 3),
                     "forward_backward_with_normals_ms": round(_time(fwd_bwd_normals, args.repeats), 3)})
    result = {"benchmark": "hand_layer", "dtype": "float32", "vertices": model.num_vertices, "threads": torch.get_num_threads(),
              "torch": torch.__version__, "machine": platform.processor() or platform.machine(), "results": rows}
    print(json.dumps(result))
    print(f"{'batch':>6} {'forward ms':>12} {'fwd+bwd ms':>12} {'+normals ms':>12} {'fwd+bwd, one shape ms':>22}")
    for r in rows:
        print(f"{r['batch']:>6} {r['forward_ms']:>12.2f} {r['forward_backward_ms']:>12.2f} {r['forward_backward_with_normals_ms']:>12.2f}"
              f" {r['forward_backward_shared_shape_ms']:>22.2f}")


if __name__ == "__main__":
    main()
