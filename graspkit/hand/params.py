"""params
======

The grasp file format: the field's 61-D MANO parameter layout, versioned, with the hand model's name and version.

Layout of one grasp vector (61,): ``betas`` [0:10], ``global_orient`` [10:13] (axis-angle, radians), ``hand_pose``
[13:58] (axis-angle of joints 1..15, radians), ``transl`` [58:61] (metres). Files are JSON (readable, one record per
grasp) or NPZ (compact); both carry ``schema``, ``schema_version`` and ``hand_model``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.errors import InputError, SchemaError
from graspkit.geometry.meshio import save_npz_atomic, write_bytes_atomic

SCHEMA = "graspkit.grasps"
SCHEMA_VERSION = 1
LAYOUT = {"betas": (0, 10), "global_orient": (10, 13), "hand_pose": (13, 58), "transl": (58, 61)}
DIM = 61
#: The layout's groups as slices of the last axis: ``params[..., HAND_POSE]``.
BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL = (slice(*LAYOUT[k]) for k in ("betas", "global_orient", "hand_pose", "transl"))


@dataclass
class GraspSet:
    """N grasps of one hand model.

    params : (N, 61) float64, the layout above
    hand_model : {"name", "version", "side"}
    grasp_type : N names (canonical grasp types) or empty strings
    metrics : {name: (N,) float64} per-grasp measurements, units in the name (e.g. "penetration_volume_cm3")
    """

    params: np.ndarray
    hand_model: dict
    grasp_type: list[str] = field(default_factory=list)
    metrics: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        self.params = np.atleast_2d(np.asarray(self.params, dtype=np.float64))
        if self.params.shape[1] != DIM:
            raise InputError(f"grasp parameters must be (N, {DIM}), got {self.params.shape}")
        if not self.grasp_type:
            self.grasp_type = [""] * len(self.params)
        if len(self.grasp_type) != len(self.params):
            raise InputError(f"{len(self.grasp_type)} grasp types for {len(self.params)} grasps")

    def __len__(self) -> int:
        return len(self.params)

    def part(self, name: str) -> np.ndarray:
        """(N, k) slice of the layout: "betas", "global_orient", "hand_pose" or "transl"."""
        a, b = LAYOUT[name]
        return self.params[:, a:b]

    @classmethod
    def from_parts(cls, hand_model: dict, hand_pose, betas=None, global_orient=None, transl=None, **kw) -> "GraspSet":
        hp = np.atleast_2d(np.asarray(hand_pose, dtype=np.float64))
        n = len(hp)
        z = lambda k: np.zeros((n, k))  # noqa: E731
        parts = [np.atleast_2d(x) if x is not None else z(k) for x, k in ((betas, 10), (global_orient, 3), (hp, 45), (transl, 3))]
        parts = [np.broadcast_to(p, (n, p.shape[1])) for p in parts]
        return cls(np.concatenate(parts, axis=1), hand_model, **kw)

    def save(self, path: str | os.PathLike) -> Path:
        """Write .json or .npz atomically."""
        path = Path(path)
        if path.suffix.lower() == ".json":
            rec = {
                "schema": SCHEMA, "schema_version": SCHEMA_VERSION, "hand_model": self.hand_model, "layout": {k: list(v) for k, v in LAYOUT.items()},
                "units": {"global_orient": "rad (axis-angle)", "hand_pose": "rad (axis-angle)", "transl": "m", "betas": "unit variance"},
                "grasps": [
                    {"params": self.params[i].tolist(), "grasp_type": self.grasp_type[i],
                     "metrics": {k: float(v[i]) for k, v in self.metrics.items()}}
                    for i in range(len(self))
                ],
            }
            return write_bytes_atomic(path, (json.dumps(rec, indent=1) + "\n").encode())
        if path.suffix.lower() == ".npz":
            arrays = {"schema": np.array(SCHEMA), "schema_version": np.array(SCHEMA_VERSION), "params": self.params,
                      "hand_model": np.array(json.dumps(self.hand_model)), "grasp_type": np.array(self.grasp_type)}
            arrays.update({f"metric_{k}": np.asarray(v, dtype=np.float64) for k, v in self.metrics.items()})
            return save_npz_atomic(path, arrays)
        raise InputError(f"{path}: grasp files are .json or .npz")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GraspSet":
        path = Path(path)
        suffix = path.suffix.lower()
        try:
            if suffix == ".json":
                rec = json.loads(path.read_text())
                if rec.get("schema") != SCHEMA:
                    raise SchemaError(f"{path}: not a graspkit grasp file (schema {rec.get('schema')!r})")
                if int(rec["schema_version"]) > SCHEMA_VERSION:
                    raise SchemaError(f"{path}: grasp schema {rec['schema_version']} is newer than this graspkit reads; upgrade graspkit")
                g = rec["grasps"]
                keys = sorted({k for r in g for k in r.get("metrics", {})})
                return cls(np.array([r["params"] for r in g], dtype=np.float64), rec["hand_model"], [r.get("grasp_type", "") for r in g],
                           {k: np.array([r.get("metrics", {}).get(k, np.nan) for r in g]) for k in keys})
            if suffix == ".npz":
                with np.load(path, allow_pickle=False) as z:
                    if str(z["schema"]) != SCHEMA:
                        raise SchemaError(f"{path}: not a graspkit grasp file")
                    return cls(z["params"], json.loads(str(z["hand_model"])), [str(s) for s in z["grasp_type"]],
                               {k[7:]: z[k] for k in z.files if k.startswith("metric_")})
        except (OSError, ValueError, KeyError) as exc:
            raise SchemaError(f"{path}: unreadable grasp file ({type(exc).__name__}: {exc})") from exc
        raise InputError(f"{path}: grasp files are .json or .npz")


def wrist_rest(hand, betas):
    """(B, 3) tensor: the shaped rest wrist joint J_0(beta) of a ``HandModel`` for (B, 10) betas, about which
    global_orient rotates."""
    return hand.j_template[0] + betas @ hand.jointdirs[0].T


def rotate_params(params, R, hand):
    """(B, 61) tensor of grasps moved with their object by rotations R (B, 3, 3) (or one (3, 3)) about the object's
    origin: the hand's v -> R v. global_orient' = R R_go, transl' = R (J_0 + transl) - J_0."""
    from graspkit.hand.lbs import axis_angle_to_matrix, matrix_to_axis_angle

    out = params.clone()
    j0 = wrist_rest(hand, params[:, BETAS])
    out[:, GLOBAL_ORIENT] = matrix_to_axis_angle(R @ axis_angle_to_matrix(params[:, GLOBAL_ORIENT]))
    out[:, TRANSL] = (R @ (j0 + params[:, TRANSL])[..., None])[..., 0] - j0
    return out
