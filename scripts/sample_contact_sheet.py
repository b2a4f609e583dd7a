"""A contact sheet of learned grasps on a folder of objects: per object, the first few grasps ``graspkit sample``
draws (the sampler's own order, no selection by any metric), each rendered from three sides with its object.

    python scripts/sample_contact_sheet.py OBJECT_DIR OUT.png [--model dvqvae2] [--per-object 3] [--no-refine] [--up z]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from graspkit.geometry.meshio import load_mesh
from graspkit.grasp.learned.config import SampleConfig
from graspkit.grasp.learned.sampler import sample_grasps
from graspkit.hand import HandModel
from graspkit.io.render import RenderConfig, encode_png, render_views


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("objects", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", default="dvqvae2")
    ap.add_argument("--per-object", type=int, default=3)
    ap.add_argument("--no-refine", action="store_true")
    ap.add_argument("--up", default="none")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    model = HandModel(dtype=torch.float64)
    rows = []
    for path in sorted(args.objects.glob("*.obj")):
        obj = load_mesh(path).require_mesh()
        res = sample_grasps(obj, SampleConfig(n=args.per_object, model=args.model, refine=not args.no_refine, up=args.up, seed=args.seed))
        p = torch.as_tensor(res.grasps.params)
        with torch.no_grad():
            out = model.pose_grasps(p)
        for i in range(len(p)):
            img = Image.fromarray(render_views([obj, model.to_trimesh(out, i)], RenderConfig(size=220, azimuths=(30.0, 150.0, 270.0))))
            ImageDraw.Draw(img).text((6, 6), f"{path.stem} #{i}  {args.model}{'' if not args.no_refine else ' (no refinement)'}", fill=(0, 0, 0))
            rows.append(np.asarray(img))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(encode_png(np.concatenate(rows, axis=0)))
    print(f"{args.out}: {len(rows)} grasps")


if __name__ == "__main__":
    main()
