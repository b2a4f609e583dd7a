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
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspkit.errors import InputError, SchemaError
from graspkit.geometry.meshio import UNIT_SCALE, save_npz_atomic, write_bytes_atomic

SCHEMA = "graspkit.grasps"
SCHEMA_VERSION = 1
LAYOUT = {"betas": (0, 10), "global_orient": (10, 13), "hand_pose": (13, 58), "transl": (58, 61)}
DIM = 61
#: The units a grasp file may declare: ``units.transl`` in m, cm or mm (``UNIT_SCALE``, the mesh loader's) is
#: converted to metres on load; angles must be radians and betas unit variances; anything else is refused.
ANGLE_UNITS = ("rad", "rad (axis-angle)")
BETA_UNITS = ("unit variance",)
#: The range a hand can take: |betas| (unit variances), a rotation's axis-angle norm (radians; one turn is 2 pi), a
#: translation component (metres from the object's origin). Parameters beyond it are refused on load, not posed.
LIMITS = {"betas": 10.0, "rotation_rad": 4 * np.pi, "transl_m": 1000.0}
#: The layout's groups as slices of the last axis: ``params[..., HAND_POSE]``.
BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL = (slice(*LAYOUT[k]) for k in ("betas", "global_orient", "hand_pose", "transl"))


