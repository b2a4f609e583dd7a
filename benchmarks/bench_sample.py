"""The learned grasp samplers (and synthesis) on the YCB evaluation objects in the paper's protocol. Prints JSON and a
table.

    python benchmarks/bench_sample.py [OBJECT_OR_DIR ...] [--per-object 100] [--rotations 10]
        [--methods dvqvae2,dvqvae2-raw,dvqvae,dvqvae-raw,cvae,cvae-raw,close] [--close-per-object 20] [--workers 2]
        [-o OUT.json] [--card]

Protocol (the DVQ-VAE code release's HO-3D evaluation script, with its bugs left out; ``docs/metrics.md``): per object
``--per-object`` grasps under ``--rotations`` random object rotations (uniform on SO(3), seeded; the same rotations
for every method), ``--per-object / --rotations`` grasps per rotation (``--rotations 0``: the objects unrotated). Each grasp is mapped back with its rotation to
the object's own frame and measured there by ``graspkit.metrics.evaluate`` (what ``graspkit eval`` runs): penetration volume
[dvq] and [exact], contact ratio [dvq] (dvq volume > 0) and [gtta] (within 5 mm), displacement [gtta] (35 steps,
gravity -z of the object's frame: in the rotated scene, gravity is a random direction relative to the object, as in
the paper), the quality index Q [dvq] = 0.301 vol[dvq] + 0.699 disp[gtta], and the six-direction hold rate [strict].
Diversity: entropy and cluster size of the 61-D parameters by K-means with 20 clusters, per object in the object's
frame and pooled over all objects in the rotated frames (as the paper pools its saved parameters).

A method name is a shipped model (``dvqvae2``, ``dvqvae``, ``cvae``; ``LABEL=WEIGHTS.safetensors``: a run's weights;
``-raw``: without the refinement; ``@k=v+...``:
``SampleConfig`` fields, e.g. ``dvqvae2@rank_oversample=8``) or ``close``
(synthesis, ``graspkit sample --method close``: validated grasps, ``--close-per-object`` per object, no rotation:
it is slow, minutes per object). Time: seconds for 20 grasps on the unrotated object in this process (object
sampling, encoding, the SDF grid and the refinement included), the median of three runs after one warm-up, on the
first ``--time-objects`` objects.

Pick-up grasps (``--up z``): the objects that stand upright in their files (height >= 0.7 x their largest horizontal
extent) are sampled unrotated with ``up="z"``, ``--up-per-object`` grasps each, by every refined learned method; the
share of grasps whose hand centroid lies in the lowest 15 % of the height (or below) is reported, with ``up="none"``
beside it.

The YCB objects are evaluation only: nothing here trains or tunes on them. Run it with nothing else on the CPU.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from bench_synth import _objects  # the same object list (files, folders, default: the YCB evaluation objects)

DEFAULT_METHODS = "dvqvae2,dvqvae2-raw,dvqvae,dvqvae-raw,cvae,cvae-raw"

#: The issue's targets for the default output (learned + refinement, no physics filter).
TARGETS = {"quality_index[dvq]": 1.45, "penetration_volume_cm3[dvq]": 2.0, "sim_displacement_cm[gtta]": 1.2, "contact_ratio_pct[dvq]": 99.5,
           "entropy_pooled": 2.90, "hold_rate_pct[strict]": 60.0, "seconds_per_20_raw": 0.4, "seconds_per_20": 2.0, "from_below_pct[up=z]": 5.0}

#: The paper's Table 1 (HO-3D, trained on ObMan; DVQ-VAE-2 and its peers as printed), for the README beside ours.
PAPER_ROWS = {
    "GraspCVAE [paper, HO-3D]": {"penetration_volume_cm3[dvq]": 7.23, "sim_displacement_cm[gtta]": 2.78, "contact_ratio_pct[dvq]": 99.6,
                                 "quality_index[dvq]": 4.12, "entropy_pooled": 2.96, "cluster_size_pooled": 0.81},
    "GraspTTA [paper, HO-3D]": {"penetration_volume_cm3[dvq]": 9.00, "sim_displacement_cm[gtta]": 2.65, "contact_ratio_pct[dvq]": 100.0,
                                "quality_index[dvq]": 4.56},
    "DVQ-VAE [paper, HO-3D]": {"penetration_volume_cm3[dvq]": 5.36, "sim_displacement_cm[gtta]": 2.75, "contact_ratio_pct[dvq]": 99.5,
                               "quality_index[dvq]": 3.54, "entropy_pooled": 2.80, "cluster_size_pooled": 3.84},
    "DVQ-VAE-2 [paper, HO-3D]": {"penetration_volume_cm3[dvq]": 4.39, "sim_displacement_cm[gtta]": 2.33, "contact_ratio_pct[dvq]": 99.0,
                                 "quality_index[dvq]": 2.95, "entropy_pooled": 2.82},
}


def _rotations(n: int, seed: int) -> np.ndarray:
    import torch

    from graspkit.nn.schedule import random_rotations

    return random_rotations(n, torch.Generator().manual_seed(seed), torch.float64).numpy()


def _params_to_vertices(params: np.ndarray):
    import torch

    from graspkit.hand import HandModel

    model = HandModel(dtype=torch.float64)
    p = torch.as_tensor(params, dtype=torch.float64)
    with torch.no_grad():
        out = model.pose_grasps(p)
    return out.vertices.numpy(), out.faces.numpy(), out.keypoints.numpy()


def _unrotate(params: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Grasps of the object rotated by R (about the origin) moved back to the object's frame."""
    import torch

    from graspkit.grasp.learned.models import rotate_params
    from graspkit.hand import HandModel

    Rt = torch.as_tensor(R.T, dtype=torch.float64).expand(len(params), 3, 3)
    return rotate_params(torch.as_tensor(params, dtype=torch.float64), Rt, HandModel(dtype=torch.float64)).numpy()


