"""Throughput of asset folders: ``graspkit sample``, ``deform`` and ``eval`` over folders at ``--jobs 1`` and ``2``,
and ``sample`` with ``--executor ray`` on a local Ray cluster of 1 and 2 workers. Each command is a fresh process as
a user runs it; the variants are interleaved run by run (``--repeat``), so a change in the machine's state falls on
all of them alike. Prints JSON and a table: wall seconds (median), assets per minute, speed-up against ``--jobs 1``,
the peak resident memory of the largest process (the command or one of its workers), and the amortized cost of one
more mug-sized asset at ``--jobs 2``.

    python benchmarks/bench_batch.py [--repeat 2] [--no-ray] [--oversubscribed] [-o OUT.json]

The folders: ``sample``: the sample mug, the ten YCB objects, the messy scan and eight more copies of them (20
assets); ``deform``: ten copies of the sample toy pressed by ``samples/hand.ply``; ``eval``: ten grasp files of four
grasps each on the sample mug (both simulations). ``--oversubscribed`` adds ``--jobs 2 --threads CORES`` (every
worker one thread per core, what ``--jobs`` did before the run owned its threads).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GRASPKIT_SHARED", ROOT.parent / "shared"))
GRASPKIT = str(Path(sys.executable).with_name("graspkit"))

#: Measures the peak resident memory of a command and its waited-for workers (RUSAGE_CHILDREN: the largest one), KiB.
PEAK = ("import resource, subprocess, sys, json; rc = subprocess.run(sys.argv[1:]).returncode; "
        "print(json.dumps({'rc': rc, 'peak_kib': resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))")


def folders(tmp: Path) -> dict[str, Path]:
    """The benchmark's input folders (see the module docstring)."""
    out = {}
    mixed = tmp / "mixed"
    mixed.mkdir()
    sources = [ROOT / "samples" / "mug.obj", *sorted((SHARED / "objects" / "ycb").glob("*.obj")), *sorted((SHARED / "objects" / "messy").glob("*.obj"))]
    for i in range(20):
        src = sources[i % len(sources)]
        shutil.copy(src, mixed / f"{i:02d}_{src.stem}.obj")
    out["sample"] = mixed
    mugs = tmp / "mugs"
    mugs.mkdir()
    for i in range(10):
        shutil.copy(ROOT / "samples" / "mug.obj", mugs / f"mug{i}.obj")
    out["mugs"] = mugs
    toys = tmp / "toys"
    toys.mkdir()
    for i in range(10):
        shutil.copy(ROOT / "samples" / "toy.obj", toys / f"toy{i}.obj")
    out["deform"] = toys
    grasps = tmp / "grasps"
    subprocess.run([GRASPKIT, "sample", str(ROOT / "samples" / "mug.obj"), "-n", "4", "-o", str(tmp / "g"), "-q"], check=True)
    grasps.mkdir()
    for i in range(10):
        shutil.copy(tmp / "g" / "mug.grasps.json", grasps / f"mug{i}.grasps.json")
    out["eval"] = grasps
    return out


