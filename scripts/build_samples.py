"""Write the bundled sample assets into samples/: mug.obj, toy.obj and hand_proxy.ply (deterministic).

    python scripts/build_samples.py [--out samples]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from graspkit.meshio import save_mesh
from graspkit.samples import make_hand_proxy, make_mug, make_toy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "samples")
    args = ap.parse_args()
    for name, fn in (("mug.obj", make_mug), ("toy.obj", make_toy), ("hand_proxy.ply", make_hand_proxy)):
        mesh = fn()
        save_mesh(mesh, args.out / name)
        print(f"{args.out / name}: {len(mesh.vertices)} vertices, watertight={mesh.is_watertight}")


if __name__ == "__main__":
    main()
