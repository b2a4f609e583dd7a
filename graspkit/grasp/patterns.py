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
