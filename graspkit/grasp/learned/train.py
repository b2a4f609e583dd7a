"""train
=====

Training of the learned grasp samplers (``graspkit train grasp``): seeded, deterministic, resumable.

Stage 1 trains the VQ-VAE (or the CVAE) on the training objects' grasps, stage 2 (DVQ-VAE only) the PixelCNN prior on
the codebook indices of the training grasps under ``prior_rotations`` random rotations each. Batches are made of
chunks of at most ``grasps_per_object`` grasps of one object under one random rotation of object and hands together,
so an object is encoded once per chunk (the object encoders are most of the cost); every training grasp is seen once
per epoch. Validation runs on the held-out objects (``GraspData.split``) under fixed rotations after every epoch.

A run folder holds ``checkpoint.pt`` (weights, optimiser, generator state, epoch, config and history; written
atomically after every epoch; loaded with ``weights_only=True``; rerunning with other ``prior_*`` options once stage 1
is done trains the prior again from its initial weights, as a fresh run with those options would), ``log.csv`` (one row per epoch and split) and, once
done, ``model.safetensors`` with ``model.card.json`` (``graspkit.nn.weights``).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from graspkit.errors import InputError
from graspkit.grasp.learned.models import GraspModelConfig, LossWeights, ObjectBatch, build_model, grasp_losses, rotate_params
from graspkit.nn.schedule import lr_at, random_rotations
from graspkit.nn.training import log_rows, restore_rng, rng_state, save_atomic

log = logging.getLogger("graspkit")


@dataclass
class TrainConfig:
    """A training run (saved in the checkpoint and the model card)."""

    model: GraspModelConfig = field(default_factory=GraspModelConfig)
    weights: LossWeights = field(default_factory=LossWeights)
    #: Stage 1 epochs (each training grasp once per epoch).
    epochs: int = 14
    #: Grasps per batch, and at most this many of one object (under one rotation) in a batch.
    batch: int = 64
    grasps_per_object: int = 4
    #: Adam learning rate, cosine-decayed to ``lr * lr_final`` over the run.
    lr: float = 1e-3
    lr_final: float = 0.01
    #: KL weight warm-up (CVAE): the share of the steps over which it rises linearly from 0.
    kl_warmup: float = 0.2
    #: Contact and penetration terms: the share of the steps over which they rise linearly from 0.
    contact_warmup: float = 0.3
    #: Stage 2 (prior): epochs, rotations per training grasp, batch, learning rate.
    prior_epochs: int = 40
    prior_rotations: int = 4
    prior_batch: int = 256
    prior_lr: float = 3e-4
    #: Seed of the weights, the batches and the rotations.
    seed: int = 0
    #: Torch threads (0: torch's default).
    threads: int = 0

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        d = dict(d)
        return cls(model=GraspModelConfig(**d.pop("model")), weights=LossWeights(**d.pop("weights")), **d)


def _chunks(data, rows: np.ndarray, per_object: int, rng: np.random.Generator | None) -> list[np.ndarray]:
    """Rows grouped by object in chunks of at most ``per_object`` (shuffled within and across objects with rng)."""
    by_obj: dict[int, list[int]] = {}
    for r in rows:
        by_obj.setdefault(int(data.obj[r]), []).append(int(r))
    chunks = []
    for o in sorted(by_obj):
        rs = np.asarray(by_obj[o])
        if rng is not None:
            rs = rs[rng.permutation(len(rs))]
        chunks += [rs[i:i + per_object] for i in range(0, len(rs), per_object)]
    if rng is not None:
        chunks = [chunks[i] for i in rng.permutation(len(chunks))]
    return chunks


def _batches(chunks: list[np.ndarray], batch: int) -> list[list[np.ndarray]]:
    out, cur, n = [], [], 0
    for c in chunks:
        cur.append(c)
        n += len(c)
        if n >= batch:
            out.append(cur)
            cur, n = [], 0
    if cur:
        out.append(cur)
    return out


def check_device(device: str) -> torch.device:
    """The torch device a ``--device`` string names, or InputError when this machine has none such: ``cpu``, ``cuda``
    or ``cuda:N`` (needs a CUDA build of torch and a GPU)."""
    try:
        dev = torch.device(device)
    except RuntimeError as exc:
        raise InputError(f"--device {device!r}: not a device ({exc}); use cpu, cuda or cuda:N") from exc
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError(f"--device {device}: this torch ({torch.__version__}) sees no CUDA GPU; install a CUDA build of torch on a "
                             "machine with one, or use --device cpu")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise InputError(f"--device {device}: this machine has {torch.cuda.device_count()} CUDA device(s), numbered from 0")
    elif dev.type != "cpu":
        raise InputError(f"--device {device}: training runs on cpu or cuda")
    return dev


def make_batch(data, chunks: list[np.ndarray], R: torch.Tensor, hand, need_hier: bool):
    """(ObjectBatch of the chunks' objects rotated by R (C, 3, 3), obj_of (B,), params (B, 61), hand vertices
    (B, V, 3), contact (B, N)) for a list of C chunks, on the hand's device (the rotations are drawn on the CPU, so a
    run draws the same ones on any device)."""
    dev = hand.v_template.device
    rows = np.concatenate(chunks)
    obj_of = torch.as_tensor(np.repeat(np.arange(len(chunks)), [len(c) for c in chunks]))
    ob = ObjectBatch.from_clouds([data.objects[int(data.obj[c[0]])] for c in chunks], R, need_hier).to(dev)
    obj_of, R = obj_of.to(dev), R.to(dev)
    p = rotate_params(torch.as_tensor(data.params[rows]).to(dev), R[obj_of], hand)
    with torch.no_grad():
        gv = hand.pose_grasps(p).vertices
    return ob, obj_of, p, gv, torch.as_tensor(data.contact[rows]).to(dev)


@torch.no_grad()
def validate(model, data, cfg: TrainConfig, hand, rows: np.ndarray, seed: int = 1234) -> dict:
    """Mean loss terms (and codebook usage) over ``rows`` under fixed rotations, model in eval mode."""
    model.eval()
    g = torch.Generator().manual_seed(seed)
    need_hier = cfg.model.kind == "dvqvae2"
    sums: dict[str, float] = {}
    n = 0
    used = [set() for _ in range(6)]
    for chunks in _batches(_chunks(data, rows, cfg.grasps_per_object, None), cfg.batch):
        R = random_rotations(len(chunks), g)
        ob, obj_of, p, gv, contact = make_batch(data, chunks, R, hand, need_hier)
        out, extra = model(ob, gv, obj_of)
        terms = grasp_losses(model, out, extra, p, gv, ob, obj_of, contact, cfg.weights)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + float(v) * len(p)
        if "indices" in extra:
            for part in range(6):
                used[part] |= set(extra["indices"][:, part].tolist())
        n += len(p)
    model.train()
    res = {k: v / max(n, 1) for k, v in sums.items()}
    if cfg.model.kind != "cvae":
        res.update({f"codes_used_{i}": len(u) for i, u in enumerate(used)})
    return res


def _prior_set(model, data, cfg: TrainConfig, hand, rows: np.ndarray, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(obj_index (M,), part indices (M, 6)) of ``rows`` under ``prior_rotations`` random rotations each."""
    model.eval()
    g = torch.Generator().manual_seed(seed)
    oi, pi = [], []
    with torch.no_grad():
        for _ in range(cfg.prior_rotations):
            for chunks in _batches(_chunks(data, rows, cfg.grasps_per_object, None), cfg.batch):
                R = random_rotations(len(chunks), g)
                ob, obj_of, p, gv, _ = make_batch(data, chunks, R, hand, cfg.model.kind == "dvqvae2")
                oi.append(model.encode_object(ob)["obj_index"][obj_of])
                pi.append(torch.stack([q.indices for q in model.encode_hand(gv)], 1))
    model.train()
    return torch.cat(oi), torch.cat(pi)


