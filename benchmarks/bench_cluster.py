"""The Ray executor's speed-up on this machine: ``graspkit sample`` over a folder of assets with ``--executor ray`` on
a local Ray cluster of 1 and of 2 workers, and with the local executor (``--jobs 1``) for reference. Prints JSON
and a table. Wall times include Ray's start (a few seconds) and each worker's imports and model loading.

    python benchmarks/bench_cluster.py [--assets 8] [-n 20]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--assets", type=int, default=8)
    ap.add_argument("-n", type=int, default=20)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="graspkit-bench-cluster-"))
    objs = tmp / "objects"
    objs.mkdir()
    for i, name in zip(range(args.assets), ["mug", "toy"] * args.assets):
        shutil.copy(ROOT / "samples" / f"{name}.obj", objs / f"{name}{i}.obj")
    runs = {"local, 1 process": ["--jobs", "1"], "ray, 1 worker": ["--executor", "ray", "--jobs", "1"], "ray, 2 workers": ["--executor", "ray", "--jobs", "2"]}
    rows = {}
    for label, extra in runs.items():
        out = tmp / label.replace(" ", "_").replace(",", "")
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "graspkit", "sample", str(objs), "-n", str(args.n), "-o", str(out), "-q", *extra],
                             capture_output=True, text=True)
        wall = time.perf_counter() - t0
        ok = json.loads((out / "summary.json").read_text())["counts"]["ok"] if (out / "summary.json").exists() else 0
        rows[label] = {"wall_s": round(wall, 1), "ok": ok, "returncode": res.returncode}
    base = rows["ray, 1 worker"]["wall_s"]
    for r in rows.values():
        r["speedup_vs_ray_1"] = round(base / r["wall_s"], 2)
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps({"benchmark": "cluster", "assets": args.assets, "n": args.n, "runs": rows}, indent=2))
    print("\n| executor | assets ok | wall s | speed-up (vs ray, 1 worker) |\n|---|---|---|---|", file=sys.stderr)
    for label, r in rows.items():
        print(f"| {label} | {r['ok']}/{args.assets} | {r['wall_s']} | {r['speedup_vs_ray_1']} |", file=sys.stderr)


if __name__ == "__main__":
    main()
