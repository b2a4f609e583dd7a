"""data
====

The grasp training set of the learned samplers, made from a ``graspkit synth-dataset`` folder (``data/grasps``): the
objects are rebuilt from the recipes the shards record (``graspkit.grasp.synth.objects.build_object``; the dataset stores
no mesh), each sampled once into a point cloud with normals and its voxel hierarchy (``graspkit.geometry.voxel.point_hierarchy``),
and every validated grasp is kept with its object and its ground-truth contact map (the object points within
``contact_mm`` of the grasp's hand surface). Building the clouds takes minutes, so the result is cached in
``$GRASPKIT_CACHE_DIR/learn`` under a key of the shards' bytes and the config.

The split is by object: an object's grasps are all in training or all in validation (``split_of``: a hash of the
recipe id, so it does not move when shards are added). The YCB evaluation objects are never part of this library.

Frames: an object is centred on its bounding box (``build_object`` does it), and its grasps are in that frame; a user's
object is centred the same way before sampling and the grasps moved back after (``graspkit.grasp.learned.sampler``).
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from graspkit.errors import InputError

log = logging.getLogger("graspkit")

#: Bump when what the cache holds changes.
CACHE_VERSION = 2


@dataclass
class DataConfig:
    """How the training set is made from a grasp dataset."""

    #: Surface points per object (the contact and penetration losses' object).
    points: int = 1024
    #: The first this many of them are the encoders' input (and carry the voxel hierarchy).
    encoder_points: int = 512
    #: Ground-truth contact: object points within this distance of the hand's vertices, mm.
    contact_mm: float = 5.0
    #: Share of objects held out for validation (by a hash of their recipe id).
    val_fraction: float = 0.1
    #: Seed of the surface sampling.
    seed: int = 0
    #: Neighbours per point of each hierarchy level (the Mesh UFormer's K).
    knn: int = 16


@dataclass
class ObjectCloud:
    """One object's encoder input, metres, in its own frame (centred on its bounding box).

    points : (N, 3) float32 surface points (a uniform random order: any prefix is a uniform subsample)
    normals : (N, 3) float32 unit outward normals
    assign : [(M_l,) int64] voxel-cluster map of level l to level l + 1 (level 0: the first M_0 points, the encoders'
        input)
    knn : [(M_l, K) int64] K nearest neighbours within each level
    """

    points: np.ndarray
    normals: np.ndarray
    assign: list
    knn: list


@dataclass
class GraspData:
    """Grasps and their objects.

    params : (G, 61) float32, the 61-D layout, object frame
    obj : (G,) int64 index into ``objects``
    contact : (G, N) bool ground-truth contact map on the object's points
    objects : list of ObjectCloud
    recipe_ids : list of str, one per object
    split : (O,) str "train" or "val" per object
    data_hash : sha256 of the shard files (the model card's data hash)
    """

    params: np.ndarray
    obj: np.ndarray
    contact: np.ndarray
    objects: list
    recipe_ids: list
    split: np.ndarray
    data_hash: str

    def grasp_rows(self, split: str) -> np.ndarray:
        """(G_s,) indices of the grasps whose object is in ``split``."""
        return np.flatnonzero(self.split[self.obj] == split)


def split_of(recipe_id: str, val_fraction: float) -> str:
    """"val" for a stable share ``val_fraction`` of recipe ids, else "train"."""
    h = int(hashlib.sha256(f"split:{recipe_id}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    return "val" if h < val_fraction else "train"


def validation_recipes(data_dir: Path, limit: int | None = None, val_fraction: float = 0.1) -> list[dict]:
    """The recipes of the held-out (validation) objects of a grasp dataset that have validated grasps, in shard
    order, at most ``limit``: the objects the learned samplers' settings are chosen on (never YCB)."""
    return split_recipes(data_dir, "val", val_fraction)[:limit]


def split_recipes(data_dir: Path, split: str, val_fraction: float = 0.1) -> list[dict]:
    """The recipes of a grasp dataset's objects of one ``split`` ("train" or "val", ``split_of``) that have validated
    grasps, in shard order."""
    import json

    from graspkit.grasp.synth.dataset import read_shards

    recipes = []
    for sh in read_shards(data_dir):
        for o in json.loads(str(sh["objects"])):
            if o.get("accepted", 0) > 0 and split_of(o["recipe_id"], val_fraction) == split:
                recipes.append(o["recipe"])
    return recipes


def shards_hash(data_dir: Path) -> str:
    """sha256 over the shard files' names and bytes, in order."""
    h = hashlib.sha256()
    for p in sorted(Path(data_dir).glob("shard_*.npz")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def object_cloud(mesh, cfg: DataConfig, seed: int) -> ObjectCloud:
    """Sample a mesh's surface (area-weighted, seeded) into an ObjectCloud with its hierarchy."""
    import trimesh

    from graspkit.geometry.voxel import point_hierarchy

    pts, face = trimesh.sample.sample_surface(mesh, cfg.points, seed=seed)
    normals = np.asarray(mesh.face_normals)[face]
    hier = point_hierarchy(pts[:cfg.encoder_points], k=cfg.knn)
    return ObjectCloud(pts.astype(np.float32), normals.astype(np.float32), hier["assign"], hier["knn"])


def _build_one(args):
    recipe, cfg_dict, seed = args
    from graspkit.errors import GraspkitError
    from graspkit.grasp.synth.objects import build_object

    try:
        mesh = build_object(recipe)
    except GraspkitError as exc:
        return None, str(exc)
    return object_cloud(mesh, DataConfig(**cfg_dict), seed), None


def _pack(clouds: list[ObjectCloud]) -> dict:
    out = {"n_objects": np.array(len(clouds))}
    for i, c in enumerate(clouds):
        out[f"o{i}_points"], out[f"o{i}_normals"] = c.points, c.normals
        for lv, a in enumerate(c.assign):
            out[f"o{i}_assign{lv}"] = a
        for lv, k in enumerate(c.knn):
            out[f"o{i}_knn{lv}"] = k
    return out


def _unpack(z) -> list[ObjectCloud]:
    clouds = []
    for i in range(int(z["n_objects"])):
        assign = [z[f"o{i}_assign{lv}"] for lv in range(2)]
        knn = [z[f"o{i}_knn{lv}"] for lv in range(3)]
        clouds.append(ObjectCloud(z[f"o{i}_points"], z[f"o{i}_normals"], assign, knn))
    return clouds


def hand_contact_maps(params: np.ndarray, obj: np.ndarray, clouds: list[ObjectCloud], contact_mm: float, chunk: int = 256) -> np.ndarray:
    """(G, N) bool: object points within ``contact_mm`` of the posed hand's vertices (the GT contact map)."""
    import torch

    from graspkit.hand import HandModel

    model = HandModel(dtype=torch.float32)
    pts = torch.as_tensor(np.stack([c.points for c in clouds]))  # (O, N, 3)
    out = np.zeros((len(params), pts.shape[1]), dtype=bool)
    with torch.no_grad():
        for lo in range(0, len(params), chunk):
            p = torch.as_tensor(params[lo:lo + chunk], dtype=torch.float32)
            hv = model.pose_grasps(p).vertices
            d = torch.cdist(pts[torch.as_tensor(obj[lo:lo + chunk])], hv).min(-1).values  # (b, N) metres
            out[lo:lo + chunk] = (d < contact_mm / 1000.0).numpy()
    return out


def load_grasp_data(data_dir: str | Path, cfg: DataConfig | None = None, workers: int = 1, max_objects: int | None = None,
                    cache: bool = True) -> GraspData:
    """The training set of a ``synth-dataset`` folder (see the module docstring); ``max_objects`` keeps the first
    that many objects with grasps (for tests and quick runs)."""
    from graspkit.cache import cache_dir
    from graspkit.grasp.synth.dataset import read_shards

    cfg = cfg or DataConfig()
    data_dir = Path(data_dir)
    shards = read_shards(data_dir)
    if not shards:
        raise InputError(f"{data_dir}: no shard_*.npz files; make a dataset with graspkit synth-dataset {data_dir}")
    data_hash = shards_hash(data_dir)
    entries = {}
    for sh in shards:
        for o in json.loads(str(sh["objects"])):
            if o.get("accepted", 0) > 0:
                entries[int(o["index"])] = o
    order = sorted(entries)
    if max_objects is not None:
        order = order[:max_objects]
    key = hashlib.sha256(json.dumps([CACHE_VERSION, data_hash, asdict(cfg), max_objects]).encode()).hexdigest()[:16]
    path = cache_dir("learn") / f"grasp_objects_{key}.npz"
    if cache and path.is_file():
        with np.load(path, allow_pickle=False) as z:
            clouds = _unpack(z)
            keep = [int(i) for i in z["indices"]]
    else:
        jobs = [(entries[i]["recipe"], asdict(cfg), cfg.seed + i) for i in order]
        if workers > 1:
            from multiprocessing import get_context

            with get_context("spawn").Pool(workers) as pool:
                built = pool.map(_build_one, jobs, chunksize=8)
        else:
            built = [_build_one(j) for j in jobs]
        clouds, keep = [], []
        for i, (cloud, err) in zip(order, built):
            if cloud is None:
                log.warning("object %d could not be rebuilt (%s); its grasps are left out", i, err)
                continue
            clouds.append(cloud)
            keep.append(i)
        if cache:
            from graspkit.geometry.meshio import save_npz_atomic

            save_npz_atomic(path, {**_pack(clouds), "indices": np.array(keep, dtype=np.int64)})
    pos = {i: k for k, i in enumerate(keep)}
    params, obj = [], []
    for sh in shards:
        rows = [r for r, i in enumerate(sh["object_index"]) if int(i) in pos]
        params.append(sh["params"][rows])
        obj += [pos[int(sh["object_index"][r])] for r in rows]
    params = np.concatenate(params).astype(np.float32)
    obj = np.asarray(obj, dtype=np.int64)
    recipe_ids = [entries[i]["recipe_id"] for i in keep]
    split = np.array([split_of(r, cfg.val_fraction) for r in recipe_ids])
    contact = hand_contact_maps(params, obj, clouds, cfg.contact_mm)
    return GraspData(params, obj, contact, clouds, recipe_ids, split, data_hash)
