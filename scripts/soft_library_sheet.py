"""A sheet of the soft-object library of ``graspkit synth-deform``: the first ``--per-family`` objects of each family
of a library, as the dataset builds them (one row per family, two views each).

    python scripts/soft_library_sheet.py docs/img/deform/library2.png [--library 2] [--objects 150] [--per-family 3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from graspkit.deform.objects import build_soft_object, recipe_family, soft_recipes
from graspkit.geometry.meshio import write_bytes_atomic
from graspkit.io.render import RenderConfig, encode_png, render_views


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("out", type=Path)
    ap.add_argument("--library", type=int, default=2)
    ap.add_argument("--objects", type=int, default=150)
    ap.add_argument("--per-family", type=int, default=3)
    ap.add_argument("--size", type=int, default=160)
    args = ap.parse_args()
    recipes = soft_recipes(args.objects, 0, args.library)
    fams: dict = {}
    for r in recipes:
        fams.setdefault(recipe_family(r), []).append(r)
    rows = []
    for fam, rs in fams.items():
        tiles = []
        for r in rs[: args.per_family]:
            mesh = build_soft_object(r)
            tiles.append(render_views([mesh], RenderConfig(size=args.size, azimuths=(30.0, 120.0), elevation=25.0)))
        while len(tiles) < args.per_family:
            tiles.append(np.full_like(tiles[0], 255))
        rows.append(np.concatenate(tiles, axis=1))
        print(f"{fam}: {[round(r['size'] * 100, 1) for r in rs[: args.per_family]]} cm")
    write_bytes_atomic(args.out, encode_png(np.concatenate(rows, axis=0)))
    print(f"{args.out}: {len(rows)} families")


if __name__ == "__main__":
    main()
