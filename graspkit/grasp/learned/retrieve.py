"""retrieve
========

Validated grasps of the most similar training objects, moved onto a new object: candidates for the sampler's ranking
beside its learned draws (``SampleConfig.retrieve``).

Why: on held-out training-library objects a single learned draw, closed by the refinement, holds in the strict test
about 12 % of the time, where the dataset's own validated grasps closed by the same refinement hold 75 % of the time
(``benchmarks/bench_rank.py --dataset``): what the draws lack is where a grasp that holds lies, which the dataset
knows for objects like the new one. This is grasp transfer by shape retrieval, the non-parametric counterpart of the
learned sampler, not part of the paper.

* The library (``build_library``, shipped as ``graspkit/assets/models/grasp_library.safetensors`` with a card) holds,
  for every training-split object of a ``synth-dataset`` folder (never a YCB object), a uniform subsample of its
  surface points (bounding-box-centred, its grasps' frame) and its validated grasps (61-D).
* A new object is described by the extents of its surface points along their principal axes (log metres; a rotation
  does not change them); its ``k`` nearest library objects by that descriptor give their grasps.
* Each neighbour is moved onto the new object by the rotation taking its principal axes to the new object's (of the
  four sign choices that keep a rotation, the one whose moved points lie nearest the new object's surface points, mean
  distance) and the translation between their point means; its grasps move with it (``rotate_params``). No scaling:
  neighbours are alike in size by their descriptor, and the refinement's approach and closing fit the hand to the
  surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspkit.errors import ModelAssetError
from graspkit.geometry.frames import principal_axes
from graspkit.hand.params import TRANSL

LIBRARY_FORMAT = "graspkit.grasp_library"
#: Surface points kept per library object (a prefix of its uniformly ordered cloud).
LIBRARY_POINTS = 256


@dataclass
class GraspLibrary:
    """points : (O, P, 3) float32 surface points per object (a uniform subsample), metres, bounding-box-centred; offsets : (O + 1,) int64
    rows of each object's grasps in ``grasps`` (G, 61) float64; descriptors : (O, 3) log principal extents; frames :
    (O, 3, 3) principal axes (columns, largest extent first); means : (O, 3) point means, metres (the last three from
    each object's whole training cloud)."""

    points: np.ndarray
    offsets: np.ndarray
    grasps: np.ndarray
    descriptors: np.ndarray
    frames: np.ndarray
    means: np.ndarray
    #: The file it was read from and its card (None: no card beside it).
    path: Path | None = None
    card: dict | None = None


def principal(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(3,) log extents (metres) along the principal axes of (N, 3) points, largest first; (3, 3) the axes as columns;
    (3,) the mean."""
    axes, mean = principal_axes(points)
    proj = (points - mean) @ axes
    return np.log(proj.max(0) - proj.min(0) + 1e-4), axes, mean


def build_library(data, points: int = LIBRARY_POINTS) -> tuple[dict, dict]:
    """(tensors, config) of the library of a ``GraspData``'s training-split objects, for ``save_library``."""
    by_obj = [np.flatnonzero(data.obj == i) for i in range(len(data.objects))]  # each object's grasp rows
    train = [i for i in range(len(data.objects)) if data.split[i] == "train" and len(by_obj[i])]
    rows = [by_obj[i] for i in train]
    pts = np.stack([data.objects[i].points[:points] for i in train]).astype(np.float32)  # (O, P, 3)
    # the descriptors from every point of each cloud: an extent from a few hundred points falls short of the object's
    # by a varying amount (on held-out objects, 256-point descriptors held 53.8 % against 60.1 % in a first trial)
    desc, frames, means = (np.stack(x).astype(np.float32) for x in zip(*(principal(data.objects[i].points.astype(np.float64)) for i in train)))
    offsets = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
    grasps = np.concatenate([data.params[r] for r in rows]).astype(np.float32)
    return ({"points": pts.astype(np.float16), "offsets": offsets, "grasps": grasps, "descriptors": desc, "frames": frames, "means": means},
            {"objects": len(train), "grasps": int(len(grasps)), "points": points, "descriptor_points": int(len(data.objects[train[0]].points)),
             "data_hash": data.data_hash,
             "recipe_ids": [data.recipe_ids[i] for i in train]})


def save_library(tensors: dict, config: dict, path: str | Path, card: dict | None = None) -> Path:
    """Write a library (``build_library``) as safetensors, its config in the metadata, and ``card`` beside it."""
    import torch

    from graspkit.nn.weights import save_tensors

    return save_tensors({k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in tensors.items()}, config, path, card, LIBRARY_FORMAT)


_LIBRARIES: dict = {}


def load_library(spec: str = "grasp_library") -> GraspLibrary:
    """The library of a shipped name or a .safetensors path, loaded once per process."""
    from graspkit.nn.weights import read_card, read_tensors, resolve

    path = resolve(spec).resolve()
    if path not in _LIBRARIES:
        _, t, _ = read_tensors(str(path), LIBRARY_FORMAT, "grasp library")
        pts = t["points"].float().numpy()
        if pts.ndim != 3 or len(t["offsets"]) != len(pts) + 1:
            raise ModelAssetError(f"{path}: a grasp library's points and offsets do not agree; rebuild it with scripts/build_grasp_library.py")
        shape = (t[k].double().numpy() for k in ("descriptors", "frames", "means"))
        _LIBRARIES[path] = GraspLibrary(pts, t["offsets"].numpy(), t["grasps"].double().numpy(), *shape, path=path, card=read_card(path))
    return _LIBRARIES[path]


#: The sign choices of ``align``: the principal axes' signs that keep a rotation (before the handedness fix).
SIGNS = ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))


