"""A contact sheet of grasps: for each object, its first few grasps (one view each, the hand and the object, labelled
with the object's name and the grasp's type, ``graspkit.grasp.taxonomy``), one row per object, written as a PNG.
For looking at what ``graspkit sample`` or ``bench_synth.py --grasps-dir DIR`` made.

    python benchmarks/contact_sheet.py OBJECT_DIR GRASPS_DIR -o docs/img/synth/ycb_grasps.png [--per-object 3] [--size 256]

GRASPS_DIR holds NAME.grasps.json for each OBJECT_DIR/NAME.obj (objects without one are left out).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("objects", type=Path)
    ap.add_argument("grasps", type=Path)
    ap.add_argument("-o", "--output", type=Path, required=True)
    ap.add_argument("--per-object", type=int, default=3)
    ap.add_argument("--size", type=int, default=256)
    args = ap.parse_args()
    import torch
    import trimesh

    from graspkit.geometry.meshio import load_mesh
    from graspkit.hand import HandModel
    from graspkit.hand.params import GraspSet
    from graspkit.io.render import RenderConfig, encode_png, render_views

    model = HandModel(dtype=torch.float64)
    rows = []
    for obj_path in sorted(args.objects.glob("*.obj")):
        gpath = args.grasps / f"{obj_path.stem}.grasps.json"
        if not gpath.exists():
            continue
        obj = load_mesh(obj_path, units="auto").require_mesh()
        gs = GraspSet.load(gpath)
        p = torch.as_tensor(gs.params[: args.per_object], dtype=torch.float64)
        with torch.no_grad():
            out = model.pose_grasps(p)
        tiles = []
        for k in range(args.per_object):
            if k < len(p):
                hand = trimesh.Trimesh(out.vertices[k].numpy(), out.faces.numpy(), process=False)
                az = (30.0 + 120.0 * k,)
                tile = render_views([obj, hand], RenderConfig(size=args.size, azimuths=az))
                tiles.append(_label(tile, f"{obj_path.stem} #{k} {gs.grasp_type[k] or '-'}"))
            else:
                tiles.append(np.full((args.size, args.size, 3), 255, dtype=np.uint8))
        rows.append(np.concatenate(tiles, axis=1))
    if not rows:
        raise SystemExit(f"no NAME.grasps.json in {args.grasps} matches an object in {args.objects}")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_bytes(encode_png(np.concatenate(rows, axis=0)))
    print(f"{args.output}: {len(rows)} objects")


def _label(tile: np.ndarray, text: str) -> np.ndarray:
    """The tile (H, W, 3) uint8 with ``text`` written in its top-left corner."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(tile)
    ImageDraw.Draw(im).text((4, 2), text, fill=(0, 0, 0))
    return np.asarray(im)


if __name__ == "__main__":
    main()
