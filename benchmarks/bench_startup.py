"""Start-up of the CLI: CPU seconds (user + system, of the process and its children) of ``graspkit --help`` and of
each subcommand's ``--help``, each run ``--repeat`` times in a fresh interpreter, and of ``python -c pass`` for
reference. Prints JSON and a table (min and median: this machine's timings are noisy, the minimum is the cost).

    python benchmarks/bench_startup.py [--repeat 7] [--out docs/results/startup.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cpu_seconds(argv: list[str]) -> float:
    """CPU seconds (user + system) of one run of ``argv``, its output discarded."""
    before = os.times()
    subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    after = os.times()
    return (after.children_user - before.children_user) + (after.children_system - before.children_system)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from graspkit.cli.main import COMMANDS

    cases = {"python -c pass": [sys.executable, "-c", "pass"], "graspkit --help": [sys.executable, "-m", "graspkit", "--help"]}
    for name in COMMANDS:
        cases[f"graspkit {name} --help"] = [sys.executable, "-m", "graspkit", name, "--help"]
    cases["graspkit train grasp --help"] = [sys.executable, "-m", "graspkit", "train", "grasp", "--help"]
    rows = {}
    for label, argv in cases.items():
        t = [cpu_seconds(argv) for _ in range(args.repeat)]
        rows[label] = {"min_cpu_s": round(min(t), 3), "median_cpu_s": round(statistics.median(t), 3), "max_cpu_s": round(max(t), 3)}
    result = {"repeat": args.repeat, "runs": rows}
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    print("\n| command | min CPU s | median CPU s | max CPU s |\n|---|---|---|---|")
    for label, r in rows.items():
        print(f"| `{label}` | {r['min_cpu_s']:.2f} | {r['median_cpu_s']:.2f} | {r['max_cpu_s']:.2f} |")


if __name__ == "__main__":
    main()
