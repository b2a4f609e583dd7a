"""Build the bundled hand asset from anny (optional dependency: pip install 'graspkit[anny]').

    python scripts/build_hand_asset.py [--out graspkit/assets/hand/graspkit_hand_v1.npz] [--samples 512] [--seed 0]

The first run lets anny build its cache (about 3 minutes; ANNY_CACHE_DIR chooses where), later runs take seconds.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from graspkit.hand.asset import BUNDLED_NAME
from graspkit.hand.build import build_hand_asset

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=ROOT / "graspkit" / "assets" / "hand" / BUNDLED_NAME)
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO)
    asset = build_hand_asset(n_samples=args.samples, seed=args.seed)
    asset.save(args.out)
    print(f"{args.out}: {len(asset.v_template)} vertices, {len(asset.contact_prior)} contact-prior vertices, "
          f"explained variance {asset.meta['shape_space']['explained_variance_10']:.4f}, {args.out.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
