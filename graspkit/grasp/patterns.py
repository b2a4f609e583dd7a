"""patterns
========

Grasps a person would not make, counted per grasp from the posed hand and what is known of the object
(``graspkit.metrics.heldout.broad_annotations``: its handle, its open top):

* ``claw_over_rim``: the palm above an open top, facing down into it, the hand on the rim (a person takes a glass
  by its bowl or stem from the side, a cup by its body or handle);
* ``fingers_in_cavity``: a fingertip more than 1.5 cm down inside a narrow opening (inner radius under 4 cm), where
  the way straight up from it leaves through the opening;
* ``off_handle``: fewer than half of the hand's contact points on the handle of an object that has one (a tool, a
  pan, a jug);
* ``cupped_base``: with an up axis, the hand's centroid in the lowest 15 % of the object or below it
  (``graspkit.grasp.types.from_below``).

A hand vertex is a contact point within ``CONTACT_M`` of the object's surface (or inside it).
"""

from __future__ import annotations

import numpy as np

#: A hand vertex this close to the object's surface, metres, touches it.
CONTACT_M = 0.003
#: The fingertips in the 21-keypoint order (wrist, then thumb, index, middle, ring, little, tips last in each).
TIPS = (4, 8, 12, 16, 20)
#: Palm keypoints: the wrist and the index, middle, ring and little MCP joints.
PALM = (0, 5, 9, 13, 17)


def palm_normals(keypoints: np.ndarray, side: str = "right") -> np.ndarray:
    """(K, 3) unit normals out of the palm (towards what the hand holds) from (K, 21, 3) keypoints, metres."""
    k = np.asarray(keypoints, dtype=np.float64)
    fingers = k[:, 9] - k[:, 0]  # wrist -> middle MCP
    across = k[:, 5] - k[:, 17]  # little MCP -> index MCP: towards the thumb
    n = np.cross(across, fingers)  # right hand: the palmar side (the back of the hand is fingers x thumb-side)
    if side == "left":
        n = -n
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def contact_points(hand_vertices: np.ndarray, solid) -> np.ndarray:
    """(K, V) bool: hand vertices (K, V, 3) within ``CONTACT_M`` of the object's surface or inside it (metres);
    ``solid``: the object (``graspkit.geometry.solid.Solid``)."""
    hv = np.asarray(hand_vertices, dtype=np.float64)
    return solid.signed_distance(hv.reshape(-1, 3)).reshape(hv.shape[:2]) < CONTACT_M  # metres, < 0 inside


def unnatural_patterns(hand_vertices: np.ndarray, keypoints: np.ndarray, mesh, notes: dict, up: str | None = None,
                       side: str = "right") -> dict[str, np.ndarray]:
    """{pattern: (K,) bool} for the K grasps' hands (vertices (K, V, 3), keypoints (K, 21, 3), metres) on ``mesh``
    (metres, the frame of ``notes``); a pattern the object cannot show (no handle, no open top, no up axis) is
    left out."""
    from graspkit.geometry.solid import Solid

    hv = np.asarray(hand_vertices, dtype=np.float64)
    kp = np.asarray(keypoints, dtype=np.float64)
    out: dict[str, np.ndarray] = {}
    solid = Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    touch = contact_points(hv, solid)
    if "rim" in notes:
        x, y, z, r = notes["rim"]
        palm = kp[:, PALM].mean(1)
        n = palm_normals(kp, side)
        radial = np.linalg.norm(palm[:, :2] - [x, y], axis=1)
        near_rim = np.array([(t & (hv[i, :, 2] > z - 0.02)).any() for i, t in enumerate(touch)])
        out["claw_over_rim"] = (palm[:, 2] > z - 0.005) & (radial < r + 0.03) & (n[:, 2] < -0.5) & near_rim
        if "cavity" in notes and notes["cavity"][0] < 0.04:
            radius, floor = notes["cavity"]
            tips = kp[:, TIPS]
            inside = (np.linalg.norm(tips[..., :2] - [x, y], axis=-1) < radius) & (tips[..., 2] < z - 0.015) & (tips[..., 2] > floor)
            # in the opening, not under the bowl: the way up from the tip leaves through the opening
            sky = np.isinf(solid.first_hit(tips.reshape(-1, 3), [0.0, 0.0, 1.0])).reshape(inside.shape)
            out["fingers_in_cavity"] = (inside & sky).any(1)
    if "handle" in notes:
        lo, hi = (np.asarray(b) for b in notes["handle"])
        on = ((hv >= lo - CONTACT_M) & (hv <= hi + CONTACT_M)).all(-1)  # (K, V) within the handle's box
        n_touch = touch.sum(1)
        out["off_handle"] = (touch & on).sum(1) < 0.5 * np.maximum(n_touch, 1)
    if up is not None:
        from graspkit.grasp.types import from_below

        out["cupped_base"] = from_below(hv, np.asarray(mesh.vertices), up)
    return out


#: Ray directions of the enclosure test: the six axes and the eight cube diagonals (unit).
_RAYS = np.concatenate([np.eye(3), -np.eye(3), np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / np.sqrt(3)])
#: A fingertip is in a cavity when it is this far inside the object's convex hull, metres, and at least ``ENCLOSED_RAYS``
#: of the 14 rays from it meet the object within ``ENCLOSED_M``.
CAVITY_DEPTH_M = 0.015
ENCLOSED_RAYS = 10
ENCLOSED_M = 0.08
#: A palm faces into an opening when the ray along its normal runs this far inside the convex hull, metres, before it
#: meets the object.
OPENING_RUN_M = 0.03
#: A marched ray meets the object where the signed distance is below this, metres.
HIT_M = 0.001