def config_fields(options: str) -> dict:
    """``SampleConfig`` fields from "k=v+k=v" (each value cast to its field's type: true/false for a flag, none for
    an optional field), e.g. "rank_oversample=8+close_graded=false"."""
    from graspkit.grasp.learned.config import SampleConfig

    def cast(key: str, value: str):
        if not hasattr(SampleConfig, key):
            raise SystemExit(f"unknown SampleConfig field {key!r}")
        default = getattr(SampleConfig, key)
        if value.lower() == "none":
            return None
        if isinstance(default, bool):
            if value.lower() not in ("true", "false"):
                raise SystemExit(f"{key}={value}: use true or false")
            return value.lower() == "true"
        return float(value) if default is None else type(default)(value)

    return {k: cast(k, v) for k, v in (kv.split("=", 1) for kv in options.split("+") if kv)}


def sample_method(method: str, mesh, n: int, seed: int, up: str = "none"):
    """(params (n, 61) in the mesh's frame, seconds) of one method on one (possibly rotated) mesh."""
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    t0 = time.perf_counter()
    if method == "close":
        from graspkit.grasp.synth.api import synthesize_rounds

        res = synthesize_rounds(mesh, n, 24, 40, seed=seed)
        return (res.grasps.params if res.grasps is not None else np.zeros((0, 61))), time.perf_counter() - t0
    method, _, options = method.partition("@")  # "dvqvae2@rank_oversample=8+retrieve=0": SampleConfig fields
    name, raw = method.removesuffix("-raw"), method.endswith("-raw")
    name = name.partition("=")[2] or name  # "new=runs/x/model.safetensors": weights not (yet) shipped, under a label
    res = sample_grasps(mesh, SampleConfig(n=n, model=name, refine=not raw, up=up, seed=seed, **config_fields(options)))
    return res.grasps.params, time.perf_counter() - t0


def time_method(method: str, mesh) -> float:
    """Median seconds of three 20-grasp calls after a warm-up (model loading not counted)."""
    sample_method(method, mesh, 20, 99)
    return statistics.median(sample_method(method, mesh, 20, 100 + k)[1] for k in range(3))


