"""Build the grasp library of ``graspkit sample --retrieve`` (``graspkit.grasp.learned.retrieve``) from a synth-dataset folder:
its training-split objects' surface points and validated grasps (the validation split and YCB never enter it).

    python scripts/build_grasp_library.py [--data data/grasps] [-o graspkit/assets/models/grasp_library.safetensors]
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("data/grasps"))
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "graspkit" / "assets" / "models" / "grasp_library.safetensors")
    args = ap.parse_args()
    from graspkit import __version__
    from graspkit.grasp.learned.data import load_grasp_data
    from graspkit.grasp.learned.retrieve import build_library, save_library

    t0 = time.perf_counter()
    data = load_grasp_data(args.data)
    tensors, config = build_library(data)
    card = {"model": "grasp_library", "graspkit_version": __version__,
            "data": {"folder": str(args.data), "sha256": data.data_hash, "objects": config["objects"], "grasps": config["grasps"],
                     "split": "the training split only: by object, sha256('split:' + recipe_id) >= 10 %",
                     "recipe": "graspkit synth-dataset (graspkit.grasp.synth.objects.training_recipes); YCB objects never used"},
            "command": shlex.join(["python", "scripts/build_grasp_library.py", *sys.argv[1:]]), "seed": "none (the dataset's clouds, seeded by their build)",
            "points_per_object": config["points"], "build_seconds": round(time.perf_counter() - t0, 1)}
    path = save_library(tensors, {k: v for k, v in config.items() if k != "recipe_ids"}, args.output, card)
    print(f"{path}: {config['objects']} objects, {config['grasps']} grasps, {path.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
