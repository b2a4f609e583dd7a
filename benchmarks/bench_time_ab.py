"""Seconds of ``sample_grasps`` (20 refined grasps, in-process, one thread, weights loaded first) for sampler
variants, interleaved call by call (the order alternating from round to round) so that a change in the machine's
state falls on every variant alike. Prints JSON and a table (min and median per object and variant).

    python benchmarks/bench_time_ab.py OBJECT... [--variants "default=,noexit=close_exit=false"] [--rounds 4] [-o OUT.json]

A variant is ``LABEL=FIELD=VALUE+...`` (``SampleConfig`` fields, as ``bench_sample.py``'s methods take them; empty:
the defaults). Run it with nothing else on the CPU.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from bench_sample import config_fields  # "k=v+k=v" -> SampleConfig fields


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("objects", nargs="+", type=Path)
    ap.add_argument("--variants", default="default=,noexit=close_exit=false")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("-n", type=int, default=20)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    variants = [(label, config_fields(opts)) for label, _, opts in (v.partition("=") for v in args.variants.split(","))]
    out = {"benchmark": "benchmarks/bench_time_ab.py", "variants": args.variants, "rounds": args.rounds, "n": args.n, "threads": 1,
           "objects": {}}
    for path in args.objects:
        mesh = load_closed_mesh(path, units="auto").mesh
        sample_grasps(mesh, SampleConfig(n=args.n, seed=0))  # the weights, the ranker and the library loaded
        secs = {label: [] for label, _ in variants}
        for r in range(args.rounds):
            for label, fields in (variants if r % 2 == 0 else variants[::-1]):
                t0 = time.perf_counter()
                sample_grasps(mesh, SampleConfig(n=args.n, seed=r, **fields))
                secs[label].append(time.perf_counter() - t0)
        out["objects"][path.name] = {label: {"min_s": min(s), "median_s": statistics.median(s), "runs_s": s} for label, s in secs.items()}
    print(json.dumps(out, indent=1))
    print("\n| object | " + " | ".join(f"{label} s (min / median)" for label, _ in variants) + " |")
    print("|---|" + "---|" * len(variants))
    for name, row in out["objects"].items():
        print(f"| {name} | " + " | ".join(f"{row[label]['min_s']:.2f} / {row[label]['median_s']:.2f}" for label, _ in variants) + " |")
    if args.output:
        args.output.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
