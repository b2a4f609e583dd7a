"""deform_data
===========

The training set of the learned deformation, made from a ``graspkit synth-deform`` folder (``data/deform``): every
stored pair's hand is posed again from its 61 parameters (the bundled hand, float64, as the dataset built it), the
network's inputs are computed (``graspkit.deform.learned.uformer.vertex_features``: contact quantification, targets, hand
distance) and the FEM's displacement is the target. The split is the dataset's own: its held-back objects
(``split == "heldout"`` in the shards, listed in ``dataset_card.json``) are the validation set and are never trained
on. Computing the inputs takes minutes, so they are cached in ``$GRASPKIT_CACHE_DIR/learn`` under a key of the
shards' bytes and the model's geometry options.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.deform.learned.uformer import DeformInputs, DeformModelConfig
from graspkit.errors import InputError

log = logging.getLogger("graspkit")

#: Bump when what the cache holds changes.
CACHE_VERSION = 2


@dataclass
class DeformData:
    """inputs: one DeformInputs per pair (pairs of one object share its arrays of geometry); gt: (V_p, 3) float32
    metres per pair, the FEM's displacement; obj (N,) int64 object index of the dataset; split (N,) str "train" or
    "val"; pair_ids (N, 2) int64 (shard, pair); data_hash: sha256 of the shard files."""

    inputs: list
    gt: list
    obj: np.ndarray
    split: np.ndarray
    pair_ids: np.ndarray
    data_hash: str

    def rows(self, split: str) -> np.ndarray:
        return np.flatnonzero(self.split == split)


def load_deform_data(data_dir: str | Path, cfg: DeformModelConfig | None = None, max_shards: int | None = None, cache: bool = True,
                     progress=None) -> DeformData:
    """The training set of a ``synth-deform`` folder (module docstring); ``max_shards`` keeps the first shards only
    (tests, quick runs); ``progress()`` is called per shard."""
    import torch

    from graspkit.cache import cache_dir
    from graspkit.deform.dataset import read_shards
    from graspkit.deform.learned.uformer import object_geometry, vertex_features
    from graspkit.grasp.learned.data import shards_hash
    from graspkit.hand import load_hand_model

    cfg = cfg or DeformModelConfig()
    data_dir = Path(data_dir)
    paths = sorted(data_dir.glob("shard_*.npz"))[:max_shards]
    if not paths:
        raise InputError(f"{data_dir}: no shard_*.npz files; make a dataset with graspkit synth-deform {data_dir}")
    data_hash = shards_hash(data_dir)
    geo_key = {"knn": cfg.knn, "fractions": list(cfg.fractions), "anchor_fraction": cfg.anchor_fraction}
    if cfg.contact != "paper":  # the default's key is left as it was, so existing caches stay valid
        geo_key["contact"] = cfg.contact
    if cfg.condition:
        geo_key["condition"] = True
    key = hashlib.sha256(json.dumps([CACHE_VERSION, data_hash, geo_key, max_shards]).encode()).hexdigest()[:16]
    path = cache_dir("learn") / f"deform_{key}.npz"
    if cache and path.is_file():
        with np.load(path, allow_pickle=False) as z:
            return _unpack(z, data_hash)
    shards = read_shards(data_dir, arrays=True, limit=max_shards)
    model = load_hand_model("bundled", dtype=torch.float64)
    inputs, gts, obj, split, ids = [], [], [], [], []
    geos: dict = {}
    for sh in shards:
        if not len(sh["pair"]):
            continue
        o = int(sh["object_index"])
        rest, faces = sh["rest"].astype(np.float64), sh["faces"].astype(np.int64)
        if o not in geos:
            geos[o] = object_geometry(rest, faces, cfg)
        with torch.no_grad():
            out = model.pose_grasps(sh["params"])
        hvs, hf = out.vertices.numpy(), out.faces.numpy().astype(np.int64)
        for k in range(len(sh["pair"])):
            inputs.append(vertex_features(rest, faces, hvs[k], hf, cfg, geos[o], float(sh["poisson"][k]), float(sh["anchor_fraction"][k])))
            gts.append((sh["displacement_um"][k].astype(np.float64) * 1e-6).astype(np.float32))
            obj.append(o)
            split.append("val" if str(sh["split"]) == "heldout" else "train")
            ids.append((int(sh["shard"]), int(sh["pair"][k])))
        if progress:
            progress()
    data = DeformData(inputs, gts, np.asarray(obj, np.int64), np.asarray(split), np.asarray(ids, np.int64).reshape(-1, 2), data_hash)
    if cache:
        from graspkit.geometry.meshio import save_npz_atomic

        save_npz_atomic(path, _pack(data))
    return data


def merge_deform_data(parts: list[DeformData]) -> DeformData:
    """One training set of several datasets' (``load_deform_data`` each): dataset k's object indices are offset by
    k * ``MERGE_OBJECT_STRIDE`` so objects of different datasets stay apart; each keeps its own split; the hash is
    that of the datasets' hashes in order."""
    if len(parts) == 1:
        return parts[0]
    obj = np.concatenate([d.obj + k * MERGE_OBJECT_STRIDE for k, d in enumerate(parts)])
    ids = np.concatenate([d.pair_ids for d in parts])
    h = hashlib.sha256("".join(d.data_hash for d in parts).encode()).hexdigest()
    return DeformData([x for d in parts for x in d.inputs], [g for d in parts for g in d.gt], obj, np.concatenate([d.split for d in parts]), ids, h)