def train_grasp(data, cfg: TrainConfig, run_dir: str | Path, progress=None, resume: bool = True, device: str | torch.device = "cpu") -> dict:
    """Train (or resume) a sampler in ``run_dir``; returns the history (per-epoch train/val terms, seconds).

    ``progress(stage, done, total, terms)`` is called after every step (the CLI's progress bar). ``device``: where the
    model and its batches live (``check_device``); the batches' rotations and order are drawn on the CPU, so a run
    sees the same data on any device, but only a CPU run is bitwise reproducible (GPU kernels sum in other orders).
    A checkpoint is not tied to a device: a run may resume on another one.
    """
    from graspkit.hand import HandModel

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    ckpt_path = run_dir / "checkpoint.pt"
    torch.manual_seed(cfg.seed)
    hand = HandModel(dtype=torch.float32)
    model = build_model(cfg.model, hand).to(device)  # moves the hand layer too (``_HandOwner._apply``)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    state = {"epoch": 0, "prior_epoch": 0, "history": [], "seconds": 0.0, "prior_best": None}
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    pgen = torch.Generator().manual_seed(cfg.seed + 3)  # the prior stage's own: it starts the same however stage 1 ended
    prior_opt = torch.optim.Adam(model.prior.parameters(), lr=cfg.prior_lr) if hasattr(model, "prior") else None
    if resume and ckpt_path.is_file():
        ck = torch.load(ckpt_path, weights_only=True, map_location="cpu")  # the optimiser's state follows its parameters' device
        want = json.loads(json.dumps(asdict(cfg)))
        have = ck["config"]
        prior_keys = [k for k in want if k.startswith("prior_")]
        same_stage1 = {k: v for k, v in have.items() if k not in prior_keys} == {k: v for k, v in want.items() if k not in prior_keys}
        state = json.loads(ck["state"])
        restart_prior = same_stage1 and have != want and state["epoch"] >= cfg.epochs
        if have != want and not restart_prior:
            raise InputError(f"{ckpt_path}: a checkpoint of another configuration; use another run folder or the same options "
                             "(only the prior's options may change, once the first stage is done)")
        fresh_prior = {k: v.clone() for k, v in model.prior.state_dict().items()} if restart_prior else None
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        rng = restore_rng(ck, gen)
        if restart_prior:  # as a fresh run with these options would: the prior's initial weights, its own generator
            model.prior.load_state_dict(fresh_prior)
            state["prior_epoch"] = 0
            state["seconds"] = state.get("vae_seconds", max(r["seconds"] for r in state["history"] if r["stage"] == "vae"))
            state["history"] = [r for r in state["history"] if r["stage"] != "prior"]
            log.info("restarting the prior of %s with new options", run_dir)
        else:
            if prior_opt is not None and ck.get("prior_opt"):
                prior_opt.load_state_dict(ck["prior_opt"])
            if ck.get("prior_gen") is not None:
                pgen.set_state(ck["prior_gen"])
        log.info("resumed %s at epoch %d", run_dir, state["epoch"])

    def save():
        save_atomic({"model": model.state_dict(), "opt": opt.state_dict(), "prior_opt": prior_opt.state_dict() if prior_opt else None,
                      "config": json.loads(json.dumps(asdict(cfg))), "state": json.dumps(state), **rng_state(rng, gen),
                      "prior_gen": pgen.get_state()}, ckpt_path)
        log_rows(run_dir / "log.csv", state["history"])

    train_rows, val_rows = data.grasp_rows("train"), data.grasp_rows("val")
    if len(train_rows) == 0:
        raise InputError("no training grasps: every object of the dataset is in the validation split")
    need_hier = cfg.model.kind == "dvqvae2"
    steps_per_epoch = len(_batches(_chunks(data, train_rows, cfg.grasps_per_object, None), cfg.batch))
    total = cfg.epochs * steps_per_epoch
    while state["epoch"] < cfg.epochs:
        t0 = time.perf_counter()
        model.train()
        sums: dict[str, float] = {}
        n = 0
        batches = _batches(_chunks(data, train_rows, cfg.grasps_per_object, rng), cfg.batch)
        for b, chunks in enumerate(batches):
            step = state["epoch"] * steps_per_epoch + b
            lr = lr_at(step, total, cfg.lr, cfg.lr_final)
            for grp in opt.param_groups:
                grp["lr"] = lr
            R = random_rotations(len(chunks), gen)
            ob, obj_of, p, gv, contact = make_batch(data, chunks, R, hand, need_hier)
            out, extra = model(ob, gv, obj_of)
            kl_scale = min(1.0, step / max(cfg.kl_warmup * total, 1))
            c_scale = min(1.0, step / max(cfg.contact_warmup * total, 1))
            terms = grasp_losses(model, out, extra, p, gv, ob, obj_of, contact, cfg.weights, kl_scale, c_scale)
            opt.zero_grad(set_to_none=True)
            terms["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach()) * len(p)
            if "perplexity" in extra:
                for i, v in enumerate(extra["perplexity"].tolist()):
                    sums[f"perplexity_{i}"] = sums.get(f"perplexity_{i}", 0.0) + v * len(p)
            n += len(p)
            if progress:
                progress("train", step + 1, total, {k: float(v.detach()) for k, v in terms.items()})
        secs = time.perf_counter() - t0
        state["seconds"] += secs
        state["epoch"] += 1
        row = {"stage": "vae", "epoch": state["epoch"], "split": "train", "seconds": round(state["seconds"], 1), **{k: v / n for k, v in sums.items()}}
        if hasattr(model, "vq_parts"):
            row["restarts"] = int(sum(int(vq.restarts) for vq in model.vq_parts))
        vrow = {"stage": "vae", "epoch": state["epoch"], "split": "val", "seconds": round(state["seconds"], 1),
                **(validate(model, data, cfg, hand, val_rows) if len(val_rows) else {})}
        state["history"] += [row, vrow]
        log.info("epoch %d/%d: train loss %.3f, val loss %.3f (%.0f s)", state["epoch"], cfg.epochs, row["loss"], vrow.get("loss", float("nan")), secs)
        save()
    state.setdefault("vae_seconds", state["seconds"])
    if prior_opt is not None and state["prior_epoch"] < cfg.prior_epochs:
        t0 = time.perf_counter()
        oi, pi = _prior_set(model, data, cfg, hand, train_rows, cfg.seed + 1)
        voi, vpi = _prior_set(model, data, cfg, hand, val_rows, cfg.seed + 2) if len(val_rows) else (None, None)
        state["seconds"] += time.perf_counter() - t0
        while state["prior_epoch"] < cfg.prior_epochs:
            t0 = time.perf_counter()
            perm = torch.randperm(len(oi), generator=pgen)
            tot, m = 0.0, 0
            for lo in range(0, len(perm), cfg.prior_batch):
                idx = perm[lo:lo + cfg.prior_batch].to(oi.device)
                step = state["prior_epoch"] * math.ceil(len(oi) / cfg.prior_batch) + lo // cfg.prior_batch
                steps = cfg.prior_epochs * math.ceil(len(oi) / cfg.prior_batch)
                for grp in prior_opt.param_groups:
                    grp["lr"] = lr_at(step, steps, cfg.prior_lr, cfg.lr_final)
                loss = model.prior_loss(oi[idx], pi[idx])
                prior_opt.zero_grad(set_to_none=True)
                loss.backward()
                prior_opt.step()
                tot += float(loss.detach()) * len(idx)
                m += len(idx)
                if progress:
                    progress("prior", step + 1, steps, {"prior_ce": float(loss.detach())})
            state["prior_epoch"] += 1
            state["seconds"] += time.perf_counter() - t0
            row = {"stage": "prior", "epoch": state["prior_epoch"], "split": "train", "seconds": round(state["seconds"], 1), "prior_ce": tot / m}
            vrow = {"stage": "prior", "epoch": state["prior_epoch"], "split": "val", "seconds": round(state["seconds"], 1)}
            if voi is not None:
                model.prior.eval()
                with torch.no_grad():
                    vrow["prior_ce"] = float(model.prior_loss(voi, vpi))
                model.prior.train()
            state["history"] += [row, vrow]
            save()
    save()
    return state


def grasp_model_card(net, cfg: TrainConfig, data, data_folder, state: dict, command: str, device) -> dict:
    """The model card of a trained grasp sampler: the data (folder, hash, split), the command that reproduces it, the
    seed, epochs, training time, the machine, the final validation losses and the config."""
    from graspkit import __version__
    from graspkit.nn.training import machine, plain_config

    hist = state["history"]
    val = [r for r in hist if r["split"] == "val" and r["stage"] == "vae"]
    pval = [r for r in hist if r["split"] == "val" and r["stage"] == "prior"]
    return {
        "model": cfg.model.kind, "graspkit_version": __version__, "parameters": int(sum(p.numel() for p in net.parameters())),
        "data": {"folder": str(data_folder), "sha256": data.data_hash, "grasps": int(len(data.params)), "objects": len(data.objects),
                 "train_grasps": int(len(data.grasp_rows("train"))), "val_grasps": int(len(data.grasp_rows("val"))),
                 "val_objects": int((data.split == "val").sum()), "split": "by object: sha256('split:' + recipe_id) < 10 %",
                 "recipe": "graspkit synth-dataset (graspkit.grasp.synth.objects.training_recipes); YCB objects never used"},
        "command": command,
        "seed": cfg.seed, "epochs": cfg.epochs, "prior_epochs": cfg.prior_epochs, "training_seconds": round(state["seconds"], 1),
        "machine": machine(device, cfg.threads),
        "validation": {"final": val[-1] if val else None, "prior_final": pval[-1] if pval else None},
        "config": plain_config(cfg),
    }
