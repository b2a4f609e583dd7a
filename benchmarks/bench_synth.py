"""Grasp synthesis on a set of objects (default: the ten YCB evaluation objects): quality of the validated grasps
and throughput, against the synthesis issue's targets. Prints JSON and a table.

    python benchmarks/bench_synth.py [OBJECT_OR_DIR ...] [--per-object 20] [--batch 24] [--max-rounds 6] [--workers 1]
        [-o OUT.json] [--grasps-dir DIR] [--no-reevaluate] [--card DATASET/dataset_card.json]

Per object, ``graspkit.grasp.synth.api.synthesize_rounds`` runs rounds of ``--batch`` candidates (seeds seed, seed + 1,
...) until ``--per-object`` grasps are validated or ``--max-rounds`` is spent (``graspkit synth -n BATCH --want
PER_OBJECT``); the metrics are those of the first ``--per-object`` validated grasps. Those are written to
``--grasps-dir`` and read back through the evaluator (``graspkit.metrics.evaluate``, what ``graspkit eval`` runs: every hand
rebuilt from the file, the strict test run in full), which gives the hold rate of the synthesized grasps. "Raw" rates
are over every candidate made (a candidate turned down before the physics test counts as not holding): the yield.
The YCB objects are evaluation only: nothing here trains or tunes on them.
Run it with nothing else on the CPU: timings are this machine's, of the synthesis alone (the re-evaluation after it is
not counted). ``--workers N`` spreads the objects over N processes of one thread each (the machine's throughput:
validated grasps over wall-clock time; per core: over the summed seconds of the objects).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT.parent / "shared" / "objects" / "ycb"

#: The issue's targets for the synthesized grasps (the first ``--per-object`` validated grasps of each object); the
#: hold rate is the evaluator's verdict on the written grasps (``reevaluate``). The raw hold rate (over every candidate
#: made) is the synthesizer's yield, reported beside the throughput, not a target.
TARGETS = {"penetration_volume_cm3[exact]": 1.0, "penetration_depth_mm[exact]": 3.0, "sim_displacement_cm[gtta]": 1.0,
           "hold_rate_pct[strict]": 60.0, "contact_ratio_pct[gtta]": 100.0, "entropy[params61]": 2.8, "validated_per_hour": 1000.0}


def _objects(args: list[str]) -> list[Path]:
    paths = [Path(a) for a in args] or [DEFAULT]
    out = []
    for p in paths:
        out += sorted(p.glob("*.obj")) if p.is_dir() else [p]
    return out


def run_object(path: Path, per_object: int, batch: int, max_rounds: int, seed: int, cache_dir: str, grasps_dir: Path | None = None) -> dict:
    from graspkit.geometry.meshio import load_mesh
    from graspkit.grasp.synth.api import synthesize_rounds
    from graspkit.metrics.diversity import kmeans_diversity

    mesh = load_mesh(path, units="auto").require_mesh()
    t0 = time.perf_counter()
    res = synthesize_rounds(mesh, per_object, batch, max_rounds, seed=seed, cache_dir=cache_dir)
    seconds = time.perf_counter() - t0
    cand, reasons = res.n_candidates, res.reject_reasons
    h = res.all_grasps.metrics["holds[strict]"] if res.all_grasps is not None else np.zeros(0)
    simulated, held = int(np.isfinite(h).sum()), int((h == 1).sum())
    n_acc = res.n_validated  # every validated grasp; the first per_object (res.grasps) are measured
    row = {"object": path.stem, "candidates": cand, "rounds": res.rounds, "simulated": simulated, "validated": n_acc, "seconds": seconds,
           "raw_hold_rate_pct[strict]": 100.0 * held / cand if cand else float("nan"),
           "hold_rate_of_simulated_pct[strict]": 100.0 * held / simulated if simulated else float("nan"), "reject_reasons": reasons}
    g = res.grasps
    if g is not None:
        m, types = g.metrics, g.grasp_type
        row.update({
            "n_metrics": len(g),
            "penetration_volume_cm3[exact]": float(np.mean(m["penetration_volume_cm3[exact]"])),
            "penetration_depth_mm[exact]": float(np.mean(m["penetration_depth_cm[exact]"]) * 10),
            "sim_displacement_cm[gtta]": float(np.nanmean(m["sim_displacement_cm[gtta]"])),
            "contact_ratio_pct[gtta]": float(100 * np.mean(m["contact[gtta]"])),
            "hold_rate_pct[strict]": float(100 * np.mean(m["holds[strict]"] == 1)),
            "grasp_types": {t: types.count(t) for t in sorted(set(types))},
        })
        d = kmeans_diversity(g.params, "params61", seed=0)
        row["entropy[params61]"] = d.entropy if d else None
        if grasps_dir is not None:
            grasps_dir.mkdir(parents=True, exist_ok=True)
            g.save(grasps_dir / f"{path.stem}.grasps.json")
    return row


def reevaluate(path: Path, grasps_file: Path, cache_dir: str) -> dict:
    """The evaluator's metrics (``graspkit.metrics.evaluate``, what ``graspkit eval`` runs) of the grasps written to
    ``grasps_file`` for the object at ``path``: the written file read back and every hand rebuilt from it, so the
    verdicts are those a user's ``graspkit eval`` gets, not the synthesizer's own. Returns rates in % and means."""
    import torch

    from graspkit.geometry.meshio import load_mesh
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    t0 = time.perf_counter()
    cfg = EvalConfig(volume_protocols=("exact",), cache_dir=cache_dir)
    obj = prepare_object(load_mesh(path, units="auto").require_mesh(), cfg)
    gs = GraspSet.load(grasps_file)
    model = HandModel(dtype=torch.float64)
    p = torch.as_tensor(gs.params, dtype=torch.float64)
    with torch.no_grad():
        out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    recs = [evaluate_hand(out.vertices[i].numpy(), out.faces.numpy(), obj, cfg) for i in range(len(gs))]
    mean = lambda k, scale=1.0: float(np.nanmean([r[k] for r in recs]) * scale)  # noqa: E731
    return {"object": path.stem, "n": len(recs), "hold_rate_pct[strict]": 100.0 * float(np.mean([r["holds[strict]"] for r in recs])),
            "penetration_volume_cm3[exact]": mean("penetration_volume_cm3[exact]"), "penetration_depth_mm[exact]": mean("penetration_depth_cm[exact]", 10),
            "sim_displacement_cm[gtta]": mean("sim_displacement_cm[gtta]"),
            "contact_ratio_pct[gtta]": 100.0 * float(np.mean([r["contact[gtta]"] for r in recs])),
            "seconds": time.perf_counter() - t0}


def card_evaluation(result: dict, command: str) -> dict:
    """The dataset card's ``evaluation`` entry of a benchmark result: the targets and what was measured."""
    s = result["summary"]
    r = s.get("reevaluated", {})
    measured = {k: r.get(k, s.get(k)) for k in TARGETS if k != "validated_per_hour"}
    measured["entropy[params61]"] = s.get("entropy[params61]")
    measured["validated_per_hour"] = s["machine_validated_per_hour"]
    return {"benchmark": "benchmarks/bench_synth.py", "command": command, "inputs": result["inputs"], "evaluation_only": "the YCB objects are never trained on",
            "per_object": result["per_object"], "objects_with_enough": s["objects_with_enough"], "n_objects": s["objects"],
            "targets": TARGETS, "measured": measured,
            "throughput": {k: s[k] for k in ("machine_validated_per_hour", "machine_candidates_per_hour", "validated_per_hour", "candidates_per_hour")},
            "yield_pct[strict]": s["raw_hold_rate_pct[strict]"], "hold_rate_reevaluated_n": r.get("n"),
            "per_object_rows": [{k: o.get(k) for k in ("object", "validated", "candidates", "rounds", "raw_hold_rate_pct[strict]")} for o in result["objects"]]}


