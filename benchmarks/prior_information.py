"""How much the learned sampler's prior knows: the cross-entropy (nats; ln 128 = 4.85 is a uniform guess) of the
DVQ-VAE prior on each of the six part codes of held-out and training grasps, beside what other predictors of those
codes reach on the held-out ones. Measured on ``data/grasps`` split by object (never YCB). Prints JSON and a table.

    python benchmarks/prior_information.py [--model dvqvae2] [--data data/grasps] [--epochs 30] [-o OUT.json]

Rows: ``prior`` (the shipped PixelCNN: the object index and the earlier parts' codes given), ``marginal`` (each
part's code frequencies in the training grasps, add-half smoothed: no object at all), and small MLPs (256 hidden,
dropout 0.3, seeded) that predict every part's code at once from the object encoders' continuous features: the type
feature ``z_t`` (before its quantization to the prior's object index), the pose feature ``z_p`` (which the prior never
sees) and both; the best held-out epoch of ``--epochs``. The codes are those of the hands in the object's frame under
seeded random rotations (two per training grasp, one per held-out grasp), as the prior is trained on them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def code_sets(model, data, cfg, hand, rows, seed: int, rotations: int):
    """(z_t (M, T), z_p (M, P), object index (M,), part codes (M, 6)) of grasp ``rows`` under seeded rotations."""
    import torch

    from graspkit.grasp.learned.train import _batches, _chunks, make_batch
    from graspkit.nn.schedule import random_rotations

    g = torch.Generator().manual_seed(seed)
    out: list[list] = [[], [], [], []]
    with torch.no_grad():
        for _ in range(rotations):
            for chunks in _batches(_chunks(data, rows, cfg.grasps_per_object, None), cfg.batch):
                ob, obj_of, _, gv, _ = make_batch(data, chunks, random_rotations(len(chunks), g), hand, cfg.model.kind == "dvqvae2")
                e = model.encode_object(ob)
                for lst, x in zip(out, (e["z_t"][obj_of], e["z_p"][obj_of], e["obj_index"][obj_of],
                                        torch.stack([q.indices for q in model.encode_hand(gv)], 1))):
                    lst.append(x)
    return [torch.cat(x) for x in out]


def mlp_ce(x, y, xv, yv, K: int, epochs: int, seed: int) -> list[float]:
    """Per part the held-out cross-entropy (nats) of an MLP from features (M, D) to the six codes (M, 6), best epoch."""
    import torch
    import torch.nn.functional as F

    torch.manual_seed(seed)
    mu, sd = x.mean(0), x.std(0) + 1e-6
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(), torch.nn.Dropout(0.3), torch.nn.Linear(256, 6 * K))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    best = None
    for _ in range(epochs):
        net.train()
        perm = torch.randperm(len(x))
        for lo in range(0, len(x), 256):
            i = perm[lo:lo + 256]
            loss = F.cross_entropy(net((x[i] - mu) / sd).reshape(-1, K, 6), y[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            ce = F.cross_entropy(net((xv - mu) / sd).reshape(-1, K, 6), yv, reduction="none").mean(0)
        if best is None or float(ce.mean()) < float(best.mean()):
            best = ce
    return [float(v) for v in best]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="dvqvae2", help="A shipped DVQ-VAE name (dvqvae2, dvqvae) or a .safetensors path.")
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "grasps")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    import torch
    import torch.nn.functional as F

    from graspkit.grasp.learned.data import load_grasp_data
    from graspkit.grasp.learned.models import PART_CELLS, load_model
    from graspkit.grasp.learned.train import TrainConfig
    from graspkit.hand import HandModel
    from graspkit.hand.asset import PART_NAMES

    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    data = load_grasp_data(args.data)
    hand = HandModel(dtype=torch.float32)
    model, tcfg, _ = load_model(args.model, hand)
    if not hasattr(model, "prior"):
        raise SystemExit(f"{args.model}: no prior (a DVQ-VAE model is needed)")
    cfg = TrainConfig.from_dict(tcfg)
    K = cfg.model.K
    tr = code_sets(model, data, cfg, hand, data.grasp_rows("train"), args.seed + 1, 2)
    va = code_sets(model, data, cfg, hand, data.grasp_rows("val"), args.seed + 2, 1)
    rows, cols = torch.tensor([c[0] for c in PART_CELLS]), torch.tensor([c[1] for c in PART_CELLS])

    def prior_ce(s) -> list[float]:
        with torch.no_grad():
            logits = model.prior(model.prior_grid(s[2], s[3]), s[2])[:, :, rows, cols]
            return [float(v) for v in F.cross_entropy(logits, s[3], reduction="none").mean(0)]

    freq = torch.stack([torch.bincount(tr[3][:, p], minlength=K).double() + 0.5 for p in range(6)])  # (6, K)
    logq = (freq / freq.sum(1, keepdim=True)).log()
    marginal = [float(-logq[p, va[3][:, p]].mean()) for p in range(6)]
    result = {"prior (train)": prior_ce(tr), "prior": prior_ce(va), "marginal": marginal}
    for name, feats in (("mlp z_t", lambda s: s[0]), ("mlp z_p", lambda s: s[1]), ("mlp z_t + z_p", lambda s: torch.cat([s[0], s[1]], 1))):
        result[name] = mlp_ce(feats(tr), tr[3], feats(va), va[3], K, args.epochs, args.seed)
    out = {"benchmark": "prior_information", "command": " ".join(["python", "benchmarks/prior_information.py", *sys.argv[1:]]),
           "model": args.model, "data_hash": data.data_hash, "train_codes": len(tr[3]), "val_codes": len(va[3]), "uniform_nats": math.log(K),
           "parts": list(PART_NAMES), "ce_nats": {k: {"per_part": v, "mean": sum(v) / len(v)} for k, v in result.items()},
           "wall_seconds": time.perf_counter() - t0}
    if args.output:
        args.output.write_text(json.dumps(out, indent=2))
    print(json.dumps(out, indent=2))
    print(f"\n| held-out CE, nats (uniform {math.log(K):.2f}) | " + " | ".join(PART_NAMES) + " | mean |", file=sys.stderr)
    print("|---" * 8 + "|", file=sys.stderr)
    for k, v in out["ce_nats"].items():
        print(f"| {k} | " + " | ".join(f"{x:.2f}" for x in v["per_part"]) + f" | {v['mean']:.3f} |", file=sys.stderr)


if __name__ == "__main__":
    main()
