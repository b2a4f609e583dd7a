"""Wall-clock seconds of whole ``graspkit`` commands as a user runs them (a fresh process each: interpreter start,
imports, model loading, the work, the outputs written), the variants interleaved run by run so that a change in the
machine's state falls on all of them alike. Prints JSON and a table (min, median, max).

    python benchmarks/bench_command.py [--repeat 5] [--variant "LABEL=EXTRA ARGS" ...] [-o OUT.json] [-- ARGS]

ARGS default to ``sample samples/mug.obj -n 20`` (the README's first command); each ``--variant`` appends its
arguments to them (``--variant "default="`` for none). The machine's state is recorded beside the timings: the
seconds of a pure-Python loop of 10^7 additions in a function, run before and after (its speed varies by the hour:
compare variants within one run). Run it with nothing else on the CPU.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def loop_seconds() -> float:
    """Seconds of a pure-Python loop of 10^7 additions: the machine's state (its speed varies by the hour)."""
    t = time.perf_counter()
    s = 0
    for i in range(10**7):
        s += i
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="Runs of each variant.")
    ap.add_argument("--variant", action="append", default=[], help="LABEL=EXTRA ARGS appended to the command (repeatable).")
    ap.add_argument("-o", "--out", type=Path, help="Write the JSON here too.")
    ap.add_argument("args", nargs="*", help="The graspkit arguments (default: sample samples/mug.obj -n 20).")
    a = ap.parse_args()
    base = a.args or ["sample", "samples/mug.obj", "-n", "20"]
    variants = [v.split("=", 1) for v in (a.variant or ["default="])]
    exe = shutil.which("graspkit", path=str(Path(sys.executable).parent)) or "graspkit"
    before = loop_seconds()
    runs: dict[str, list[float]] = {label: [] for label, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.repeat):
            for label, extra in variants:
                out = Path(tmp) / f"{label}_{r}"
                argv = [exe, *base, *shlex.split(extra), "-o", str(out), "-q"]
                t = time.perf_counter()
                res = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True)
                dt = time.perf_counter() - t
                if res.returncode != 0:
                    sys.exit(f"{' '.join(argv)} failed ({res.returncode}): {res.stderr[-2000:]}")
                runs[label].append(dt)
    after = loop_seconds()
    summary = {label: {"args": base + shlex.split(extra), "min": min(runs[label]), "median": statistics.median(runs[label]),
                       "max": max(runs[label]), "seconds": runs[label]} for label, extra in variants}
    report = {"benchmark": "command", "command": " ".join(["python", "benchmarks/bench_command.py", *sys.argv[1:]]), "repeat": a.repeat,
              "loop_1e7_seconds": [before, after], "summary": summary}
    text = json.dumps(report, indent=2)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")
    print("\n| variant | command | min s | median s | max s |\n|---|---|---|---|---|")
    for label, s in summary.items():
        print(f"| {label} | `graspkit {' '.join(s['args'])}` | {s['min']:.2f} | {s['median']:.2f} | {s['max']:.2f} |")
    print(f"\nmachine state: the 10^7-addition loop {before:.2f} s before, {after:.2f} s after")


if __name__ == "__main__":
    main()
