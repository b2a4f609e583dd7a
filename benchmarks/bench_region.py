"""Where and how to grasp (``sample --near/--region/--part``, ``--type``, ``--approach``): do the returned grasps
do what was asked, and do they hold?

Regions: the sample mug's handle, the YCB power drill's pistol grip, and the handles of two handled objects of the
broad held-out set (a hammer, a saucepan), each as the faces inside a box (the way ``--region NAME.faces.npy``
takes them), and the mug's handle again as ``--near`` (a point and radius). Per case, 20 grasps (default
sampling: a region's grasps ranked by the hold test, ``SampleConfig.region_hold_rounds``; ``--config
region_hold_rounds=0`` for the ranking alone): the share of returned grasps whose thumb and another finger touch the region and
whose contacts lie at least 80 % on it, by exact distances (``graspkit.geometry.solid``); the mean share of
contact points on it; the strict six-direction hold rate. ``--type`` cases: the share of returned grasps the
labeller gives the asked type; ``--approach`` cases: the share whose palm faces within 45 degrees of the asked
direction. Prints a table and writes JSON (``--out``).

    python benchmarks/bench_region.py --out docs/results/sample/bench_region.json
    python benchmarks/bench_region.py --only region,near --config region_hold_rounds=0 --out docs/results/sample/bench_region_no_hold.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
YCB = ROOT.parent / "shared" / "objects" / "ycb"

#: Region cases: name -> (object, box lo, box hi) metres in the object's file frame; "broad:NAME" objects are built
#: by ``graspkit.metrics.heldout`` (the box is its handle annotation).
REGIONS = {
    "mug handle": ("samples/mug.obj", (0.042, -0.016, 0.012), (0.076, 0.016, 0.088)),
    "drill grip": (str(YCB / "powerdrill.obj"), (-0.046, -0.024, 0.03), (0.036, 0.04, 0.13)),
    "hammer handle": ("broad:hammer", None, None),
    "saucepan handle": ("broad:saucepan", None, None),
}
#: Every handle the broad set annotates (``--only handles``): the oracle of what a found handle can give.
HANDLES = {f"{n} handle": (f"broad:{n}", None, None) for n in ("saucepan", "kettle", "jug", "frying_pan", "ladle", "hammer", "screwdriver",
                                                                  "spatula", "pistol_drill", "wrench")}
NEAR = {"mug handle (--near)": ("samples/mug.obj", (0.062, 0.0, 0.048), 0.03)}
TYPES = {"mug, --type pinch": ("samples/mug.obj", "pinch"), "soup can, --type wrap": (str(YCB / "tomatosoupcan.obj"), "wrap"),
         "cracker box, --type power": (str(YCB / "crackerbox.obj"), "power")}
APPROACHES = {"mug, --approach top": ("samples/mug.obj", "top"), "soup can, --approach side": (str(YCB / "tomatosoupcan.obj"), "side"),
              "drill, --approach +x": (str(YCB / "powerdrill.obj"), "+x")}
TARGETS = {"in_region_pct": 90.0, "contact_share_pct": 80.0, "hold_rate_pct[strict]": 60.0, "type_pct": 90.0, "approach_pct": 100.0}


def _mesh(spec: str, folder: Path):
    from graspkit.geometry.meshio import load_closed_mesh

    if spec.startswith("broad:"):
        from graspkit.geometry.meshio import save_mesh
        from graspkit.metrics.heldout import build_broad

        path = folder / f"{spec[6:]}.obj"
        if not path.is_file():
            save_mesh(build_broad(spec[6:]), path)
        spec = str(path)
    return Path(spec), load_closed_mesh(spec).mesh


def _hands(params: np.ndarray):
    import torch

    from graspkit.hand import HandModel

    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        out = hand.pose_grasps(torch.as_tensor(params))
    return out.vertices.numpy(), hand.faces.numpy(), out.keypoints.numpy(), np.asarray(hand.asset.weights)


def _holds(mesh, hv: np.ndarray, hf: np.ndarray, cache: str) -> float:
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    cfg = EvalConfig(volume_protocols=("exact",), simulate_gtta=False, cache_dir=cache)
    obj = prepare_object(mesh, cfg)
    return 100.0 * float(np.mean([evaluate_hand(h, hf, obj, cfg)["holds[strict]"] for h in hv]))


def run_case(job: tuple) -> dict:
    import torch

    torch.set_num_threads(1)
    from graspkit.geometry.solid import Solid
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.grasp.patterns import contact_points, palm_normals
    from graspkit.grasp.region import approach_ok, index_region, near_region, region_fit

    kind, name, spec, n, seed, folder, cache, options = job
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_sample import config_fields

    extra = config_fields(options)
    path, mesh = _mesh(spec[0], Path(folder))
    region, cfg = None, SampleConfig(n=n, seed=seed, **extra)
    if kind in ("region", "handles"):
        lo, hi = spec[1], spec[2]
        if lo is None:  # the broad set's handle annotation, in the object's frame
            from graspkit.metrics.heldout import broad_annotations

            lo, hi = broad_annotations(path.stem)["handle"]
        centres = np.asarray(mesh.triangles).mean(1)
        faces = np.flatnonzero(((centres >= lo) & (centres <= hi)).all(1))
        idx = Path(folder) / f"{path.stem}.faces.npy"
        np.save(idx, faces)  # the faces of the closed mesh as written beside it: the file's own order
        closed = Path(folder) / f"{path.stem}.closed.obj"
        from graspkit.geometry.meshio import save_mesh

        save_mesh(mesh, closed)
        region = index_region(idx, closed, 1.0)
    elif kind == "near":
        region = near_region(mesh, spec[1], spec[2])
    elif kind == "type":
        cfg = SampleConfig(n=n, seed=seed, grasp_type=spec[1], **extra)
    else:
        cfg = SampleConfig(n=n, seed=seed, approach=spec[1], up="z", **extra)
    t0 = time.perf_counter()
    res = sample_grasps(mesh, cfg, region=region)
    secs = time.perf_counter() - t0
    g = res.grasps
    hv, hf, kp, w = _hands(g.params)
    out = {"case": name, "kind": kind, "object": path.stem, "n": len(g), "seconds": round(secs, 2)}
    solid = Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    if region is not None:
        out["region_points"] = int(len(region.points))
        f = region_fit(hv, contact_points(hv, solid), w, region)
        out["in_region_pct"] = 100.0 * float(f.ok.mean())
        out["thumb_and_finger_pct"] = 100.0 * float((f.thumb & f.finger).mean())
        out["contact_share_pct"] = 100.0 * float(f.share.mean())
    if kind == "type":
        from graspkit.grasp.taxonomy import coarse_class, label_grasps, touching_links

        labels = label_grasps(touching_links(hv, solid, w), kp)
        out["type_pct"] = 100.0 * float(np.mean([t == spec[1] or coarse_class(t) == spec[1] for t in labels]))
    if kind == "approach":
        out["approach_pct"] = 100.0 * float(approach_ok(palm_normals(kp), spec[1], "z").mean())
    out["hold_rate_pct[strict]"] = _holds(mesh, hv, hf, cache)
    out["types"] = sorted(set(g.grasp_type))
    return out


def main() -> None:
    import concurrent.futures
    import multiprocessing
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", type=int, default=20, help="grasps per case")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    ap.add_argument("--only", default="", help="comma-separated kinds: region,near,type,approach,handles (not in the default run)")
    ap.add_argument("--config", default="", help='SampleConfig fields, "k=v+k=v" (as bench_sample.py)')
    ap.add_argument("--out", default="")
    a = ap.parse_args()
    from graspkit.cache import cache_dir

    folder = tempfile.mkdtemp(prefix="bench_region_")
    cache = str(cache_dir("vhacd"))
    kinds = set(a.only.split(",")) if a.only else {"region", "near", "type", "approach"}
    tables = (("region", REGIONS), ("handles", HANDLES), ("near", NEAR), ("type", TYPES), ("approach", APPROACHES))
    jobs = [(k, name, spec, a.n, a.seed, folder, cache, a.config) for k, table in tables if k in kinds for name, spec in table.items()]
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(a.jobs, mp_context=ctx) as pool:
        rows = list(pool.map(run_case, jobs))
    keys = ("in_region_pct", "thumb_and_finger_pct", "contact_share_pct", "type_pct", "approach_pct", "hold_rate_pct[strict]", "seconds")
    print("| case | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for r in rows:
        print(f"| {r['case']} | " + " | ".join(f"{r[k]:.0f}" if k in r and k != "seconds" else (f"{r[k]:.1f}" if k in r else "") for k in keys) + " |")
    result = {"benchmark": "bench_region", "n": a.n, "seed": a.seed, "config": a.config, "targets": TARGETS, "rows": rows,
              "command": "python benchmarks/bench_region.py " + " ".join(sys.argv[1:])}
    print(json.dumps(result, indent=1))
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