@dataclass
class GraspSet:
    """N grasps of one hand model.

    params : (N, 61) float64, the layout above
    hand_model : {"name", "version", "side"}
    grasp_type : N names (canonical grasp types) or empty strings
    metrics : {name: (N,) float64} per-grasp measurements, units in the name (e.g. "penetration_volume_cm3")
    source : the object the grasps were made for, as read: {"file", "units", "scale_to_m"}
        (``graspkit.geometry.meshio.LoadedMesh.units_record``); empty when unknown
    """

    params: np.ndarray
    hand_model: dict
    grasp_type: list[str] = field(default_factory=list)
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    def __post_init__(self):
        self.params = np.atleast_2d(np.asarray(self.params, dtype=np.float64))
        if self.params.size == 0:
            self.params = self.params.reshape(0, DIM)
        if self.params.shape[1] != DIM:
            raise InputError(f"grasp parameters must be (N, {DIM}), got {self.params.shape}")
        if not self.grasp_type:
            self.grasp_type = [""] * len(self.params)
        if len(self.grasp_type) != len(self.params):
            raise InputError(f"{len(self.grasp_type)} grasp types for {len(self.params)} grasps")

    def __len__(self) -> int:
        return len(self.params)

    def subset(self, index) -> "GraspSet":
        """The grasps at ``index`` (a (N,) bool mask, indices or a slice), with their types, metrics and source."""
        idx = np.arange(len(self))[index]
        return GraspSet(self.params[idx], self.hand_model, [self.grasp_type[i] for i in idx],
                        {k: np.asarray(v)[idx] for k, v in self.metrics.items()}, dict(self.source))

    @classmethod
    def concat(cls, sets: list["GraspSet"]) -> "GraspSet | None":
        """One GraspSet of several of the same hand, in order (metrics: the names every set has), or None for none."""
        sets = [g for g in sets if g is not None and len(g)]
        if not sets:
            return None
        keys = [k for k in sets[0].metrics if all(k in g.metrics for g in sets)]
        return cls(np.concatenate([g.params for g in sets]), sets[0].hand_model, [t for g in sets for t in g.grasp_type],
                   {k: np.concatenate([np.asarray(g.metrics[k], dtype=np.float64) for g in sets]) for k in keys})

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
                **({"source": self.source} if self.source else {}),
            }
            return write_bytes_atomic(path, (json.dumps(rec, indent=1) + "\n").encode())
        if path.suffix.lower() == ".npz":
            arrays = {"schema": np.array(SCHEMA), "schema_version": np.array(SCHEMA_VERSION), "params": self.params,
                      "hand_model": np.array(json.dumps(self.hand_model)), "grasp_type": np.array(self.grasp_type)}
            arrays.update({f"metric_{k}": np.asarray(v, dtype=np.float64) for k, v in self.metrics.items()})
            if self.source:
                arrays["source"] = np.array(json.dumps(self.source))
            return save_npz_atomic(path, arrays)
        raise InputError(f"{path}: grasp files are .json or .npz")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GraspSet":
        """A grasp file (.json or .npz), checked: the schema, the layout and units it declares (``units.transl`` in
        cm or mm converted to metres), and every grasp's parameters finite and in the range a hand can take
        (``LIMITS``); a file that breaks any of these is refused naming the file, the grasp's index and the field."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".json", ".npz"):
            raise InputError(f"{path}: grasp files are .json or .npz")
        try:
            if suffix == ".json":
                return _from_json(path, json.loads(path.read_text()))
            with np.load(path, allow_pickle=False) as z:
                if "schema" not in z.files or str(z["schema"]) != SCHEMA:
                    raise SchemaError(f"{path}: not a graspkit grasp file")
                if "params" not in z.files or "hand_model" not in z.files:
                    raise SchemaError(f"{path}: a grasp file needs 'params' and 'hand_model'")
                params = _checked_params(path, np.asarray(z["params"]))
                hand_model = _hand_model(path, json.loads(str(z["hand_model"])))
                types = [str(s) for s in z["grasp_type"]] if "grasp_type" in z.files else []
                source = _source(json.loads(str(z["source"]))) if "source" in z.files else {}
                return cls(params, hand_model, types, {k[7:]: np.asarray(z[k], dtype=np.float64) for k in z.files if k.startswith("metric_")},
                           source)
        except RecursionError:
            raise SchemaError(f"{path}: unreadable grasp file (nested too deep)") from None
        except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile, zlib.error) as exc:  # a broken or truncated file
            raise SchemaError(f"{path}: unreadable grasp file ({type(exc).__name__}: {exc})") from exc


def _hand_model(path: Path, hand_model) -> dict:
    if not isinstance(hand_model, dict) or not isinstance(hand_model.get("name", ""), str):
        raise SchemaError(f"{path}: 'hand_model' must be an object with the hand model's name, version and side")
    if hand_model.get("side", "right") not in ("right", "left"):
        raise SchemaError(f"{path}: hand_model.side {hand_model.get('side')!r}: use right or left")
    return hand_model


def _from_json(path: Path, rec) -> GraspSet:
    """A ``GraspSet`` of a parsed JSON grasp file, checked (see ``GraspSet.load``)."""
    if not isinstance(rec, dict) or rec.get("schema") != SCHEMA:
        schema = rec.get("schema") if isinstance(rec, dict) else type(rec).__name__
        raise SchemaError(f"{path}: not a graspkit grasp file (schema {schema!r})")
    version = rec.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise SchemaError(f"{path}: schema_version {version!r} is not a whole number")
    if version > SCHEMA_VERSION:
        raise SchemaError(f"{path}: grasp schema {version} is newer than this graspkit reads; upgrade graspkit")
    layout = rec.get("layout")
    if layout is not None and layout != {k: list(v) for k, v in LAYOUT.items()}:
        raise SchemaError(f"{path}: declares the layout {layout!r}; graspkit reads the 61-D MANO layout {LAYOUT}")
    scale = _units(path, rec.get("units"))
    grasps = rec.get("grasps")
    if not isinstance(grasps, list):
        raise SchemaError(f"{path}: 'grasps' must be a list of grasps, not {type(grasps).__name__}")
    rows, types, metrics = [], [], []
    for i, g in enumerate(grasps):
        if not isinstance(g, dict) or not isinstance(g.get("params"), list):
            raise SchemaError(f"{path}: grasp {i} is not an object with a 'params' list")
        if len(g["params"]) != DIM or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in g["params"]):
            raise SchemaError(f"{path}: grasp {i}: 'params' must be {DIM} numbers ({LAYOUT})")
        gt, m = g.get("grasp_type", ""), g.get("metrics", {})
        if not isinstance(gt, str) or not isinstance(m, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in m.values()):
            raise SchemaError(f"{path}: grasp {i}: 'grasp_type' must be a name and 'metrics' numbers by name")
        rows.append(g["params"])
        types.append(gt)
        metrics.append(m)
    params = np.array(rows, dtype=np.float64).reshape(-1, DIM)
    params[:, TRANSL] *= scale
    params = _checked_params(path, params)
    keys = sorted({k for m in metrics for k in m})
    return GraspSet(params, _hand_model(path, rec.get("hand_model")), types, {k: np.array([m.get(k, np.nan) for m in metrics], dtype=np.float64) for k in keys},
                    _source(rec.get("source")))


def _source(source) -> dict:
    """A file's ``source`` record as it is when it is an object of short fields, else nothing (it informs, never
    changes, how the grasps are read)."""
    if not isinstance(source, dict):
        return {}
    return {str(k): v for k, v in list(source.items())[:16] if isinstance(v, (str, int, float)) and not isinstance(v, bool) and len(str(v)) < 4096}


def _units(path: Path, units) -> float:
    """The factor taking a file's declared translation unit to metres; other units than graspkit's are refused."""
    if units is None:
        return 1.0
    if not isinstance(units, dict):
        raise SchemaError(f"{path}: 'units' must be an object of the layout's groups")
    transl = units.get("transl", "m")
    if transl not in UNIT_SCALE:
        raise SchemaError(f"{path}: units.transl {transl!r}: use m, cm or mm")
    for group in ("global_orient", "hand_pose"):
        if units.get(group, "rad") not in ANGLE_UNITS:
            raise SchemaError(f"{path}: units.{group} {units.get(group)!r}: graspkit reads axis-angle in radians")
    if units.get("betas", "unit variance") not in BETA_UNITS:
        raise SchemaError(f"{path}: units.betas {units.get('betas')!r}: graspkit reads unit-variance shape coefficients")
    return UNIT_SCALE[transl]


def _checked_params(path: Path, params: np.ndarray) -> np.ndarray:
    """(N, 61) float64 ``params`` of a grasp file, or a ``SchemaError`` naming the first grasp that is not a hand."""
    if params.dtype == bool or not np.issubdtype(params.dtype, np.number):
        raise SchemaError(f"{path}: grasp parameters must be numbers, not {params.dtype}")
    params = np.asarray(params, dtype=np.float64)
    if params.size == 0:
        raise SchemaError(f"{path}: the file has no grasps")
    if params.ndim != 2 or params.shape[1] != DIM:
        raise SchemaError(f"{path}: grasp parameters must be (N, {DIM}) in the 61-D MANO layout, got {params.shape}")
    if not np.isfinite(params.sum()):  # one pass; the element-wise search only when something is off (or overflows)
        bad = ~np.isfinite(params)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise SchemaError(f"{path}: grasp {i}: {_field(j)} is {params[i, j]}; every parameter must be finite")
    with np.errstate(over="ignore"):  # a square of 1e300 overflows to inf, and is refused as such
        rot = params[:, GLOBAL_ORIENT.start:HAND_POSE.stop].reshape(len(params), -1, 3)
        rot2 = np.einsum("nij,nij->ni", rot, rot).max(1)  # (N,) the largest squared axis-angle, radians squared
    checks = [(np.abs(params[:, BETAS]).max(1), LIMITS["betas"], "betas", "", False),
              (rot2, LIMITS["rotation_rad"] ** 2, "a joint's axis-angle", " rad", True),
              (np.abs(params[:, TRANSL]).max(1), LIMITS["transl_m"], "transl", " m", False)]
    for value, limit, name, unit, squared in checks:
        over = np.flatnonzero(value > limit)
        if len(over):
            i = int(over[0])
            v, lim = (np.sqrt(value[i]), np.sqrt(limit)) if squared else (value[i], limit)
            raise SchemaError(f"{path}: grasp {i}: {name} of {v:.4g}{unit} is beyond what a hand can take (at most {lim:g}{unit}); "
                              "check the file's units and layout")
    return params


def _field(j: int) -> str:
    for name, (a, b) in LAYOUT.items():
        if a <= j < b:
            return f"{name}[{j - a}]"
    return f"params[{j}]"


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
