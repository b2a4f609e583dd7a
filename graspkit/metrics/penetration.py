"""penetration
===========

Hand-object penetration volume and depth under three protocols, and the contact ratios of the peers.

* ``exact`` (graspkit's default): volume of the boolean intersection of the watertight hand and the watertight object
  (manifold3d). A non-watertight object falls back to the 1 mm grid on the real mesh (not its hull), labelled
  ``exact-fallback-grid``.
* ``dvq`` (Grasping Field / HALO / DVQ-VAE, the paper's Table 1): 1 mm grid over the intersection of the two bounding
  boxes padded by one cell; points inside both the hand and the object's *convex hull* count (HALO
  ``halo/utils/intersection.py:63-133``, DVQ ``gen_diverse_grasp_ho3d.py:77-147,270-272``). The release's own rule is
  followed to the float: the grid is made by float32 additions of the step and a point counts when libigl's signed
  distance to each mesh is strictly negative (``release_volume_cm3``), so on faces aligned with the grid (boxes) whole
  planes of points on the surface are not counted and the volume is about half the true one; ``exact`` is the truth.
* ``gtta`` (ObMan / GraspTTA): the object's 5 mm *surface* voxels (trimesh ``voxelized``, never filled), centres tested
  with ``hand.contains`` (GTTA ``gen_diverse_grasp_ho3d.py:19-29,116``).

Depth is the deepest hand vertex inside the object (``max(0, -min signed distance)``), in cm, for every sample (fixing
HALO's early returns that gave metres). Volumes are in cm^3. Inputs are metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.errors import InputError
from graspkit.geometry.solid import Solid

#: dvq grid step, metres: 1 mm (DVQ ``gen_diverse_grasp_ho3d.py:272``; HALO ``evaluate.py:60``).
DVQ_GRID_RES_M = 0.001
#: gtta voxel pitch, metres: 5 mm (GTTA ``gen_diverse_grasp_ho3d.py:116``; ``metric/intersect.py:75``).
GTTA_PITCH_M = 0.005
#: GraspTTA contact distance, metres: a hand vertex within 5 mm of the object is in contact (GTTA ``:117-124``).
GTTA_CONTACT_M = 0.005
#: DVQ contact threshold on the grid volume, cm^3 (DVQ ``gen_diverse_grasp_ho3d.py:279-282``).
DVQ_CONTACT_CM3 = 1e-8
M3_TO_CM3 = 1e6

PROTOCOLS = ("exact", "dvq", "gtta")


@dataclass
class PenetrationResult:
    """One grasp's penetration: volume_cm3 and depth_cm under ``protocol`` (the protocol actually used)."""

    volume_cm3: float
    depth_cm: float
    protocol: str


def _grid_volume(hand: Solid, obj: Solid, res: float) -> float:
    """cm^3 of the grid points (step ``res``) inside both solids, over the padded bounding-box intersection."""
    lo = np.maximum(hand.bounds[0], obj.bounds[0]) - res
    hi = np.minimum(hand.bounds[1], obj.bounds[1]) + res
    if (hi <= lo).any():
        return 0.0
    axes = [np.arange(lo[k], hi[k] + 0.5 * res, res) for k in range(3)]
    total = 0
    # slab by slab along x: bounded memory for large overlaps
    yy, zz = np.meshgrid(axes[1], axes[2], indexing="ij")
    slab = np.stack([np.zeros(yy.size), yy.ravel(), zz.ravel()], axis=1)
    for x in axes[0]:
        slab[:, 0] = x
        in_hand = hand.inside(slab)
        if in_hand.any():
            total += int(obj.inside(slab[in_hand]).sum())
    return total * res**3 * M3_TO_CM3


def release_grid(lo: np.ndarray, hi: np.ndarray, res: float) -> np.ndarray:
    """(P, 3) float32: the dvq release's sample grid over the box [lo, hi] (metres) padded by one step: int(extent /
    res) + 1 points per axis, each coordinate made by adding the float32 step to the previous one (HALO / DVQ
    ``uniform_box_sampling``), so the points drift from the exact multiples of the step by float32 rounding. On a face
    aligned with the box (an axis-aligned cube) a whole plane of points can land a hair outside the object."""
    lo = np.asarray(lo, dtype=np.float64) - res
    hi = np.asarray(hi, dtype=np.float64) + res
    axes = []
    for k in range(3):
        n = int((hi[k] - lo[k]) / res) + 1
        steps = np.full(n, np.float32(res), dtype=np.float32)
        steps[0] = np.float32(lo[k])
        axes.append(np.cumsum(steps, dtype=np.float32))  # sequential float32 additions, as the release's loop
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    return g.reshape(-1, 3)


def release_volume_cm3(hand_v: np.ndarray, hand_f: np.ndarray, obj_v: np.ndarray, obj_f: np.ndarray, res: float = DVQ_GRID_RES_M,
                       hand_solid: "Solid | None" = None, obj_solid: "Solid | None" = None) -> float:
    """The dvq release's intersection volume (``intersection_eval``, HALO / DVQ-VAE), cm^3: the grid of
    ``release_grid`` over the intersection of the two bounding boxes; a sample counts when libigl's signed distance to
    the hand and then to the object is strictly negative (a sample on a surface does not count). ``hand_solid`` /
    ``obj_solid``: the meshes' ray scenes when the caller has them."""
    lo = np.maximum(hand_v.min(0), obj_v.min(0))
    hi = np.minimum(hand_v.max(0), obj_v.max(0))
    if (hi <= lo).any():
        return 0.0
    pts = release_grid(lo, hi, res).astype(np.float64)
    inside = pts[_strictly_inside(pts, hand_v, hand_f, hand_solid)]
    if not len(inside):
        return 0.0
    return int(_strictly_inside(inside, obj_v, obj_f, obj_solid).sum()) * res**3 * M3_TO_CM3


