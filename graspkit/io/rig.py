"""rig
===

Hands as rigs for artists' tools: the hand model's mesh, skinned to its 16 joints (plus the five fingertips as end
joints), in its rest shape, with a grasp as the joints' rotations. ``graspkit.io.export`` writes these as a glTF 2.0
``skin`` and as ``UsdSkel``.

The rig is the hand model's own linear blend skinning, not an approximation of it: the bundled hand has at most four
influences per vertex and no pose-corrective blend shapes, so a rig posed by its joints reproduces ``HandModel``'s
vertices to float precision (``HandRig.skinned_vertices``; tests read the written files back with pxr's skinning
and a glTF reader of their own). A hand with pose correctives (a user's MANO) cannot be a rig without losing them,
and one with more than four influences per vertex would lose some: both are refused, never approximated silently.

Conventions: MANO's. Every joint's rest frame has the world's axes (the hand model's frame: wrist at the origin, +x
towards the middle finger, +y the thumb side, +z the back of the hand), so a joint's bind matrix is a translation to
its rest position, and its local transform is the grasp's rotation of that joint (relative to its parent) about
it. The root (``wrist``) carries ``global_orient`` about the rest wrist and ``transl``. Left hands are the mirrored
right hand (``graspkit.hand.model``): the mirror is baked into the rest mesh and joints, and the rotations stay
proper rotations (the mirror conjugates them), so a left rig has no negative scale.

Letters: V vertices, F faces, N = 21 rig joints (16 joints in MANO order, then the tips in ``FINGERS`` order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspkit.errors import ExportError
from graspkit.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL

#: Influences per vertex a rig carries (glTF's JOINTS_0 / WEIGHTS_0 hold four).
MAX_INFLUENCES = 4


@dataclass
class HandRig:
    """One skinned hand in its rest pose, and one pose of it.

    name : the pose's name (a grasp name)
    rest_vertices : (V, 3) float64, metres: the shaped hand (its betas) at rest, in the bind pose
    faces : (F, 3) int64, outward winding
    joint_names : N names
    parents : (N,) int64, -1 for the root (``wrist``); every parent before its children
    rest_joints : (N, 3) float64, metres: joint positions at rest (tips: the fingertip vertices)
    joint_indices : (V, 4) int64 and joint_weights : (V, 4) float64 (rows sum to 1; unused slots index 0, weight 0)
    rotations : (N, 3, 3) float64: each joint's rotation relative to its parent (tips: identity)
    root_translation : (3,) float64, metres: where the posed wrist joint is
    side : "right" or "left"
    """

    name: str
    rest_vertices: np.ndarray
    faces: np.ndarray
    joint_names: tuple[str, ...]
    parents: np.ndarray
    rest_joints: np.ndarray
    joint_indices: np.ndarray
    joint_weights: np.ndarray
    rotations: np.ndarray
    root_translation: np.ndarray
    side: str = "right"
    #: A motion of the rig (``rig_motion``), its last frame this rig's pose; None: a static pose.
    animation: "RigAnimation | None" = None

    def local_translations(self, rest: bool = False) -> np.ndarray:
        """(N, 3) metres: each joint's translation from its parent; the root's is ``root_translation`` (its rest
        position with ``rest``)."""
        t = self.rest_joints - self.rest_joints[np.maximum(self.parents, 0)]
        root = self.parents < 0
        t[root] = self.rest_joints[root] if rest else self.root_translation
        return t

    def world_transforms(self) -> np.ndarray:
        """(N, 4, 4) column-vector world matrices of the posed joints."""
        local = np.tile(np.eye(4), (len(self.parents), 1, 1))
        local[:, :3, :3] = self.rotations
        local[:, :3, 3] = self.local_translations()
        world = np.empty_like(local)
        for j, p in enumerate(self.parents):
            world[j] = local[j] if p < 0 else world[p] @ local[j]
        return world

    def inverse_bind_matrices(self) -> np.ndarray:
        """(N, 4, 4) column-vector matrices from the bind pose into each joint's frame (a translation by minus its
        rest position: rest frames have the world's axes)."""
        ibm = np.tile(np.eye(4), (len(self.parents), 1, 1))
        ibm[:, :3, 3] = -self.rest_joints
        return ibm

    def skinned_vertices(self) -> np.ndarray:
        """(V, 3) metres: the rest mesh posed by the joints (linear blend skinning, as a glTF or USD reader does)."""
        skin = self.world_transforms() @ self.inverse_bind_matrices()  # (N, 4, 4)
        blended = np.einsum("vk,vkij->vij", self.joint_weights, skin[self.joint_indices])  # (V, 4, 4)
        return np.einsum("vij,vj->vi", blended[:, :3, :3], self.rest_vertices) + blended[:, :3, 3]