def run_job(job: tuple) -> dict:
    """One (method, object): sample under rotations, evaluate every grasp in the object's frame."""
    import torch
    import trimesh

    torch.set_num_threads(int(os.environ.get("GRASPKIT_BENCH_THREADS", "1")))
    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.metrics.diversity import kmeans_diversity
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    method, path, per_object, n_rot, seed, cache, close_n, do_time = job
    mesh = load_closed_mesh(path, units="auto").mesh  # as graspkit sample reads it: a scan's holes closed
    t0 = time.perf_counter()
    rows_params, rotated_params = [], []
    if method == "close":
        p, secs = sample_method("close", mesh, close_n, seed)
        rows_params.append(p)
        rotated_params.append(p)
        sample_secs = secs
    else:
        Rs = _rotations(n_rot, seed) if n_rot else np.eye(3)[None]  # --rotations 0: the object as its file gives it
        k = per_object // max(n_rot, 1)
        sample_secs = 0.0
        for i, R in enumerate(Rs):
            rot = trimesh.Trimesh(np.asarray(mesh.vertices) @ R.T, np.asarray(mesh.faces), process=False)
            p, secs = sample_method(method, rot, k, seed + i)
            sample_secs += secs
            rotated_params.append(p)
            rows_params.append(_unrotate(p, R))
    params = np.concatenate(rows_params)
    cfg = EvalConfig(volume_protocols=("dvq", "exact"), cache_dir=cache)
    obj = prepare_object(mesh, cfg)
    hv, hf, kp = _params_to_vertices(params)
    recs = [evaluate_hand(hv[i], hf, obj, cfg) for i in range(len(params))]
    out = {"method": method, "object": path.stem, "n": len(recs), "sample_seconds": sample_secs, "eval_seconds": time.perf_counter() - t0 - sample_secs}
    from graspkit.metrics.heldout import BROAD_CLASSES, broad_annotations

    if len(params):  # what each grasp is (graspkit.grasp.taxonomy), from the links touching the object
        from graspkit.geometry.solid import Solid
        from graspkit.grasp.taxonomy import label_grasps, touching_links, type_counts
        from graspkit.hand.asset import load_bundled_asset

        touching = touching_links(hv, Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces)), load_bundled_asset().weights)
        out["types"] = type_counts(label_grasps(touching, kp))
    if len(params) and any(path.stem in names for names in BROAD_CLASSES.values()):  # grasps a person would not make
        from graspkit.grasp.patterns import unnatural_patterns

        found = unnatural_patterns(hv, kp, mesh, broad_annotations(path.stem))
        out["patterns_pct"] = {k: 100.0 * float(v.mean()) for k, v in found.items()}

    def mean(key, scale=1.0):
        a = np.array([r[key] for r in recs if key in r], dtype=np.float64)
        a = a[np.isfinite(a)]
        return float(a.mean() * scale) if len(a) else None

    out["penetration_volume_cm3[dvq]"] = mean("penetration_volume_cm3[dvq]")
    out["penetration_volume_cm3[exact]"] = mean("penetration_volume_cm3[exact]")
    out["penetration_depth_mm[exact]"] = mean("penetration_depth_cm[exact]", 10)
    out["sim_displacement_cm[gtta]"] = mean("sim_displacement_cm[gtta]")
    out["quality_index[dvq]"] = mean("quality_index[dvq-volume+gtta-sim]")
    out["contact_ratio_pct[dvq]"] = 100.0 * float(np.mean([r.get("contact[dvq]", False) for r in recs])) if recs else None
    out["contact_ratio_pct[gtta]"] = 100.0 * float(np.mean([r["contact[gtta]"] for r in recs])) if recs else None
    out["hold_rate_pct[strict]"] = 100.0 * float(np.mean([r["holds[strict]"] for r in recs])) if recs else None
    d = kmeans_diversity(params, "params61", seed=0)
    out["entropy_object"] = d.entropy if d else None
    out["cluster_size_object"] = d.cluster_size if d else None
    out["rotated_params"] = np.concatenate(rotated_params).tolist()
    if do_time and method != "close":
        out["seconds_per_20"] = time_method(method, mesh)
    return out


def run_up_job(job: tuple) -> dict:
    import torch

    torch.set_num_threads(int(os.environ.get("GRASPKIT_BENCH_THREADS", "1")))
    from graspkit.geometry.meshio import load_mesh
    from graspkit.grasp.types import from_below

    method, path, n, seed = job
    mesh = load_mesh(path, units="auto").require_mesh()
    out = {"method": method, "object": path.stem}
    for up in ("z", "none"):
        p, _ = sample_method(method, mesh, n, seed, up=up)
        hv, _, _ = _params_to_vertices(p)
        out[f"from_below_pct[up={up}]"] = 100.0 * float(from_below(hv, np.asarray(mesh.vertices), "z", 0.15).mean())
    return out


