"""motion
======

A grasp as a motion (``export --animate``): the hand reaches in along its approach with the fingers open, then
closes onto the grasp, the last frame being the grasp itself.

* The approach is the way the palm faces (``graspkit.grasp.patterns.palm_normals``); the hand starts ``reach_m``
  back along it, its fingers opened to ``open_fraction`` of the grasp's bend (each joint's axis-angle rotation
  scaled: the same axis, a share of the angle; the thumb too).
* The first ``reach_share`` of the frames move the open hand in to a stand-off; the rest close the fingers and move
  the hand the stand-off's distance to the grasp, both eased (smoothstep).
* No frame is deeper in the object than the grasp (the deepest hand vertex, exact signed distances,
  ``graspkit.geometry.solid``): the stand-off is the first of ``STANDOFFS_M`` that keeps every frame within
  ``tolerance_mm`` of the grasp's own depth; where none does, a frame that goes deeper is backed off along the
  approach until it does not, and the hand's progress made monotone (it never moves back out).

Shapes: params (61,) or (T, 61) in ``graspkit.hand.params``'s layout; positions metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.errors import InputError
from graspkit.hand.params import HAND_POSE, TRANSL

#: Stand-offs tried in this order, metres: the distance the hand moves in while its fingers close (2 cm reads as a
#: reach that settles into the grasp; nearer ones where a frame would otherwise go deeper, then farther ones).
STANDOFFS_M = (0.02, 0.01, 0.005, 0.0, 0.03, 0.05)


@dataclass
class MotionConfig:
    """How ``reach_and_close`` moves a hand."""

    #: Frames of the motion, the last one the grasp (at least 2).
    frames: int = 24
    #: Frames per second (glTF's key times, USD's timeCodesPerSecond).
    fps: float = 24.0
    #: Where the hand starts, metres back along its approach from the grasp.
    reach_m: float = 0.10
    #: The open hand's bend: this share of the grasp's joint rotations (0 flat, 1 the grasp).
    open_fraction: float = 0.15
    #: Share of the frames spent reaching in (the rest close the fingers).
    reach_share: float = 0.5
    #: A frame may be this much deeper in the object than the grasp, mm.
    tolerance_mm: float = 0.1

    def __post_init__(self):
        if self.frames < 2:
            raise InputError(f"a motion needs at least 2 frames, not {self.frames}")
        if not self.fps > 0:
            raise InputError(f"frames per second must be above 0, not {self.fps}")
        if not 0 <= self.open_fraction <= 1 or not 0 < self.reach_share < 1 or self.reach_m < 0:
            raise InputError("open_fraction must be in [0, 1], reach_share in (0, 1) and reach_m at least 0")


@dataclass
class Motion:
    """frames : (T, 61) params of each frame, the last the grasp; times : (T,) seconds; depth_mm : (T,) the deepest
    hand vertex inside the object per frame (0 when none is); approach : (3,) unit, the way the hand moves in."""

    frames: np.ndarray
    times: np.ndarray
    depth_mm: np.ndarray
    approach: np.ndarray


def _scaled_pose(pose: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(T, 45) the hand pose (45,) axis-angle with each joint's rotation scaled by s (T,) about the rest (slerp from
    identity: the same axis, s times the angle)."""
    return (s[:, None, None] * pose.reshape(1, 15, 3)).reshape(-1, 45)


def _smooth(t: np.ndarray) -> np.ndarray:
    return t * t * (3 - 2 * t)


def _path(grasp: np.ndarray, approach: np.ndarray, cfg: MotionConfig, standoff: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, 61) frames and (T,) their distances back along the approach, metres."""
    T = cfg.frames
    k = max(1, int(round(cfg.reach_share * (T - 1))))  # frames 0..k reach in; k..T-1 close
    u = np.linspace(0, 1, T)
    back = np.empty(T)
    bend = np.empty(T)
    reach = _smooth(np.linspace(0, 1, k + 1))
    back[:k + 1] = cfg.reach_m + (standoff - cfg.reach_m) * reach if cfg.reach_m > standoff else np.full(k + 1, standoff)
    bend[:k + 1] = cfg.open_fraction
    close = _smooth((u[k:] - u[k]) / max(u[-1] - u[k], 1e-12))
    back[k:] = standoff * (1 - close)
    bend[k:] = cfg.open_fraction + (1 - cfg.open_fraction) * close
    frames = np.repeat(grasp[None], T, 0)
    frames[:, HAND_POSE] = _scaled_pose(grasp[HAND_POSE], bend)
    frames[:, TRANSL] = grasp[TRANSL] - back[:, None] * approach
    frames[-1] = grasp  # exactly the grasp
    back[-1] = 0.0
    return frames, back


def reach_and_close(model, grasp: np.ndarray, mesh, cfg: MotionConfig | None = None) -> Motion:
    """The reach-and-close of one grasp (61,) of a ``HandModel`` on ``mesh`` (metres, the grasp's frame); see the
    module docstring."""
    import torch

    from graspkit.geometry.solid import Solid
    from graspkit.grasp.patterns import palm_normals

    cfg = cfg or MotionConfig()
    grasp = np.asarray(grasp, dtype=np.float64).reshape(61)
    with torch.no_grad():
        kp = model.pose_grasps(torch.as_tensor(grasp[None], dtype=model.v_template.dtype)).keypoints.double().numpy()
    approach = palm_normals(kp, model.side)[0]  # (3,) the way the palm faces
    solid = Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces))

    def depth_mm(frames: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            hv = model.pose_grasps(torch.as_tensor(frames, dtype=model.v_template.dtype)).vertices.double().numpy()
        sd = solid.signed_distance(hv.reshape(-1, 3)).reshape(hv.shape[:2])  # metres, negative inside
        return np.maximum(-sd.min(1), 0.0) * 1000.0

    final = float(depth_mm(grasp[None])[0])
    limit = final + cfg.tolerance_mm
    for standoff in STANDOFFS_M:
        frames, back = _path(grasp, approach, cfg, standoff)
        d = depth_mm(frames)
        if (d <= limit).all():
            return Motion(frames, np.arange(cfg.frames) / cfg.fps, d, approach)
    # no stand-off keeps every frame out: back each offending frame off along the approach until it is within the limit
    for i in np.flatnonzero(d > limit):
        extra = 0.002
        while extra < 0.2:
            trial = frames[i].copy()
            trial[TRANSL] -= extra * approach
            if depth_mm(trial[None])[0] <= limit:
                break
            extra *= 1.5
        back[i] += extra
    back = np.maximum.accumulate(back[::-1])[::-1]  # the hand never moves back out
    back[-1] = 0.0
    frames[:-1, TRANSL] = grasp[TRANSL] - back[:-1, None] * approach
    return Motion(frames, np.arange(cfg.frames) / cfg.fps, depth_mm(frames), approach)
