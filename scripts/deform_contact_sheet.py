"""A contact sheet of synth-deform pairs: per pair, the hand on the rest object and the FEM result coloured by
displacement (white 0, red >= 1 cm), seen from the hand's approach.

    python scripts/deform_contact_sheet.py data/deform docs/img/deform/pairs.png [--pairs 8]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import trimesh

from graspkit.deform.dataset import deformed_vertices, read_shards
from graspkit.geometry.meshio import write_bytes_atomic
from graspkit.hand import load_hand_model
from graspkit.io.render import RenderConfig, encode_png, render_views


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--pairs", type=int, default=8)
    args = ap.parse_args()
    model = load_hand_model("bundled", dtype=torch.float64)
    shards = [sh for sh in read_shards(args.dataset, arrays=True) if len(sh["pair"])]
    step = max(1, len(shards) // args.pairs)
    rows = []
    for sh in shards[::step][: args.pairs]:
        k = 0
        p = torch.as_tensor(sh["params"][k : k + 1])
        with torch.no_grad():
            out = model(betas=p[:, :10], global_orient=p[:, 10:13], hand_pose=p[:, 13:58], transl=p[:, 58:61])
        hand = trimesh.Trimesh(out.vertices[0].numpy(), out.faces.numpy(), process=False)
        rest = trimesh.Trimesh(sh["rest"], sh["faces"], process=False)
        dv = deformed_vertices(sh)[k]
        moved = np.linalg.norm(dv - sh["rest"], axis=1)
        t = np.clip(moved / 0.01, 0, 1)[:, None]
        rgb = ((1 - t) * np.array([0.92, 0.92, 0.92]) + t * np.array([0.85, 0.1, 0.1])) * 255
        colors = np.concatenate([rgb.astype(np.uint8), np.full((len(t), 1), 255, np.uint8)], axis=1)
        # look along the approach: the camera sits on the hand's side of the object
        d = hand.vertices.mean(0) - rest.vertices.mean(0)
        az = float(np.degrees(np.arctan2(d[1], d[0])))
        el = float(np.clip(np.degrees(np.arctan2(d[2], np.linalg.norm(d[:2]))), -60, 60))
        a = render_views([rest, hand], RenderConfig(size=240, azimuths=(az + 90.0,), elevation=20.0))  # from the side
        b = render_views([trimesh.Trimesh(dv, sh["faces"], process=False)], RenderConfig(size=240, azimuths=(az,), elevation=el), [colors])
        rows.append(np.concatenate([a, b], axis=1))
    half = (len(rows) + 1) // 2
    left, right = rows[:half], rows[half:]
    while len(right) < len(left):
        right.append(np.full_like(left[0], 255))
    sheet = np.concatenate([np.concatenate([x, y], axis=1) for x, y in zip(left, right)], axis=0)
    write_bytes_atomic(args.out, encode_png(sheet))
    print(f"{args.out}: {len(rows)} pairs")


if __name__ == "__main__":
    main()