@dataclass
class RigAnimation:
    """A rig's joints over time: times (T,) seconds, rotations (T, N, 3, 3) each joint's rotation relative to its
    parent, root_translations (T, 3) metres (the posed wrist); the joints' translations from their parents are the
    rig's own (the hand's shape does not change)."""

    times: np.ndarray
    rotations: np.ndarray
    root_translations: np.ndarray

    def local_translations(self, rig: "HandRig") -> np.ndarray:
        """(T, N, 3) metres: each frame's joint translations from their parents (the root's: its position)."""
        t = np.repeat(rig.local_translations()[None], len(self.times), 0)
        t[:, rig.parents < 0] = self.root_translations[:, None]
        return t


def rig_motion(model, frames: np.ndarray, times: np.ndarray, name: str, bones: str = "mano") -> HandRig:
    """A ``HandRig`` posed as the last of ``frames`` (T, 61) (one grasp's motion, ``graspkit.grasp.motion``: the same
    hand shape in every frame), carrying every frame as its ``animation`` at ``times`` (T,) seconds."""
    frames = np.asarray(frames, dtype=np.float64).reshape(-1, 61)
    if np.ptp(frames[:, BETAS], axis=0).max(initial=0.0) > 1e-9:
        raise ExportError(f"{name}: the frames of a motion have different hand shapes (betas); a rig has one")
    rigs = rig_grasps(model, frames, [name] * len(frames), bones)
    last = rigs[-1]
    last.animation = RigAnimation(np.asarray(times, dtype=np.float64), np.stack([r.rotations for r in rigs]),
                                  np.stack([r.root_translation for r in rigs]))
    return last


#: Bone naming conventions of ``rig_joint_names``: every name carries the hand's side.
BONE_STYLES = ("mano", "blender", "unreal", "unity")


def rig_joint_names(style: str = "mano", side: str = "right") -> tuple[str, ...]:
    """The 21 rig joint names, the hand's 16 joints (``JOINT_NAMES`` order) then the five tips (``FINGERS`` order),
    in one of ``BONE_STYLES``, each with the side:

    * ``mano``: MANO's names with a suffix: ``wrist_r``, ``index1_r`` .. ``index3_r``, ``thumb_tip_r``;
    * ``blender`` (Rigify's): ``hand.R``, ``f_index.01.R``, ``thumb.01.R``, ``f_pinky.tip.R``;
    * ``unreal`` (the UE mannequin's): ``hand_r``, ``index_01_r``, ``thumb_01_r``, ``pinky_tip_r``;
    * ``unity`` (Humanoid's): ``RightHand``, ``RightHandIndexProximal`` .. ``RightHandIndexDistal``,
      ``RightHandThumbTip``."""
    from graspkit.hand.asset import FINGER_JOINTS, FINGERS

    if style not in BONE_STYLES:
        raise ExportError(f"unknown bone naming {style!r}; use one of {', '.join(BONE_STYLES)}")
    if side not in ("right", "left"):
        raise ExportError(f"hand side {side!r}: use right or left")
    r, R, Side = side[0], side[0].upper(), side.capitalize()
    seg = {1: "Proximal", 2: "Intermediate", 3: "Distal"}
    # per style: the wrist, a finger's k-th joint (k = 1 proximal .. 3 distal), a finger's tip; FINGERS renamed
    wrist, joint, tip, rename = {
        "mano": (f"wrist_{r}", lambda f, k: f"{f}{k}_{r}", lambda f: f"{f}_tip_{r}", {}),
        "blender": (f"hand.{R}", lambda f, k: f"{f}.0{k}.{R}", lambda f: f"{f}.tip.{R}",
                    {"index": "f_index", "middle": "f_middle", "ring": "f_ring", "little": "f_pinky"}),
        "unreal": (f"hand_{r}", lambda f, k: f"{f}_0{k}_{r}", lambda f: f"{f}_tip_{r}", {"little": "pinky"}),
        "unity": (f"{Side}Hand", lambda f, k: f"{Side}Hand{f}{seg[k]}", lambda f: f"{Side}Hand{f}Tip", {f: f.capitalize() for f in FINGERS}),
    }[style]
    finger_of = {j: (f, k) for f, js in FINGER_JOINTS.items() for k, j in enumerate(js, 1)}  # JOINT_NAMES order
    names = [wrist] + [joint(rename.get(f, f), k) for f, k in (finger_of[j] for j in range(1, len(finger_of) + 1))]
    return tuple(names + [tip(rename.get(f, f)) for f in FINGERS])


