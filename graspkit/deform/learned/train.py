"""train_deform
============

Training of the learned deformation (``graspkit train deform``): seeded, deterministic, resumable, as
``graspkit.grasp.learned.train`` is for the grasp samplers. Each step takes ``batch`` pairs under one random rotation each
(object and hand together: the inputs' vectors and the target displacement rotate with them); every training pair is
seen once per epoch; validation runs on the held-back objects under fixed rotations after every epoch.

A run folder holds ``checkpoint.pt`` (weights, optimiser, generator state, epoch, config and history; written
atomically after every epoch; loaded with ``weights_only=True``), ``log.csv`` (one row per epoch and split) and, once
done, ``model.safetensors`` with ``model.card.json``.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from graspkit.deform.learned.uformer import DeformBatch, DeformLossWeights, DeformModelConfig, DeformNet, deform_losses
from graspkit.errors import InputError
from graspkit.nn.schedule import lr_at, random_rotations
from graspkit.nn.training import log_rows, restore_rng, rng_state, save_atomic

log = logging.getLogger("graspkit")


@dataclass
class DeformTrainConfig:
    """A training run of the deformation network (saved in the checkpoint and the model card)."""

    model: DeformModelConfig = field(default_factory=DeformModelConfig)
    weights: DeformLossWeights = field(default_factory=DeformLossWeights)
    #: Epochs (each training pair once per epoch).
    epochs: int = 8
    #: Pairs per step.
    batch: int = 4
    #: Adam learning rate, cosine-decayed to ``lr * lr_final``.
    lr: float = 1e-3
    lr_final: float = 0.02
    #: Seed of the weights, the order and the rotations.
    seed: int = 0
    #: Torch threads (0: torch's default).
    threads: int = 0

    @classmethod
    def from_dict(cls, d: dict) -> "DeformTrainConfig":
        d = dict(d)
        return cls(model=DeformModelConfig.from_dict(d.pop("model")), weights=DeformLossWeights(**d.pop("weights")), **d)


def _batch(data, rows, R, device="cpu"):
    """(DeformBatch, gt (P, 3) metres) of ``rows`` rotated by R (B, 3, 3), on ``device`` (collated on the CPU)."""
    items = [data.inputs[int(r)] for r in rows]
    b = DeformBatch.collate(items, R)
    gt = torch.cat([torch.as_tensor(data.gt[int(r)], dtype=torch.float32) @ R[i].to(torch.float32).T for i, r in enumerate(rows)])
    return b.to(device), gt.to(device)


@torch.no_grad()
def validate_deform(model, data, cfg: DeformTrainConfig, rows: np.ndarray, seed: int = 1234) -> dict:
    """Mean loss terms over ``rows`` (weighted by pairs) under fixed rotations, model in eval mode (on its device)."""
    device = next(model.parameters()).device
    model.eval()
    g = torch.Generator().manual_seed(seed)
    sums: dict = {}
    n = 0
    for lo in range(0, len(rows), cfg.batch):
        rs = rows[lo:lo + cfg.batch]
        b, gt = _batch(data, rs, random_rotations(len(rs), g), device)
        terms = deform_losses(model(b), gt, b, cfg.weights, g)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + float(v) * len(rs)
        n += len(rs)
    model.train()
    return {k: v / max(n, 1) for k, v in sums.items()}


def train_deform(data, cfg: DeformTrainConfig, run_dir: str | Path, progress=None, resume: bool = True, device: str | torch.device = "cpu") -> dict:
    """Train (or resume) the deformation network in ``run_dir``; returns the state (history, seconds, epoch).
    ``progress(done, total, terms)`` is called after every step. ``device``: as ``graspkit.grasp.learned.train.train_grasp``'s
    (the order, rotations and chamfer subsets are drawn on the CPU; only a CPU run is bitwise reproducible)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    ckpt_path = run_dir / "checkpoint.pt"
    torch.manual_seed(cfg.seed)
    model = DeformNet(cfg.model).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    state = {"epoch": 0, "history": [], "seconds": 0.0}
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    if resume and ckpt_path.is_file():
        ck = torch.load(ckpt_path, weights_only=True, map_location="cpu")
        if ck["config"] != json.loads(json.dumps(asdict(cfg))):
            raise InputError(f"{ckpt_path}: a checkpoint of another configuration; use another run folder or the same options")
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        state = json.loads(ck["state"])
        rng = restore_rng(ck, gen)
        log.info("resumed %s at epoch %d", run_dir, state["epoch"])

    def save():
        save_atomic({"model": model.state_dict(), "opt": opt.state_dict(), "config": json.loads(json.dumps(asdict(cfg))), "state": json.dumps(state),
                      **rng_state(rng, gen)}, ckpt_path)
        log_rows(run_dir / "log.csv", state["history"])

    train_rows, val_rows = data.rows("train"), data.rows("val")
    if len(train_rows) == 0:
        raise InputError("no training pairs: every object of the dataset is held back")
    steps = -(-len(train_rows) // cfg.batch)
    total = cfg.epochs * steps
    while state["epoch"] < cfg.epochs:
        t0 = time.perf_counter()
        model.train()
        perm = train_rows[rng.permutation(len(train_rows))]
        sums: dict = {}
        for s in range(steps):
            step = state["epoch"] * steps + s
            for grp in opt.param_groups:
                grp["lr"] = lr_at(step, total, cfg.lr, cfg.lr_final)
            rs = perm[s * cfg.batch:(s + 1) * cfg.batch]
            b, gt = _batch(data, rs, random_rotations(len(rs), gen), device)
            terms = deform_losses(model(b), gt, b, cfg.weights, gen)
            opt.zero_grad(set_to_none=True)
            terms["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach()) * len(rs)
            if progress:
                progress(step + 1, total, {k: float(v.detach()) for k, v in terms.items()})
        state["seconds"] += time.perf_counter() - t0
        state["epoch"] += 1
        row = {"epoch": state["epoch"], "split": "train", "seconds": round(state["seconds"], 1), **{k: v / len(train_rows) for k, v in sums.items()}}
        vrow = {"epoch": state["epoch"], "split": "val", "seconds": round(state["seconds"], 1),
                **(validate_deform(model, data, cfg, val_rows) if len(val_rows) else {})}
        state["history"] += [row, vrow]
        log.info("epoch %d/%d: train loss %.3f, val loss %.3f, val error %.3f mm", state["epoch"], cfg.epochs, row["loss"],
                 vrow.get("loss", float("nan")), vrow.get("error_mm", float("nan")))
        save()
    save()
    return state


def deform_model_card(net, cfg: DeformTrainConfig, data, parts: list, folders: list, state: dict, command: str, device) -> dict:
    """The model card of a trained deformation model: the data (folders, hash, which shards it saw, the split), the
    command that reproduces it, the seed, epochs, training time, the machine, the final validation and the config."""
    from graspkit import __version__
    from graspkit.deform.learned.data import data_summary
    from graspkit.deform.learned.uformer import n_parameters
    from graspkit.nn.training import machine, plain_config

    val = [r for r in state["history"] if r["split"] == "val"]
    return {
        "model": cfg.model.kind, "graspkit_version": __version__, "parameters": n_parameters(net),
        "data": {"folder": str(folders[0]) if len(folders) == 1 else [str(d) for d in folders], "sha256": data.data_hash, **data_summary(data),
                 # a dataset folder may grow after training (synth-deform resumes): which of its shards these weights saw
                 "shards_with_pairs": {str(d): int(len(np.unique(part.pair_ids[:, 0]))) for d, part in zip(folders, parts)},
                 "last_shard": {str(d): int(part.pair_ids[:, 0].max()) for d, part in zip(folders, parts)},
                 "split": "the dataset's held-back objects (dataset_card.json heldout_objects) are the validation set",
                 "recipe": "graspkit synth-deform (graspkit.deform.objects.soft_recipes, Neo-Hookean FEM); YCB objects never used"},
        "command": command, "seed": cfg.seed, "epochs": cfg.epochs, "training_seconds": round(state["seconds"], 1),
        "machine": machine(device, cfg.threads),
        "validation": {"final": val[-1] if val else None}, "config": plain_config(cfg),
    }