def write_card_evaluation(card_path: Path, result: dict, command: str) -> None:
    """Put ``card_evaluation`` into an existing dataset card (``graspkit synth-dataset`` keeps it when it rewrites)."""
    from graspkit.geometry.meshio import write_bytes_atomic

    card = json.loads(card_path.read_text())
    card["evaluation"] = card_evaluation(result, command)
    write_bytes_atomic(card_path, (json.dumps(card, indent=2) + "\n").encode())


def _reevaluate_one(job: tuple) -> dict:
    import torch

    torch.set_num_threads(1)
    return reevaluate(*job)


def _run_one(job: tuple) -> dict:
    import torch

    torch.set_num_threads(1)
    return run_object(*job)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("objects", nargs="*")
    ap.add_argument("--per-object", type=int, default=20)
    ap.add_argument("--batch", type=int, default=24)
    ap.add_argument("--max-rounds", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="Processes (one thread each) the objects are spread over.")
    ap.add_argument("--cache-dir", default=None, help="V-HACD cache (default: a folder under the system's temp dir).")
    ap.add_argument("-o", "--output", type=Path)
    ap.add_argument("--grasps-dir", type=Path, help="Write each object's measured grasps (NAME.grasps.json) here (default: a temporary folder).")
    ap.add_argument("--no-reevaluate", action="store_true", help="Skip reading the written grasps back through the evaluator.")
    ap.add_argument("--card", type=Path, help="Write the targets and the measured values into this dataset card's 'evaluation' entry.")
    args = ap.parse_args()
    if args.card and not args.card.is_file():
        ap.error(f"--card {args.card}: no such dataset card (graspkit synth-dataset writes DIR/dataset_card.json)")
    import tempfile

    import torch

    torch.set_num_threads(1)
    cache = args.cache_dir or str(Path(tempfile.gettempdir()) / "graspkit-bench-synth")
    scratch = tempfile.TemporaryDirectory(prefix="graspkit-bench-synth-grasps-")
    grasps_dir = args.grasps_dir or Path(scratch.name)
    objects = _objects(args.objects)
    jobs = [(p, args.per_object, args.batch, args.max_rounds, args.seed, cache, grasps_dir) for p in objects]
    rows = []
    wall0 = time.perf_counter()

    def report(row):
        rows.append(row)
        print(f"{row['object']}: {row['validated']} validated of {row['candidates']} in {row['seconds']:.0f} s", file=sys.stderr, flush=True)

    def run(fn, todo):
        if args.workers > 1:
            import concurrent.futures
            import multiprocessing

            with concurrent.futures.ProcessPoolExecutor(args.workers, mp_context=multiprocessing.get_context("spawn")) as pool:
                yield from pool.map(fn, todo)
        else:
            yield from map(fn, todo)

    for row in run(_run_one, jobs):
        report(row)
    wall = time.perf_counter() - wall0  # synthesis alone: the re-evaluation below is measurement, not throughput
    reeval = []
    if not args.no_reevaluate:
        todo = [(p, grasps_dir / f"{p.stem}.grasps.json", cache) for p in objects if (grasps_dir / f"{p.stem}.grasps.json").exists()]
        for r in run(_reevaluate_one, todo):
            print(f"{r['object']}: re-evaluated {r['n']}, {r['hold_rate_pct[strict]']:.0f} % hold [strict]", file=sys.stderr, flush=True)
            reeval.append(r)
    keys = ["penetration_volume_cm3[exact]", "penetration_depth_mm[exact]", "sim_displacement_cm[gtta]", "contact_ratio_pct[gtta]", "entropy[params61]"]
    summary = {k: float(np.mean([r[k] for r in rows if r.get(k) is not None])) for k in keys if any(r.get(k) is not None for r in rows)}
    cand = sum(r["candidates"] for r in rows)
    held = sum(r["raw_hold_rate_pct[strict]"] * r["candidates"] / 100 for r in rows if r["candidates"])
    secs = sum(r["seconds"] for r in rows)
    val = sum(r["validated"] for r in rows)
    summary.update({"raw_hold_rate_pct[strict]": 100 * held / cand if cand else None, "candidates": cand, "validated": val, "seconds": secs,
                    "candidates_per_hour": 3600 * cand / secs, "validated_per_hour": 3600 * val / secs,
                    "wall_seconds": wall, "workers": args.workers, "machine_validated_per_hour": 3600 * val / wall,
                    "machine_candidates_per_hour": 3600 * cand / wall,
                    "objects_with_enough": sum(r["validated"] >= args.per_object for r in rows), "objects": len(rows)})
    if reeval:  # over every re-evaluated grasp (the measured ones of each object)
        n = sum(r["n"] for r in reeval)
        summary["reevaluated"] = {"n": n, **{k: sum(r[k] * r["n"] for r in reeval) / n for k in reeval[0] if k not in ("object", "n", "seconds")}}
    command = " ".join(["python", "benchmarks/bench_synth.py", *sys.argv[1:]])
    inputs = args.objects or [str(Path("..") / DEFAULT.relative_to(ROOT.parent))]
    result = {"benchmark": "synth", "command": command, "inputs": inputs,
              "per_object": args.per_object, "batch": args.batch, "max_rounds": args.max_rounds, "seed": args.seed,
              "threads": 1, "workers": args.workers, "summary": summary, "targets": TARGETS, "objects": rows,
              "reevaluated": reeval}
    text = json.dumps(result, indent=2, default=float)
    print(text)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    if args.card:
        write_card_evaluation(args.card, result, command)
    print("\n| object | validated / candidates | raw hold % | vol cm³ | depth mm | disp gtta cm | contact % | entropy |", file=sys.stderr)
    print("|---|---|---|---|---|---|---|---|", file=sys.stderr)
    f = lambda r, k, fmt: (fmt % r[k]) if r.get(k) is not None else "-"  # noqa: E731
    for r in rows:
        print(f"| {r['object']} | {r['validated']} / {r['candidates']} | {f(r, 'raw_hold_rate_pct[strict]', '%.0f')} | "
              f"{f(r, 'penetration_volume_cm3[exact]', '%.2f')} | {f(r, 'penetration_depth_mm[exact]', '%.1f')} | "
              f"{f(r, 'sim_displacement_cm[gtta]', '%.2f')} | {f(r, 'contact_ratio_pct[gtta]', '%.0f')} | {f(r, 'entropy[params61]', '%.2f')} |",
              file=sys.stderr)
    s = summary
    print(f"| **all** | {s['validated']} / {s['candidates']} | {s['raw_hold_rate_pct[strict]']:.0f} | "
          f"{s.get('penetration_volume_cm3[exact]', float('nan')):.2f} | {s.get('penetration_depth_mm[exact]', float('nan')):.1f} | "
          f"{s.get('sim_displacement_cm[gtta]', float('nan')):.2f} | {s.get('contact_ratio_pct[gtta]', float('nan')):.0f} | "
          f"{s.get('entropy[params61]', float('nan')):.2f} |", file=sys.stderr)
    print(f"\n{s['validated_per_hour']:.0f} validated / {s['candidates_per_hour']:.0f} candidates per hour per core; "
          f"{s['machine_validated_per_hour']:.0f} / {s['machine_candidates_per_hour']:.0f} per hour on the machine "
          f"({args.workers} worker(s))", file=sys.stderr)
    if reeval:
        s = summary["reevaluated"]
        print(f"re-evaluated from the written files ({s['n']} grasps): {s['hold_rate_pct[strict]']:.0f} % hold [strict], "
              f"{s['penetration_volume_cm3[exact]']:.2f} cm³, {s['penetration_depth_mm[exact]']:.1f} mm, "
              f"{s['sim_displacement_cm[gtta]']:.2f} cm [gtta], {s['contact_ratio_pct[gtta]']:.0f} % contact", file=sys.stderr)
    scratch.cleanup()


if __name__ == "__main__":
    main()
