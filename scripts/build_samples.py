"""Write the bundled sample assets into samples/: mug.obj, toy.obj, hand.ply and hand_press.json (deterministic).

    python scripts/build_samples.py [--out samples]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from graspkit.geometry.meshio import save_mesh
from graspkit.samples import make_hand_press, make_mug, make_toy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "samples")
    args = ap.parse_args()
    grasps, hand = make_hand_press()
    for name, mesh in (("mug.obj", make_mug()), ("toy.obj", make_toy()), ("hand.ply", hand)):
        save_mesh(mesh, args.out / name)
        print(f"{args.out / name}: {len(mesh.vertices)} vertices, watertight={mesh.is_watertight}")
    grasps.save(args.out / "hand_press.json")
    print(f"{args.out / 'hand_press.json'}: the 61-D parameters of hand.ply")


if __name__ == "__main__":
    main()
