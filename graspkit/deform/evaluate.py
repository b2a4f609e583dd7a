"""evaluate
========

The paper's Table 2 on graspkit's own ground truth: take held-back pairs of a ``synth-deform`` dataset (objects never
trained on), press the same hand into the same rest object with each method, and measure every result against the
FEM's (graspkit.metrics.deformation). "none" is the undeformed object, the floor every method must beat.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from graspkit.errors import InputError

#: Rows of the table: the FEM ground truth itself, the learned and the classical methods, no deformation.
ROWS = ("fem", "uformer", "graph", "arap", "none")
#: Methods pressed by default.
DEFAULT_METHODS = ("uformer", "graph", "arap")


def method_config(spec: str):
    """(label, DeformConfig) of a method spec: a method name, or ``LABEL=WEIGHTS.safetensors`` for a learned model
    of one's own (e.g. an ablation), pressed with method uformer."""
    from graspkit.deform.api import METHODS, DeformConfig

    if "=" in spec:
        label, path = spec.split("=", 1)
        return label, DeformConfig(method="uformer", model=path)
    if spec not in METHODS:
        raise InputError(f"unknown method {spec!r}; use {', '.join(METHODS)} or LABEL=WEIGHTS.safetensors")
    return spec, DeformConfig(method=spec)


def pair_config(cfg, shard: dict, k: int):
    """``cfg`` (a DeformConfig) for row ``k`` of a shard: a learned model is told the pair's material (Poisson ratio,
    the FEM's held share), which only a conditioned model reads (``DeformModelConfig.condition``)."""
    if cfg.method != "uformer":
        return cfg
    return replace(cfg, method_options={"poisson": float(shard["poisson"][k]), "anchor_fraction": float(shard["anchor_fraction"][k])})


@dataclass
class DeformEvalResult:
    """per_method: metric name -> mean over the pairs (None where undefined); per_pair: one dict per pair and method;
    seconds: mean seconds per press per method; pairs: (shard, pair) ids used."""

    per_method: dict
    per_pair: list
    seconds: dict
    pairs: list = field(default_factory=list)


def heldout_pairs(dataset_dir: Path, n_pairs: int, split: str = "heldout", max_shards: int | None = None) -> list[tuple[dict, int]]:
    """Up to ``n_pairs`` held-back pairs, spread round-robin over the held-back objects: (shard arrays, row) each.
    ``split="all"``: every object's pairs (for a model trained on another dataset, to which all of them are new).
    ``max_shards``: the first shards only (the same pairs from a folder that has grown since)."""
    from graspkit.deform.dataset import read_shards

    if split not in ("heldout", "all"):
        raise InputError(f"split {split!r}: use heldout or all")
    shards = [sh for sh in read_shards(Path(dataset_dir), arrays=True, limit=max_shards)
              if (split == "all" or str(sh["split"]) == "heldout") and len(sh["pair"])]
    if not shards:
        raise InputError(f"{dataset_dir}: no held-back pairs yet (graspkit synth-deform writes them; the held-back objects are "
                         "listed in dataset_card.json)")
    by_obj: dict = {}
    for sh in shards:
        by_obj.setdefault(int(sh["object_index"]), []).extend((sh, k) for k in range(len(sh["pair"])))
    queues = [by_obj[o] for o in sorted(by_obj)]
    out: list = []
    while len(out) < n_pairs and any(queues):
        for q in queues:
            if q and len(out) < n_pairs:
                out.append(q.pop(0))
    return out


def evaluate_dataset(dataset_dir: Path, n_pairs: int = 20, methods: tuple = DEFAULT_METHODS, progress=None, split: str = "heldout",
                     max_shards: int | None = None) -> DeformEvalResult:
    """The side-by-side metrics of fem (ground truth), ``methods`` (specs of ``method_config``) and "none" on
    ``n_pairs`` held-back pairs (``split="all"``: pairs of every object, ``heldout_pairs``). Learned models are loaded
    before the clock starts; ``max_shards``: the first shards only."""
    import torch

    from graspkit.deform.api import deform_object
    from graspkit.deform.dataset import deformed_vertices
    from graspkit.deform.objects import recipe_family
    from graspkit.hand import load_hand_model
    from graspkit.metrics.deformation import deformation_metrics

    model = load_hand_model("bundled", dtype=torch.float64)
    configs = dict(method_config(m) for m in methods)
    for c in configs.values():
        if c.method == "uformer":
            from graspkit.deform.learned.uformer import get_deform_model

            get_deform_model(c.model)
    methods = tuple(configs)
    per_pair, seconds, ids = [], {m: [] for m in methods}, []
    chosen = heldout_pairs(dataset_dir, n_pairs, split, max_shards)
    for sh, k in chosen:
        rest, faces = sh["rest"].astype(np.float64), sh["faces"].astype(np.int64)
        gt = deformed_vertices(sh)[k]
        with torch.no_grad():
            out = model.pose_grasps(sh["params"][k : k + 1])
        hv, hf = out.vertices[0].numpy(), out.faces.numpy()
        results = {"fem": gt, "none": rest}
        for m in methods:
            c = pair_config(configs[m], sh, k)
            t0 = time.perf_counter()
            results[m] = deform_object(rest, faces, hv, hf, c).vertices
            seconds[m].append(time.perf_counter() - t0)
        row = {"shard": int(sh["shard"]), "pair": int(sh["pair"][k]), "object": int(sh["object_index"]),
               "family": recipe_family(json.loads(str(sh["recipe"])))}
        for name in ("fem", *methods, "none"):
            row[name] = deformation_metrics(rest, faces, results[name], hv, hf, gt)
        per_pair.append(row)
        ids.append((row["shard"], row["pair"]))
        if progress:
            progress()
    names = ("fem", *methods, "none")
    per_method = {}
    for name in names:
        keys = sorted({k for r in per_pair for k in r[name]})
        agg = {}
        for key in keys:
            vals = [r[name][key] for r in per_pair if r[name].get(key) is not None]
            agg[key] = float(np.mean(vals)) if vals else None
        per_method[name] = agg
    secs = {m: float(np.mean(v)) for m, v in seconds.items() if v}
    secs["fem"] = float(np.mean([float(sh["seconds"][k]) for sh, k in chosen]))
    return DeformEvalResult(per_method, per_pair, secs, ids)


def result_json(res: DeformEvalResult) -> str:
    return json.dumps({"per_method": res.per_method, "seconds_per_press": res.seconds, "pairs": res.pairs, "per_pair": res.per_pair}, indent=2)