def march(sdf, origins: np.ndarray, directions: np.ndarray, max_m: float) -> np.ndarray:
    """(N,) metres from each origin (N, 3) along its unit direction (N, 3) to the object, by sphere tracing on its
    signed-distance grid ``sdf`` (``graspkit.geometry.sdf.SDFGrid``: exact near the surface, a lower bound beyond, so a
    step never passes the surface); inf where none is met within ``max_m``. No open3d: the sampler's own grid."""
    import torch

    o = torch.as_tensor(np.asarray(origins, dtype=np.float64), dtype=sdf.values.dtype)
    d = torch.as_tensor(np.broadcast_to(np.asarray(directions, dtype=np.float64), o.shape).copy(), dtype=sdf.values.dtype)
    t = torch.zeros(len(o), dtype=o.dtype)
    hit = torch.full((len(o),), float("inf"), dtype=o.dtype)
    todo = torch.arange(len(o))
    with torch.no_grad():
        for _ in range(200):
            if not len(todo):
                break
            dist = sdf(o[todo] + t[todo, None] * d[todo])
            met = dist < HIT_M
            hit[todo[met]] = t[todo[met]]
            t[todo] = t[todo] + dist.clamp(min=HIT_M)
            todo = todo[~met & (t[todo] <= max_m)]
    return hit.numpy().astype(np.float64)


def _enclosed(sdf, points: np.ndarray) -> np.ndarray:
    """(P,) bool: at least ``ENCLOSED_RAYS`` of 14 rays from each point (P, 3) meet the object within ``ENCLOSED_M``."""
    p = np.repeat(np.asarray(points, dtype=np.float64), len(_RAYS), 0)
    hits = march(sdf, p, np.tile(_RAYS, (len(points), 1)), ENCLOSED_M).reshape(len(points), len(_RAYS))
    return (hits < ENCLOSED_M).sum(1) >= ENCLOSED_RAYS


def cavity_patterns(keypoints: np.ndarray, sdf, planes: np.ndarray, side: str = "right") -> dict[str, np.ndarray]:
    """What the object's shape alone tells of K hands (keypoints (K, 21, 3), metres), with no annotation and no up
    axis: {"fingers_in_cavity": (K,) a fingertip outside the object, more than ``CAVITY_DEPTH_M`` inside its convex
    hull (``planes``, ``graspkit.grasp.learned.rank.hull_planes``) and enclosed (``ENCLOSED_RAYS`` of 14 rays meet the
    object within ``ENCLOSED_M``: the inside of a cup or a glass, not a handle's loop, which rays leave along its
    axis); "palm_into_opening": a ray from the palm's centre or one of its knuckles along the palm's normal runs more
    than ``OPENING_RUN_M`` inside the hull before it meets the object, into enclosed space (the enclosure test 2 cm
    along it): the palm over an open top, a claw over a rim}. ``sdf``: the object's signed-distance grid
    (``graspkit.geometry.sdf.SDFGrid``; rays are marched on it, ``march``)."""
    import torch

    kp = np.asarray(keypoints, dtype=np.float64)
    K = len(kp)
    planes = np.asarray(planes, dtype=np.float64)
    tips = kp[:, TIPS].reshape(-1, 3)  # (K*5, 3)
    inside_hull = (tips @ planes[:, :3].T + planes[:, 3]).max(1) < -CAVITY_DEPTH_M
    with torch.no_grad():
        outside = sdf(torch.as_tensor(tips, dtype=sdf.values.dtype)).numpy() > 0
    cand = np.flatnonzero(inside_hull & outside)
    cavity = np.zeros(len(tips), dtype=bool)
    if len(cand):
        cavity[cand] = _enclosed(sdf, tips[cand])
    n = palm_normals(kp, side)
    opening = np.zeros(K, dtype=bool)
    for p in (kp[:, PALM].mean(1), *(kp[:, j] for j in PALM[1:])):  # the palm's centre and its four knuckles
        hit = march(sdf, p, n, 0.3)  # (K,) metres to the object along the palm's normal
        # where the ray is inside the hull: between its entry and exit, the planes' parameters along it
        denom = n @ planes[:, :3].T  # (K, H)
        num = -(p @ planes[:, :3].T + planes[:, 3])  # (K, H): t where the ray crosses each plane
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        enter = np.where(denom < 0, t, -np.inf).max(1)
        leave = np.where(denom > 0, t, np.inf).min(1)
        run = np.minimum(hit, leave) - np.maximum(enter, 0.0)  # metres of the ray inside the hull before the object
        cand = np.flatnonzero(np.isfinite(hit) & (enter < leave) & (run > OPENING_RUN_M))
        if len(cand):  # and where it has gone 2 cm into the hull, the space is enclosed (a cup's inside, not beside a stem)
            opening[cand] |= _enclosed(sdf, p[cand] + (np.maximum(enter[cand], 0.0) + 0.02)[:, None] * n[cand])
    return {"fingers_in_cavity": cavity.reshape(K, 5).any(1), "palm_into_opening": opening}