def rig_grasps(model, params: np.ndarray, names: list[str] | None = None, bones: str = "mano") -> list[HandRig]:
    """One ``HandRig`` per grasp (G, 61) of a ``HandModel`` (its betas, global_orient, hand_pose, transl); a rig per
    grasp because every grasp has its own hand shape; its joints named in the ``bones`` style (``rig_joint_names``).
    Raises ``ExportError`` for a hand the rig cannot carry exactly (pose correctives, more than four influences)."""
    import torch

    from graspkit.hand import lbs
    from graspkit.hand.asset import FINGER_JOINTS, FINGERS, PARENTS
    from graspkit.hand.model import AA_MIRROR, MIRROR

    params = np.asarray(params, dtype=np.float64).reshape(-1, 61)
    names = list(names) if names else [f"grasp_{i:03d}" for i in range(len(params))]
    joint_names = rig_joint_names(bones, model.side)
    if model.posedirs is not None:
        raise ExportError(f"hand {model.asset.name!r} has pose-corrective blend shapes, which a skinned rig cannot carry; "
                          "rig the bundled hand (--hand bundled)")
    w = model.weights.double().numpy()  # (V, 16)
    if ((w > 0).sum(1) > MAX_INFLUENCES).any():
        raise ExportError(f"hand {model.asset.name!r} has vertices with more than {MAX_INFLUENCES} joint influences; "
                          "a glTF/USD rig of it would not match the model")
    order = np.argsort(-w, axis=1, kind="stable")[:, :MAX_INFLUENCES]  # (V, 4) strongest first
    weights = np.take_along_axis(w, order, axis=1)
    order = np.where(weights > 0, order, 0)
    weights = weights / weights.sum(1, keepdims=True)
    mirror = model.side == "left" and model.asset.meta.get("side", "right") == "right"
    S = MIRROR if mirror else np.eye(3)
    faces = model.faces.numpy().astype(np.int64)  # already re-wound for a left model
    parents = np.concatenate([PARENTS, [FINGER_JOINTS[f][-1] for f in FINGERS]]).astype(np.int64)
    tips = model.tips.numpy()
    shapedirs = model.shapedirs.double().numpy()
    jointdirs = model.jointdirs.double().numpy()
    v_template, j_template = model.v_template.double().numpy(), model.j_template.double().numpy()
    rigs = []
    for name, p in zip(names, params):
        betas, go, pose, transl = p[BETAS], p[GLOBAL_ORIENT], p[HAND_POSE], p[TRANSL]
        if mirror:  # what HandModel.forward does to a left hand's parameters before posing the right hand
            pose = (pose.reshape(15, 3) * AA_MIRROR).reshape(45)
            go, transl = go * AA_MIRROR, transl * np.diag(MIRROR)
        v_rest = v_template + shapedirs @ betas  # (V, 3)
        j_rest = j_template + jointdirs @ betas  # (16, 3)
        rot = lbs.axis_angle_to_matrix(torch.as_tensor(np.concatenate([go, pose]).reshape(16, 3))).numpy()
        joints = np.concatenate([j_rest, v_rest[tips]])  # (21, 3)
        rotations = np.concatenate([rot, np.tile(np.eye(3), (5, 1, 1))])
        root = j_rest[0] + transl
        # the mirror: x -> S x on the rest geometry, R -> S R S on the rotations (S S = I), S on the root's position
        rigs.append(HandRig(name, v_rest @ S, faces, joint_names, parents, joints @ S, order.astype(np.int64), weights,
                            S @ rotations @ S, S @ root, model.side))
    return rigs