#: Object-index offset between the datasets of ``merge_deform_data``.
MERGE_OBJECT_STRIDE = 1_000_000


def _pack(d: DeformData) -> dict:
    out = {"obj": d.obj, "split": d.split, "pair_ids": d.pair_ids}
    done = set()
    for i, (it, g) in enumerate(zip(d.inputs, d.gt)):
        o = int(d.obj[i])
        if o not in done:
            done.add(o)
            out[f"o{o}_v"], out[f"o{o}_f"], out[f"o{o}_n"], out[f"o{o}_e"] = it.vertices, it.faces, it.normals, it.edges
            for lv, a in enumerate(it.hier["assign"]):
                out[f"o{o}_assign{lv}"] = a
            for lv, k in enumerate(it.hier["knn"]):
                out[f"o{o}_knn{lv}"] = k
        out[f"p{i}_feat"], out[f"p{i}_con"], out[f"p{i}_td"], out[f"p{i}_gt"] = it.feat, it.constrained, it.target_disp.astype(np.float32), g
        out[f"p{i}_prior"] = it.prior.astype(np.float32)
    return out


def _unpack(z, data_hash: str) -> DeformData:
    obj, split, ids = z["obj"], z["split"], z["pair_ids"]
    geo: dict = {}
    inputs, gts = [], []
    for i, o in enumerate(obj.tolist()):
        if o not in geo:
            n_lv = sum(1 for k in z.files if k.startswith(f"o{o}_knn"))
            hier = {"assign": [z[f"o{o}_assign{lv}"] for lv in range(n_lv - 1)], "knn": [z[f"o{o}_knn{lv}"] for lv in range(n_lv)]}
            hier["sizes"] = [len(k) for k in hier["knn"]]
            geo[o] = (z[f"o{o}_v"], z[f"o{o}_f"], z[f"o{o}_n"], z[f"o{o}_e"], hier)
        v, f, n, e, hier = geo[o]
        inputs.append(DeformInputs(v, f, n, z[f"p{i}_feat"], z[f"p{i}_con"], z[f"p{i}_td"].astype(np.float64), hier, e,
                                   z[f"p{i}_prior"].astype(np.float64)))
        gts.append(z[f"p{i}_gt"])
    return DeformData(inputs, gts, obj, split, ids, data_hash)


def data_summary(d: DeformData) -> dict:
    return {"pairs": len(d.inputs), "objects": len(set(d.obj.tolist())), "train_pairs": int((d.split == "train").sum()),
            "val_pairs": int((d.split == "val").sum()), "val_objects": sorted({int(o) for o in d.obj[d.split == "val"]})}