def run(argv: list[str]) -> tuple[float, int]:
    """(wall seconds, peak KiB) of one command."""
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", PEAK, *argv], capture_output=True, text=True)
    wall = time.perf_counter() - t
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    if res["rc"] != 0:
        raise SystemExit(f"failed ({res['rc']}): {' '.join(argv)}\n{proc.stderr[-2000:]}")
    return wall, res["peak_kib"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=2, help="Runs of each variant, interleaved.")
    ap.add_argument("--no-ray", action="store_true", help="Leave out the Ray executor.")
    ap.add_argument("--oversubscribed", action="store_true", help="Also --jobs 2 --threads CORES (the thrash, for comparison).")
    ap.add_argument("-o", "--out", type=Path, help="Write the JSON here too.")
    args = ap.parse_args()
    from graspkit.run.threads import available_cores

    cores = available_cores()
    tmp = Path(tempfile.mkdtemp(prefix="graspkit-bench-batch-"))
    f = folders(tmp)
    mug = str(ROOT / "samples" / "mug.obj")
    cmds = {  # name -> (folder key, argv without -o, variant's extra arguments)
        "sample": ("sample", ["sample", str(f["sample"]), "-n", "20"]),
        "sample_mugs": ("mugs", ["sample", str(f["mugs"]), "-n", "20"]),
        "sample_one_mug": (None, ["sample", mug, "-n", "20"]),
        "deform": ("deform", ["deform", str(f["deform"]), str(ROOT / "samples" / "hand.ply")]),
        "deform_one_toy": (None, ["deform", str(ROOT / "samples" / "toy.obj"), str(ROOT / "samples" / "hand.ply")]),
        "eval": ("eval", ["eval", str(f["eval"]), "--object", mug]),
    }
    variants = {"jobs1": ["--jobs", "1"], "jobs2": ["--jobs", "2"]}
    runs = [(c, v) for c in ("sample", "sample_mugs", "deform", "eval") for v in variants] + [("sample_one_mug", "jobs1"), ("deform_one_toy", "jobs1")]
    if not args.no_ray:
        variants |= {"ray1": ["--executor", "ray", "--jobs", "1"], "ray2": ["--executor", "ray", "--jobs", "2"]}
        runs += [("sample", "ray1"), ("sample", "ray2")]
    once = []  # slow comparisons, in the first round only
    if args.oversubscribed:
        variants["jobs2_threads_all"] = ["--jobs", "2", "--threads", str(cores)]
        once += [("sample_mugs", "jobs2_threads_all")]
    rows: dict[tuple[str, str], list[tuple[float, int]]] = {}
    for r in range(args.repeat):
        for name, var in runs + (once if r == 0 else []):
            out = tmp / "out" / f"{name}_{var}_{r}"
            rows.setdefault((name, var), []).append(run([GRASPKIT, *cmds[name][1], *variants[var], "-o", str(out), "-q"]))
    n_assets = {"sample": 20, "sample_mugs": 10, "deform": 10, "eval": 10, "sample_one_mug": 1, "deform_one_toy": 1}
    res = {"cores": cores, "repeat": args.repeat, "commands": {k: " ".join(v[1]) for k, v in cmds.items()}, "variants": variants, "runs": []}
    for (name, var), vals in rows.items():
        wall = statistics.median(v[0] for v in vals)
        res["runs"].append({"command": name, "variant": var, "assets": n_assets[name], "wall_s": round(wall, 2), "walls_s": [round(v[0], 2) for v in vals],
                            "assets_per_min": round(60 * n_assets[name] / wall, 1), "peak_mib": round(max(v[1] for v in vals) / 1024, 0)})
    by = {(x["command"], x["variant"]): x for x in res["runs"]}
    for x in res["runs"]:
        base = by.get((x["command"], "jobs1"))
        x["speedup"] = round(base["wall_s"] / x["wall_s"], 2) if base else None
    res["amortized_s"] = {
        "sample_mug_jobs2": round((by[("sample_mugs", "jobs2")]["wall_s"] - by[("sample_one_mug", "jobs1")]["wall_s"]) / 9, 3),
        "deform_toy_jobs2": round((by[("deform", "jobs2")]["wall_s"] - by[("deform_one_toy", "jobs1")]["wall_s"]) / 9, 3),
    }
    text = json.dumps(res, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    print("\n| command | variant | assets | wall s (median) | assets / min | speed-up vs --jobs 1 | peak MiB (largest process) |", file=sys.stderr)
    print("|---|---|---|---|---|---|---|", file=sys.stderr)
    for x in res["runs"]:
        print(f"| {x['command']} | {x['variant']} | {x['assets']} | {x['wall_s']} | {x['assets_per_min']} | {x['speedup'] or '-'} | {x['peak_mib']:.0f} |",
              file=sys.stderr)
    print(f"\namortized s per asset at --jobs 2: {res['amortized_s']}", file=sys.stderr)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
