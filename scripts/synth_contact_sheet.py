"""A contact sheet of synthesized grasps: for each OBJECT.grasps.json in a folder, the grasps with the smallest
simulation displacement rendered with their object. Candidates that failed validation are labelled as such.

    python scripts/synth_contact_sheet.py GRASP_DIR OBJECT_DIR OUT.png [--per-object 2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from graspkit.geometry.meshio import load_mesh
from graspkit.hand import HandModel
from graspkit.hand.params import GraspSet
from graspkit.io.render import RenderConfig, encode_png, render_views


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("grasps", type=Path)
    ap.add_argument("objects", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--per-object", type=int, default=2)
    args = ap.parse_args()
    model = HandModel(dtype=torch.float64)
    rows = []
    for f in sorted(args.grasps.glob("*.grasps.json")):
        name = f.name[: -len(".grasps.json")]
        gs = GraspSet.load(f)
        if not len(gs):
            continue
        obj = load_mesh(args.objects / f"{name}.obj").require_mesh()
        disp = gs.metrics.get("sim_displacement_cm[gtta]", np.full(len(gs), np.nan))
        order = np.argsort(np.where(np.isfinite(disp), disp, np.inf))[: args.per_object]
        p = torch.as_tensor(gs.params)
        with torch.no_grad():
            out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
        for i in order:
            img = Image.fromarray(render_views([obj, model.to_trimesh(out, int(i))], RenderConfig(size=220, azimuths=(30.0, 150.0, 270.0))))
            acc = gs.metrics.get("accepted", np.ones(len(gs)))[i] == 1
            label = (f"{name} #{i} {gs.grasp_type[i]}  disp {disp[i]:.1f} cm  vol {gs.metrics['penetration_volume_cm3[exact]'][i]:.2f} cm3  "
                     f"{'ACCEPTED' if acc else 'rejected'}")
            ImageDraw.Draw(img).text((6, 6), label, fill=(0, 0, 0))
            rows.append(np.asarray(img))
    sheet = np.concatenate(rows, axis=0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(encode_png(sheet))
    print(f"{args.out}: {len(rows)} grasps")


if __name__ == "__main__":
    main()
