"""asset
=====

The hand asset: everything a MANO-layout hand layer needs, as plain numpy arrays in one versioned ``.npz``.
graspkit ships one built from anny's artist-made hand (``scripts/build_hand_asset.py``); a user's own MANO pickle
is converted to the same structure by :func:`graspkit.hand.mano.asset_from_mano`.

Joint order (MANO's): 0 wrist; 1-3 index; 4-6 middle; 7-9 little; 10-12 ring; 13-15 thumb (proximal to distal).
Letters: V vertices, F faces, J = 16 joints, K shape components, P pose-corrective features (MANO: 135).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from graspkit.errors import ModelAssetError, SchemaError
from graspkit.geometry.meshio import save_npz_atomic

SCHEMA = "graspkit.hand_asset"
SCHEMA_VERSION = 1

NUM_JOINTS = 16
NUM_BETAS = 10
JOINT_NAMES = (
    "wrist", "index1", "index2", "index3", "middle1", "middle2", "middle3", "little1", "little2", "little3",
    "ring1", "ring2", "ring3", "thumb1", "thumb2", "thumb3",
)
#: MANO's kinematic tree: parent of each joint.
PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14], dtype=np.int64)
#: Fingers in the order of the tip vertices and part labels 1..5.
FINGERS = ("thumb", "index", "middle", "ring", "little")
#: Joints of each finger, proximal to distal.
FINGER_JOINTS = {"index": (1, 2, 3), "middle": (4, 5, 6), "little": (7, 8, 9), "ring": (10, 11, 12), "thumb": (13, 14, 15)}
#: Part labels: 0 palm, then FINGERS.
PART_NAMES = ("palm",) + FINGERS
#: The field's 21-keypoint order (manopth / OpenPose): wrist, then thumb, index, middle, ring, little, each
#: MCP/CMC -> PIP -> DIP -> tip. Indices 0-15 are joints, 16-20 the tips in FINGERS order.
KEYPOINT_ORDER = np.array([0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20], dtype=np.int64)

BUNDLED_NAME = "graspkit_hand_v1.npz"


@dataclass
class HandAsset:
    """Arrays of a hand model (right hand, metres).

    v_template : (V, 3) rest-pose vertices
    faces : (F, 3) int64, closed surface, outward winding
    weights : (V, J) skinning weights, rows sum to 1
    shapedirs : (V, 3, K) vertex offsets per unit beta
    j_template : (J, 3) rest joints
    jointdirs : (J, 3, K) joint offsets per unit beta (for MANO: J_regressor @ shapedirs, exact)
    tips : (5,) int64 fingertip vertex indices, FINGERS order
    parts : (V,) int64 part label, PART_NAMES order
    contact_prior : (C,) int64 vertex indices of the palmar contact-prior set
    joint_frames : (J, 3, 3) per joint, columns = twist, spread, bend unit axes in the rest frame
    limits : (J, 3, 2) radians, [min, max] of twist, spread, bend per joint (row 0, the wrist, is unlimited)
    posedirs : (V, 3, P) or None, MANO's pose correctives
    meta : dict, name, version, provenance, canonical poses (degrees), explained variance ...
    """

    v_template: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    shapedirs: np.ndarray
    j_template: np.ndarray
    jointdirs: np.ndarray
    tips: np.ndarray
    parts: np.ndarray
    contact_prior: np.ndarray
    joint_frames: np.ndarray
    limits: np.ndarray
    posedirs: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return str(self.meta.get("name", "unknown"))

    @property
    def version(self) -> str:
        return str(self.meta.get("version", "0"))

    def validate(self, where: str = "hand asset") -> None:
        """Check shapes and invariants; raise ModelAssetError naming what is wrong."""
        V, J = len(self.v_template), NUM_JOINTS
        checks = [
            (self.v_template.shape == (V, 3), f"v_template {self.v_template.shape}"),
            (self.faces.ndim == 2 and self.faces.shape[1] == 3 and self.faces.max() < V, f"faces {self.faces.shape}"),
            (self.weights.shape == (V, J), f"weights {self.weights.shape}, expected ({V}, {J})"),
            (self.shapedirs.shape[:2] == (V, 3), f"shapedirs {self.shapedirs.shape}"),
            (self.j_template.shape == (J, 3), f"j_template {self.j_template.shape}"),
            (self.jointdirs.shape == (J, 3, self.shapedirs.shape[2]), f"jointdirs {self.jointdirs.shape}"),
            (self.tips.shape == (5,), f"tips {self.tips.shape}"),
            (self.parts.shape == (V,), f"parts {self.parts.shape}"),
            (self.joint_frames.shape == (J, 3, 3), f"joint_frames {self.joint_frames.shape}"),
            (self.limits.shape == (J, 3, 2), f"limits {self.limits.shape}"),
            (np.allclose(self.weights.sum(1), 1.0, atol=1e-5), "skinning weights do not sum to 1"),
        ]
        bad = [msg for ok, msg in checks if not ok]
        if bad:
            raise ModelAssetError(f"{where}: invalid ({'; '.join(bad)})")

    def save(self, path: str | os.PathLike) -> Path:
        """Write the versioned ``.npz`` atomically (meta as a JSON string)."""
        arrays = {k: getattr(self, k) for k in ("v_template", "faces", "weights", "shapedirs", "j_template", "jointdirs", "tips",
                                                "parts", "contact_prior", "joint_frames", "limits")}
        f32 = {"v_template", "weights", "shapedirs", "j_template", "jointdirs", "joint_frames", "limits"}
        arrays = {k: (v.astype(np.float32) if k in f32 else v.astype(np.int32)) for k, v in arrays.items()}
        if self.posedirs is not None:
            arrays["posedirs"] = self.posedirs.astype(np.float32)
        arrays["schema"] = np.array(SCHEMA)
        arrays["schema_version"] = np.array(SCHEMA_VERSION)
        arrays["meta"] = np.array(json.dumps(self.meta, sort_keys=True))
        return save_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "HandAsset":
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ModelAssetError(f"{path}: cannot read the hand asset ({exc})") from exc
        if str(data.get("schema", "")) != SCHEMA:
            raise SchemaError(f"{path}: not a graspkit hand asset")
        if int(data["schema_version"]) > SCHEMA_VERSION:
            raise SchemaError(f"{path}: hand asset schema {int(data['schema_version'])} is newer than this graspkit reads; upgrade graspkit")
        ints = {"faces", "tips", "parts", "contact_prior"}
        kw = {k: (data[k].astype(np.int64) if k in ints else data[k].astype(np.float64)) for k in
              ("v_template", "faces", "weights", "shapedirs", "j_template", "jointdirs", "tips", "parts", "contact_prior", "joint_frames", "limits")}
        asset = cls(**kw, posedirs=data["posedirs"].astype(np.float64) if "posedirs" in data else None, meta=json.loads(str(data["meta"])))
        asset.validate(str(path))
        return asset


def bundled_asset_path() -> Path:
    """Path of the hand asset shipped inside the package."""
    return Path(str(resources.files("graspkit") / "assets" / "hand" / BUNDLED_NAME))


def load_bundled_asset() -> HandAsset:
    path = bundled_asset_path()
    if not path.is_file():
        raise ModelAssetError(f"{path}: the bundled hand asset is missing; reinstall graspkit or run scripts/build_hand_asset.py")
    return HandAsset.load(path)
