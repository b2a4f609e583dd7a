"""Pictures of a grasp's motion (``export --animate``): its first, middle and last frame, side by side, for each
(object, grasp file, grasp index) given; ``--soft``: the object deforms under each frame's hand (``export --soft``).

    python benchmarks/motion_frames.py samples/mug.obj GRASPS.json 0 -o docs/img/export/motion_mug.png
    python benchmarks/motion_frames.py samples/toy.obj samples/hand_press.json 0 --soft -o docs/img/export/motion_toy.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("object", type=Path)
    ap.add_argument("grasps", type=Path)
    ap.add_argument("index", type=int)
    ap.add_argument("--soft", action="store_true")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--azimuth", type=float, default=30.0)
    ap.add_argument("--size", type=int, default=320)
    ap.add_argument("-o", "--output", type=Path, required=True)
    a = ap.parse_args()
    import torch
    import trimesh
    from contact_sheet import _label

    from graspkit.deform.api import soft_frames
    from graspkit.geometry.meshio import load_closed_mesh, load_mesh
    from graspkit.grasp.motion import MotionConfig, reach_and_close
    from graspkit.hand import hand_for_grasps
    from graspkit.hand.params import GraspSet
    from graspkit.io.render import RenderConfig, encode_png, render_views

    gs = GraspSet.load(a.grasps)
    model = hand_for_grasps(gs.hand_model, "bundled", a.grasps, dtype=torch.float64)
    obj = load_mesh(a.object).require_mesh()
    m = reach_and_close(model, gs.params[a.index], load_closed_mesh(a.object).mesh, MotionConfig(frames=a.frames))
    shapes = soft_frames(model, m, obj) if a.soft else None
    with torch.no_grad():
        hv = model.pose_grasps(torch.as_tensor(m.frames)).vertices.numpy()
    tiles = []
    for t in (0, (a.frames - 1) // 2, a.frames - 1):
        o = trimesh.Trimesh(shapes[t], obj.faces, process=False) if shapes is not None else obj
        tile = render_views([o, trimesh.Trimesh(hv[t], model.faces.numpy(), process=False)], RenderConfig(size=a.size, azimuths=(a.azimuth,)))
        tiles.append(_label(tile, f"{a.object.stem} grasp {a.index}: frame {t + 1}/{a.frames}, {m.depth_mm[t]:.1f} mm deep"))
    a.output.parent.mkdir(parents=True, exist_ok=True)
    a.output.write_bytes(encode_png(np.concatenate(tiles, axis=1)))
    print(f"{a.output}: frames 1, {(a.frames - 1) // 2 + 1}, {a.frames}; deepest {m.depth_mm.max():.2f} mm (the grasp: {m.depth_mm[-1]:.2f} mm)")


if __name__ == "__main__":
    main()