def align(src: np.ndarray, src_axes: np.ndarray, src_mean: np.ndarray, dst_axes: np.ndarray, dst_mean: np.ndarray,
          tree) -> tuple[np.ndarray, np.ndarray, float]:
    """(R (3, 3), t (3,), mean distance, metres) moving (N, 3) points ``src`` onto the points of the cKDTree ``tree``:
    principal axes onto principal axes, the best of the four sign choices that keep a rotation (``align_many`` of
    one point set)."""
    return align_many(src[None], src_axes[None], src_mean[None], dst_axes, dst_mean, tree)[0]


def align_many(srcs: np.ndarray, src_axes: np.ndarray, src_means: np.ndarray, dst_axes: np.ndarray, dst_mean: np.ndarray,
               tree) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``align`` of (C, N, 3) point sets with their (C, 3, 3) axes and (C, 3) means at once: the same rotations,
    translations and distances, from one closest-point query of every set under every sign choice (the loop's
    queries one at a time were most of the retrieval's time)."""
    rots = []
    for a in src_axes:
        for s in SIGNS:
            R = dst_axes @ np.diag(s) @ a.T
            if np.linalg.det(R) < 0:  # the eigenvector bases differ in handedness: flip the last axis
                R = dst_axes @ np.diag((s[0], s[1], -s[2])) @ a.T
            rots.append(R)
    R = np.stack(rots).reshape(len(srcs), len(SIGNS), 3, 3)
    moved = np.einsum("cpj,ckij->ckpi", srcs - src_means[:, None], R) + dst_mean  # (C, 4, N, 3)
    d = tree.query(moved.reshape(-1, 3))[0].reshape(moved.shape[:3]).mean(-1)  # (C, 4) metres
    best = d.argmin(1)  # the first of equals, as align's strict comparison keeps it
    return [(R[c, b], dst_mean - R[c, b] @ src_means[c], float(d[c, b])) for c, b in enumerate(best)]


def retrieve(points: np.ndarray, k: int, library: GraspLibrary, hand) -> np.ndarray:
    """(C, 61) float64 the validated grasps of the ``k`` library objects nearest an object of (N, 3) surface points
    (metres, bounding-box-centred; the sampler gives its encoders' cloud, as many points as the library's descriptors
    were made from, its config's ``descriptor_points``, 1024), moved onto it (see the module docstring); ``hand``: the
    hand model whose wrist the global rotation turns about."""
    import torch
    from scipy.spatial import cKDTree

    from graspkit.hand.params import rotate_params

    if k <= 0:
        return np.zeros((0, 61))
    pts = np.asarray(points, dtype=np.float64)
    desc, axes, mean = principal(pts)
    tree = cKDTree(pts)
    near = np.argsort(np.linalg.norm(library.descriptors - desc, axis=1), kind="stable")[:k]
    src = library.points[near].astype(np.float64)  # (C, P, 3) the neighbours' points
    moves = align_many(src, library.frames[near], library.means[near], axes, mean, tree)
    out = []
    for j, (R, t, _) in zip(near, moves):
        g = torch.as_tensor(library.grasps[library.offsets[j]:library.offsets[j + 1]], dtype=hand.v_template.dtype)
        g = rotate_params(g, torch.as_tensor(R, dtype=g.dtype), hand)
        g[:, TRANSL] += torch.as_tensor(t, dtype=g.dtype)
        out.append(g.double().numpy())
    return np.concatenate(out)
