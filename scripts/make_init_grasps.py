"""Write initial hand placements (graspkit.grasp.synth.init) for every mesh of a folder: OUT/NAME.init.json.

    python scripts/make_init_grasps.py ../shared/objects/ycb OUT --per-object 20 --seed 0

These are synthesis starting points (palm facing the hull, canonical pose), not optimised grasps; they give
`graspkit eval` a folder of grasps to measure (commands/eval-folder.sh).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from graspkit.geometry.meshio import load_mesh
from graspkit.grasp.synth.init import InitConfig, initial_placements
from graspkit.hand import HandModel
from graspkit.io.provenance import write_sidecar


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("objects", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--per-object", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    model = HandModel(dtype=torch.float64)
    for i, path in enumerate(sorted(args.objects.glob("*.obj"))):
        rng = np.random.default_rng([args.seed, i])
        gs = initial_placements(load_mesh(path).require_mesh(), model, args.per_object, rng, InitConfig())
        out = gs.save(args.out / f"{path.stem}.init.json")
        write_sidecar(out, [path], config=InitConfig(), seed=args.seed)
        print(f"{out}: {len(gs)} placements")


if __name__ == "__main__":
    main()