def upright(path: Path) -> bool:
    from graspkit.geometry.meshio import load_mesh

    ext = load_mesh(path, units="auto").require_mesh().extents
    return bool(ext[2] >= 0.7 * max(ext[0], ext[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("objects", nargs="*")
    ap.add_argument("--set", default="", help="ycb, broad or ycb,broad: the YCB objects and/or the broad held-out set of unseen kinds "
                    "(graspkit.metrics.heldout, built into the cache folder; broad:scans+plates: those classes), summarised per class "
                    "beside the whole.")
    ap.add_argument("--per-object", type=int, default=100)
    ap.add_argument("--rotations", type=int, default=10, help="Random object rotations (0: the object as its file gives it).")
    ap.add_argument("--methods", default=DEFAULT_METHODS)
    ap.add_argument("--close-per-object", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-time", action="store_true", help="Skip the timing runs.")
    ap.add_argument("--time-objects", type=int, default=3, help="Time the methods on the first this many objects.")
    ap.add_argument("--no-up", action="store_true", help="Skip the pick-up (up=z) measure.")
    ap.add_argument("--up-per-object", type=int, default=20, help="Grasps per upright object for the pick-up measure.")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("-o", "--output", type=Path)
    ap.add_argument("--card", action="store_true", help="Write each shipped model's numbers into its model card (graspkit/assets/models): "
                    "'benchmark_100_per_object' at 100 or more per object, 'benchmark' otherwise.")
    args = ap.parse_args()
    import concurrent.futures
    import multiprocessing
    import tempfile

    from graspkit.metrics.diversity import kmeans_diversity

    if args.rotations and args.per_object % args.rotations:
        ap.error("--per-object must be a multiple of --rotations")
    cache = args.cache_dir or str(Path(tempfile.gettempdir()) / "graspkit-bench-sample")
    classes: dict[Path, str] = {}
    if args.set:
        from bench_synth import DEFAULT as YCB

        from graspkit.metrics.heldout import write_broad_set

        objects = []
        for name in args.set.split(","):
            if name == "ycb":
                found = sorted(Path(YCB).glob("*.obj"))
                classes.update({q: "ycb" for q in found})
            elif name.partition(":")[0] == "broad":  # broad:scans,plates: those classes only
                only = set(name.partition(":")[2].split("+")) - {""}
                found = [q for cls, paths in write_broad_set(Path(cache) / "broad_set").items() if not only or cls in only for q in paths]
                classes.update({q: q.parent.name for q in found})
                messy = Path(YCB).parent / "messy" / "mustard_textured_seams.obj"  # the real scan joins the scans
                if messy.is_file() and (not only or "scans" in only):
                    found.append(messy)
                    classes[messy] = "scans"
            else:
                ap.error(f"--set {name!r}: use ycb, broad or both")
            objects += found
    else:
        objects = _objects(args.objects)
    methods = [m for m in args.methods.split(",") if m]
    timed = {p for p in objects[: args.time_objects]}
    jobs = [(m, p, args.per_object, args.rotations, args.seed, cache, args.close_per_object, not args.no_time and p in timed) for m in methods for p in objects]
    rows = []
    wall0 = time.perf_counter()
    # each worker's torch threads: the cores shared out (one worker: both cores, as a user's process has them)
    os.environ["GRASPKIT_BENCH_THREADS"] = str(max(1, (os.cpu_count() or 1) // args.workers))
    with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for r in pool.map(run_job, jobs):
            print(f"{r['method']} {r['object']}: {r['n']} grasps, Q {r['quality_index[dvq]']}, hold {r['hold_rate_pct[strict]']:.0f} %",
                  file=sys.stderr, flush=True)
            rows.append(r)
        up_rows = []
        if not args.no_up:
            ups = [p for p in objects if upright(p)]
            todo = [(m, p, args.up_per_object, args.seed) for m in methods if m != "close" and not m.endswith("-raw") for p in ups]
            up_rows = list(pool.map(run_up_job, todo))
    keys = ["penetration_volume_cm3[dvq]", "penetration_volume_cm3[exact]", "penetration_depth_mm[exact]", "sim_displacement_cm[gtta]",
            "quality_index[dvq]", "contact_ratio_pct[dvq]", "contact_ratio_pct[gtta]", "hold_rate_pct[strict]", "entropy_object", "cluster_size_object"]
    def summarise(m: str, rs: list[dict], up_rows: list[dict]) -> dict:
        n = sum(r["n"] for r in rs)
        s = {"n": n, "objects": len(rs)}
        for k in keys:  # grasp-weighted means (per-object diversity: the mean over objects)
            vals = [(r[k], r["n"]) for r in rs if r.get(k) is not None]
            if vals:
                s[k] = sum(v * w for v, w in vals) / sum(w for _, w in vals) if not k.endswith("_object") else float(np.mean([v for v, _ in vals]))
        types: dict[str, int] = {}
        for r in rs:
            for t, c in r.get("types", {}).items():
                types[t or "none"] = types.get(t or "none", 0) + c
        if types:
            s["types"] = types
            s["type_entropy_bits"] = float(-sum(c / n * np.log2(c / n) for c in types.values() if c)) if n else None
        for pattern in sorted({k for r in rs for k in r.get("patterns_pct", {})}):  # over the objects that can show it
            vals = [(r["patterns_pct"][pattern], r["n"]) for r in rs if pattern in r.get("patterns_pct", {})]
            s[f"{pattern}_pct"] = sum(v * w for v, w in vals) / sum(w for _, w in vals)
        pooled = np.concatenate([np.asarray(r["rotated_params"]) for r in rs if r["rotated_params"]]) if any(r["rotated_params"] for r in rs) else None
        d = kmeans_diversity(pooled, "params61", seed=0) if pooled is not None else None
        s["entropy_pooled"], s["cluster_size_pooled"] = (d.entropy, d.cluster_size) if d else (None, None)
        t = [r["seconds_per_20"] for r in rs if r.get("seconds_per_20") is not None]
        if t:
            s["seconds_per_20"] = float(np.mean(t))
        ur = [r for r in up_rows if r["method"] == m]
        if ur:
            s["from_below_pct[up=z]"] = float(np.mean([r["from_below_pct[up=z]"] for r in ur]))
            s["from_below_pct[up=none]"] = float(np.mean([r["from_below_pct[up=none]"] for r in ur]))
            s["upright_objects"] = [r["object"] for r in ur]
        return s

    for r in rows:
        r["class"] = classes.get(next((p for p in objects if p.stem == r["object"]), Path()), "")
    summary = {m: summarise(m, [r for r in rows if r["method"] == m], up_rows) for m in methods}
    per_class = {}
    for cls in sorted(set(classes.values())):
        stems = {p.stem for p, c in classes.items() if c == cls}
        per_class[cls] = {m: summarise(m, [r for r in rows if r["method"] == m and r["object"] in stems],
                                       [u for u in up_rows if u["object"] in stems]) for m in methods}
    if any(n.startswith("broad") for n in args.set.split(",")):  # the broad set as a whole, beside YCB
        broad = {p.stem for p, c in classes.items() if c != "ycb"}
        per_class["broad (all)"] = {m: summarise(m, [r for r in rows if r["method"] == m and r["object"] in broad],
                                                 [u for u in up_rows if u["object"] in broad]) for m in methods}
    for r in rows:
        r.pop("rotated_params")
    result = {"benchmark": "sample", "command": " ".join(["python", "benchmarks/bench_sample.py", *sys.argv[1:]]),
              "inputs": args.objects or ["../shared/objects/ycb"], "per_object": args.per_object, "rotations": args.rotations, "seed": args.seed,
              "threads": int(os.environ["GRASPKIT_BENCH_THREADS"]), "workers": args.workers, "wall_seconds": time.perf_counter() - wall0,
              "set": args.set or None, "summary": summary, "per_class": per_class, "targets": TARGETS,
              "paper": PAPER_ROWS, "objects": rows, "upright": up_rows}
    text = json.dumps(result, indent=2, default=float)
    print(text)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    if args.card:
        from graspkit.nn.weights import card_path, models_dir

        for m, s in summary.items():
            if m.endswith("-raw") or m == "close":
                continue
            cp = card_path(models_dir() / f"{m}.safetensors")
            if not cp.is_file():
                continue
            card = json.loads(cp.read_text())
            if args.per_object >= 100:  # the issue's protocol: its own entry, beside the 20-per-object one
                card["benchmark_100_per_object"] = {"command": result["command"], "file": str(args.output) if args.output else None,
                                                    "per_object": args.per_object, "rotations": args.rotations, "refined": s}
            else:
                old = card.get("benchmark") or {}
                bench = {"command": result["command"], "refined": s, "raw": summary.get(f"{m}-raw"), "targets": TARGETS}
                if bench["raw"] is None and old.get("raw") is not None:  # a run of the refined method alone keeps the raw row it did not rerun
                    bench["raw"], bench["raw_command"] = old["raw"], old.get("raw_command", old.get("command"))
                card["benchmark"] = bench
            cp.write_text(json.dumps(card, indent=2) + "\n")
    f = lambda s, k, fmt: (fmt % s[k]) if s.get(k) is not None else "-"  # noqa: E731
    print("\n| method | n | contact % [dvq] | vol cm³ [dvq] | vol cm³ [exact] | disp cm [gtta] | Q [dvq] | hold % [strict] | entropy (pooled / per object) "
          "| cluster size (pooled) | s / 20 grasps | from below % (up=z / none) |", file=sys.stderr)
    print("|---|---|---|---|---|---|---|---|---|---|---|---|", file=sys.stderr)
    for m, s in summary.items():
        print(f"| {m} | {s['n']} | {f(s, 'contact_ratio_pct[dvq]', '%.1f')} | {f(s, 'penetration_volume_cm3[dvq]', '%.2f')} | "
              f"{f(s, 'penetration_volume_cm3[exact]', '%.2f')} | {f(s, 'sim_displacement_cm[gtta]', '%.2f')} | {f(s, 'quality_index[dvq]', '%.2f')} | "
              f"{f(s, 'hold_rate_pct[strict]', '%.0f')} | {f(s, 'entropy_pooled', '%.2f')} / {f(s, 'entropy_object', '%.2f')} | "
              f"{f(s, 'cluster_size_pooled', '%.2f')} | {f(s, 'seconds_per_20', '%.2f')} | "
              f"{f(s, 'from_below_pct[up=z]', '%.0f')} / {f(s, 'from_below_pct[up=none]', '%.0f')} |", file=sys.stderr)
    if per_class:
        print("\n| class | method | objects | grasps | hold % [strict] | disp cm [gtta] | Q [dvq] | vol cm³ [exact] | contact % [dvq] | entropy "
              "| claws over rims % | fingers in cavities % | off the handle % |", file=sys.stderr)
        print("|---|---|---|---|---|---|---|---|---|---|---|---|---|", file=sys.stderr)
        for cls, by in per_class.items():
            for m, s in by.items():
                print(f"| {cls} | {m} | {s['objects']} | {s['n']} | {f(s, 'hold_rate_pct[strict]', '%.0f')} | {f(s, 'sim_displacement_cm[gtta]', '%.2f')} | "
                      f"{f(s, 'quality_index[dvq]', '%.2f')} | {f(s, 'penetration_volume_cm3[exact]', '%.2f')} | {f(s, 'contact_ratio_pct[dvq]', '%.1f')} | "
                      f"{f(s, 'entropy_pooled', '%.2f')} | {f(s, 'claw_over_rim_pct', '%.0f')} | {f(s, 'fingers_in_cavity_pct', '%.0f')} | "
                      f"{f(s, 'off_handle_pct', '%.0f')} |", file=sys.stderr)
    for name, s in PAPER_ROWS.items():
        print(f"| {name} | - | {f(s, 'contact_ratio_pct[dvq]', '%.1f')} | {f(s, 'penetration_volume_cm3[dvq]', '%.2f')} | - | "
              f"{f(s, 'sim_displacement_cm[gtta]', '%.2f')} | {f(s, 'quality_index[dvq]', '%.2f')} | - | {f(s, 'entropy_pooled', '%.2f')} / - | "
              f"{f(s, 'cluster_size_pooled', '%.2f')} | - | - |", file=sys.stderr)


if __name__ == "__main__":
    main()
