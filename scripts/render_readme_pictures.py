"""Render the README's pictures of the sample press into docs/img/ (deterministic inputs; needs OSMesa).

    python scripts/render_readme_pictures.py

toy_with_hand.png: the toy and the sample hand; toy_contact.png: the contact depth on the toy; toy_deform.png: rest,
FEM, Deformation Graph and ARAP results side by side, coloured by displacement (white 0, red >= 1 cm), seen from the
hand's side with the hand hidden.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from graspkit.deform.api import DeformConfig, deform_object
from graspkit.geometry.contact import quantify_contact
from graspkit.geometry.meshio import write_bytes_atomic
from graspkit.geometry.solid import vertex_normals
from graspkit.io.render import RenderConfig, encode_png, render_views

ROOT = Path(__file__).resolve().parents[1]


def _ramp(values: np.ndarray, full: float) -> np.ndarray:
    """(V, 4) uint8: white at 0 to red at ``full``."""
    t = np.clip(values / full, 0, 1)[:, None]
    rgb = (1 - t) * np.array([0.92, 0.92, 0.92]) + t * np.array([0.85, 0.1, 0.1])
    return np.concatenate([(rgb * 255).astype(np.uint8), np.full((len(t), 1), 255, np.uint8)], axis=1)


def main() -> None:
    toy = trimesh.load(ROOT / "samples" / "toy.obj", process=False)
    hand = trimesh.load(ROOT / "samples" / "hand.ply", process=False)
    out = ROOT / "docs" / "img"
    both = render_views([toy, hand], RenderConfig(size=320, azimuths=(240.0, 300.0)))
    write_bytes_atomic(out / "toy_with_hand.png", encode_png(both))
    res = quantify_contact(toy.vertices, vertex_normals(toy.vertices, toy.faces), hand.vertices, hand.faces,
                           vertex_normals(hand.vertices, hand.faces))
    depth = np.where(res.penetrated, res.depth, 0.0)
    write_bytes_atomic(out / "toy_contact.png", encode_png(render_views([toy], RenderConfig(size=320, azimuths=(270.0,)), [_ramp(depth, 0.01)])))
    tiles = [render_views([toy], RenderConfig(size=300, azimuths=(270.0,)), [_ramp(np.zeros(len(toy.vertices)), 0.01)])]
    for method in ("fem", "graph", "arap"):
        d = deform_object(np.asarray(toy.vertices), np.asarray(toy.faces), np.asarray(hand.vertices), np.asarray(hand.faces), DeformConfig(method=method))
        moved = np.linalg.norm(d.vertices - toy.vertices, axis=1)
        tiles.append(render_views([trimesh.Trimesh(d.vertices, toy.faces, process=False)], RenderConfig(size=300, azimuths=(270.0,)), [_ramp(moved, 0.01)]))
    write_bytes_atomic(out / "toy_deform.png", encode_png(np.concatenate(tiles, axis=1)))
    print(f"wrote {out}/toy_with_hand.png, toy_contact.png, toy_deform.png")


if __name__ == "__main__":
    main()