#: Points farther than this from a surface take open3d's sign; nearer ones libigl's (the release's) exact one.
_NEAR_M = 1e-4


def _strictly_inside(points: np.ndarray, v: np.ndarray, f: np.ndarray, solid: "Solid | None" = None) -> np.ndarray:
    """(P,) bool: libigl's signed distance < 0, the release's test. libigl on every point of a 1 mm grid is the slow
    part of the metric (seconds for a hand around a can), so open3d's signed distance decides the points farther than
    0.1 mm from the surface, whose sign no float rounding can flip, and libigl only the points near it."""
    import igl

    solid = solid or Solid(v, f)
    sd = solid.signed_distance(points)
    out = sd < 0
    near = np.abs(sd) < _NEAR_M
    if near.any():
        out[near] = igl.signed_distance(points[near], np.asarray(v, np.float64), np.asarray(f, np.int64))[0] < 0
    return out


def _depth_cm(hand_vertices: np.ndarray, obj: Solid) -> float:
    return float(max(0.0, -obj.signed_distance(hand_vertices).min()) * 100.0)


def exact_volume(hand_v, hand_f, obj_v, obj_f) -> float | None:
    """cm^3 of the boolean intersection (manifold3d), or None when either mesh is not a valid manifold."""
    from graspkit.geometry.solid import to_manifold

    a, b = to_manifold(hand_v, hand_f), to_manifold(obj_v, obj_f)
    if a is None or b is None:
        return None
    return float((a ^ b).volume()) * M3_TO_CM3


def penetration(hand_v, hand_f, obj_v, obj_f, protocol: str = "exact", obj_watertight: bool = True, cache: dict | None = None) -> PenetrationResult:
    """Penetration volume (cm^3) and depth (cm) of one hand against one object under ``protocol``.

    ``cache`` (optional dict) keeps per-object structures (hull, ray scenes, voxels) between calls for one object.
    """
    import trimesh

    if protocol not in PROTOCOLS:
        raise InputError(f"unknown penetration protocol {protocol!r}; use one of {', '.join(PROTOCOLS)}")
    cache = cache if cache is not None else {}
    hand_v, hand_f = np.asarray(hand_v, np.float64), np.asarray(hand_f, np.int64)
    hand = Solid(hand_v, hand_f)
    if "obj" not in cache:
        cache["obj"] = Solid(obj_v, obj_f)
    obj = cache["obj"]
    if protocol == "exact":
        vol = exact_volume(hand_v, hand_f, obj_v, obj_f) if obj_watertight else None
        if vol is not None:
            return PenetrationResult(vol, _depth_cm(hand_v, obj), "exact")
        return PenetrationResult(_grid_volume(hand, obj, DVQ_GRID_RES_M), _depth_cm(hand_v, obj), "exact-fallback-grid")
    if protocol == "dvq":
        if "hull" not in cache:
            hull = trimesh.Trimesh(obj_v, obj_f, process=False).convex_hull
            cache["hull"] = Solid(hull.vertices, hull.faces)
        hull = cache["hull"]
        s_min = hull.signed_distance(hand_v).min()
        depth = float(max(0.0, -s_min) * 100.0)
        if s_min > 0:
            return PenetrationResult(0.0, 0.0, "dvq")
        return PenetrationResult(release_volume_cm3(hand_v, hand_f, hull.vertices, hull.faces, hand_solid=hand, obj_solid=hull), depth, "dvq")
    # gtta
    if "gtta_centres" not in cache:
        cache["gtta_centres"] = trimesh.Trimesh(obj_v, obj_f, process=False).voxelized(GTTA_PITCH_M).points
    centres = cache["gtta_centres"]
    hand_tm = trimesh.Trimesh(hand_v, hand_f, process=False)
    n_in = int(hand_tm.contains(centres).sum()) if len(centres) else 0
    return PenetrationResult(n_in * GTTA_PITCH_M**3 * M3_TO_CM3, _depth_cm(hand_v, obj), "gtta")


def contact_flags(hand_v, obj_v, obj_f, dvq_volume_cm3: float | None, cache: dict | None = None) -> dict[str, bool | None]:
    """Whether a grasp is "in contact" under each peer's definition (docs/metrics.md):

    gtta: any hand vertex inside the object or within 5 mm of it; halo: any hand vertex strictly inside the object's
    convex hull; dvq: the dvq grid volume exceeds 1e-8 cm^3 (None when that volume was not computed).
    """
    import trimesh

    cache = cache if cache is not None else {}
    if "obj" not in cache:
        cache["obj"] = Solid(obj_v, obj_f)
    if "hull" not in cache:
        hull = trimesh.Trimesh(obj_v, obj_f, process=False).convex_hull
        cache["hull"] = Solid(hull.vertices, hull.faces)
    sd = cache["obj"].signed_distance(hand_v)
    return {
        "gtta": bool(sd.min() <= GTTA_CONTACT_M),
        "halo": bool(cache["hull"].signed_distance(hand_v).min() < 0),
        "dvq": None if dvq_volume_cm3 is None else bool(dvq_volume_cm3 > DVQ_CONTACT_CM3),
    }
