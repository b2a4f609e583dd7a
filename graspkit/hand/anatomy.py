"""anatomy
=======

Anatomical joint frames (twist / spread / bend), joint limits and pose conversions for a MANO-layout hand.

Per joint the frame's columns are, in the rest pose:

* twist: along the bone, from the joint to the next joint (or the fingertip);
* bend: the flexion axis; a positive bend curls the finger towards the palm (for the thumb: towards a point 2 cm in
  front of the palm centre, i.e. into opposition);
* spread: ``bend x twist``; for the fingers a positive spread moves the tip towards the little-finger side.

A local axis-angle rotation omega (MANO's per-joint ``hand_pose``) has anatomical coordinates ``frame.T @ omega``
(twist, spread, bend, radians). The same linear map, inverted, turns authored angles into poses, as manotorch's
anatomy layer does; limits are hinge penalties on these coordinates.
"""

from __future__ import annotations

import numpy as np

from graspkit.hand.asset import FINGER_JOINTS, FINGERS, JOINT_NAMES, NUM_JOINTS

#: Joint limits in degrees, (min, max) of twist, spread, bend. Finger values follow manotorch's anatomy constraints
#: (grasp-synthesis notes, 3.2) with slack: MCP spread +-20 (manotorch: +-5, too tight for the index and little
#: fingers of a real hand, which abduct 20-30 degrees), small twist/hyperextension slack so optimisers are not
#: pinned to an exact zero.
LIMITS_DEG = {
    "mcp": ((-10, 10), (-20, 20), (-10, 90)),
    "pip": ((-5, 5), (-5, 5), (0, 100)),
    "dip": ((-5, 5), (-5, 5), (-5, 80)),
    "thumb1": ((-45, 45), (-30, 45), (-20, 50)),
    "thumb2": ((-10, 10), (-10, 10), (-5, 90)),
    "thumb3": ((-5, 5), (-5, 5), (-10, 90)),
}


def _limit_key(j: int) -> str:
    name = JOINT_NAMES[j]
    if name.startswith("thumb"):
        return name
    return ("mcp", "pip", "dip")[int(name[-1]) - 1]


def limits_radians() -> np.ndarray:
    """(16, 3, 2) radians; row 0 (the wrist: the global orientation) is unlimited (+-pi)."""
    lim = np.zeros((NUM_JOINTS, 3, 2))
    lim[0] = [[-np.pi, np.pi]] * 3
    for j in range(1, NUM_JOINTS):
        lim[j] = np.radians(np.array(LIMITS_DEG[_limit_key(j)], dtype=np.float64))
    return lim


def palm_frame(joints: np.ndarray) -> np.ndarray:
    """(3, 3) columns: fingers direction (wrist -> middle MCP), thumb side, dorsal normal (back of the hand); right hand.

    joints : (16, 3) MANO-order rest joints.
    """
    w, i, m, little = joints[0], joints[1], joints[4], joints[7]
    x = m - w
    x /= np.linalg.norm(x)
    s = i - little  # little -> index: towards the thumb
    y = s - x * (s @ x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)  # right hand: x fingers, y thumb side, so z = x cross y is the back of the hand
    return np.stack([x, y, z], axis=1)


def joint_frames(joints: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """(16, 3, 3) twist/spread/bend frames from (16, 3) rest joints and (5, 3) tip positions (FINGERS order).

    Frame 0 (wrist) is the palm frame.
    """
    pf = palm_frame(joints)
    palmar = -pf[:, 2]
    centre = joints[[0, 1, 4, 7, 10]].mean(axis=0)
    target = centre + 0.02 * palmar  # where an opposing thumb heads
    frames = np.zeros((NUM_JOINTS, 3, 3))
    frames[0] = pf
    for f_idx, finger in enumerate(FINGERS):
        chain = FINGER_JOINTS[finger]
        for k, j in enumerate(chain):
            child = joints[chain[k + 1]] if k + 1 < len(chain) else tips[f_idx]
            t = child - joints[j]
            t /= np.linalg.norm(t)
            towards = palmar if finger != "thumb" else target - joints[j]
            towards = towards - t * (towards @ t)
            towards /= np.linalg.norm(towards)
            bend = np.cross(t, towards)
            bend /= np.linalg.norm(bend)
            spread = np.cross(bend, t)
            frames[j] = np.stack([t, spread, bend], axis=1)
    return frames


def angles_to_pose(angles_deg: dict[str, list[float]], frames: np.ndarray) -> np.ndarray:
    """(45,) MANO hand_pose (axis-angle per joint 1..15, radians) from {joint_name: [twist, spread, bend] degrees}.

    Joints not named stay at 0.
    """
    pose = np.zeros((NUM_JOINTS - 1, 3))
    for name, ang in angles_deg.items():
        j = JOINT_NAMES.index(name)
        if j == 0:
            raise ValueError("the wrist's rotation is global_orient, not part of hand_pose")
        pose[j - 1] = frames[j] @ np.radians(np.asarray(ang, dtype=np.float64))
    return pose.reshape(-1)


def pose_to_angles(hand_pose, frames):
    """(..., 45) axis-angle -> (..., 15, 3) anatomical angles (radians); numpy or torch."""
    shape = hand_pose.shape[:-1]
    w = hand_pose.reshape(*shape, NUM_JOINTS - 1, 3)
    if isinstance(w, np.ndarray):
        return np.einsum("jab,...ja->...jb", frames[1:], w)
    import torch

    fr = torch.as_tensor(frames[1:], dtype=w.dtype, device=w.device)
    return torch.einsum("jab,...ja->...jb", fr, w)


def limit_violation(hand_pose, frames, limits):
    """(...,) summed squared excess of the anatomical angles over ``limits`` (radians^2); 0 inside the limits."""
    ang = pose_to_angles(hand_pose, frames)
    if isinstance(ang, np.ndarray):
        lo, hi = limits[1:, :, 0], limits[1:, :, 1]
        return (np.maximum(ang - hi, 0) ** 2 + np.maximum(lo - ang, 0) ** 2).sum(axis=(-1, -2))
    import torch

    lim = torch.as_tensor(limits[1:], dtype=ang.dtype, device=ang.device)
    return (torch.relu(ang - lim[..., 1]) ** 2 + torch.relu(lim[..., 0] - ang) ** 2).sum(dim=(-1, -2))
