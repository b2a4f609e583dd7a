"""A side-by-side sheet of deformation methods on held-back pairs of a synth-deform dataset (objects never trained on):
per pair, the hand on the rest object, then the FEM ground truth and each method's result coloured by displacement
(white 0, red >= 1 cm), all seen from the hand's approach with the hand removed. Pairs are taken round-robin over the
held-back objects, in stored order (no selection by any metric).

    python scripts/deform_compare_sheet.py data/deform docs/img/deform/heldout_compare.png [--pairs 6] [--methods uformer,graph]
        [--methods cond=runs/x/model.safetensors,uformer] [--split all]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import trimesh
from PIL import Image, ImageDraw

from graspkit.deform.api import deform_object
from graspkit.deform.dataset import deformed_vertices
from graspkit.deform.evaluate import heldout_pairs, method_config, pair_config
from graspkit.geometry.meshio import write_bytes_atomic
from graspkit.hand import load_hand_model
from graspkit.io.render import RenderConfig, encode_png, render_views


def _colours(rest: np.ndarray, moved: np.ndarray) -> np.ndarray:
    t = np.clip(np.linalg.norm(moved - rest, axis=1) / 0.01, 0, 1)[:, None]
    rgb = ((1 - t) * np.array([0.92, 0.92, 0.92]) + t * np.array([0.85, 0.1, 0.1])) * 255
    return np.concatenate([rgb.astype(np.uint8), np.full((len(t), 1), 255, np.uint8)], axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--pairs", type=int, default=6)
    ap.add_argument("--methods", default="uformer,graph", help="method names, or LABEL=WEIGHTS.safetensors for a model of one's own")
    ap.add_argument("--model", default="uformer", help="the weights of method uformer")
    ap.add_argument("--split", default="heldout", choices=("heldout", "all"))
    ap.add_argument("--size", type=int, default=220)
    args = ap.parse_args()
    methods = [m for m in args.methods.split(",") if m]
    configs = {}
    for spec in methods:
        label, c = method_config(spec)
        configs[label] = replace(c, model=args.model) if spec == "uformer" else c
    model = load_hand_model("bundled", dtype=torch.float64)
    rows = []
    for sh, k in heldout_pairs(args.dataset, args.pairs, args.split):
        with torch.no_grad():
            out = model.pose_grasps(sh["params"][k : k + 1])
        hv, hf = out.vertices[0].numpy(), out.faces.numpy()
        rest_v, faces = sh["rest"].astype(np.float64), sh["faces"].astype(np.int64)
        hand, rest = trimesh.Trimesh(hv, hf, process=False), trimesh.Trimesh(rest_v, faces, process=False)
        results = {"FEM (ground truth)": deformed_vertices(sh)[k]}
        for label, c in configs.items():
            results[label] = deform_object(rest_v, faces, hv, hf, pair_config(c, sh, k)).vertices
        d = hand.vertices.mean(0) - rest.vertices.mean(0)
        az = float(np.degrees(np.arctan2(d[1], d[0])))
        el = float(np.clip(np.degrees(np.arctan2(d[2], np.linalg.norm(d[:2]))), -60, 60))
        cfg = RenderConfig(size=args.size, azimuths=(az,), elevation=el)
        tiles = [render_views([rest, hand], RenderConfig(size=args.size, azimuths=(az + 90.0,), elevation=20.0))]
        labels = [f"object {int(sh['object_index'])} pair {int(sh['pair'][k])}: hand on rest"]
        for name, x in results.items():
            err = np.linalg.norm(x - results["FEM (ground truth)"], axis=1).mean() * 1000
            tiles.append(render_views([trimesh.Trimesh(x, faces, process=False)], cfg, [_colours(rest_v, x)]))
            labels.append(name if name.startswith("FEM") else f"{name}: {err:.2f} mm mean to FEM")
        row = []
        for tile, label in zip(tiles, labels):
            img = Image.fromarray(tile)
            ImageDraw.Draw(img).text((4, 4), label, fill=(0, 0, 0))
            row.append(np.asarray(img))
        rows.append(np.concatenate(row, axis=1))
    write_bytes_atomic(args.out, encode_png(np.concatenate(rows, axis=0)))
    print(f"{args.out}: {len(rows)} pairs x {len(methods) + 2} columns")


if __name__ == "__main__":
    main()
