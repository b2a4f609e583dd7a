"""mano
====

Read a user's own ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` without chumpy and turn it into a :class:`HandAsset`.
MANO's weights are licensed by MPI: graspkit never ships or downloads them; pass your own file (``--hand mano:PATH``).

The pickles were written by Python 2 with chumpy arrays (``chumpy.ch.Ch``) and a scipy sparse ``J_regressor``. A
restricted unpickler admits only numpy, scipy.sparse and chumpy classes; chumpy objects become stand-ins whose array
(their ``x`` attribute) is read out, so nothing of chumpy is executed and no other code can be loaded.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path

import numpy as np

from graspkit.errors import ModelAssetError
from graspkit.hand.anatomy import joint_frames, limits_radians
from graspkit.hand.asset import FINGER_JOINTS, FINGERS, HandAsset

#: The classic fingertip vertices of MANO's 778-vertex mesh (ObMan's 'tips' contact zones): thumb, index, middle,
#: ring, little.
MANO_TIPS = (745, 317, 444, 556, 673)
#: Keys a MANO pickle must hold.
MANO_KEYS = ("v_template", "f", "weights", "shapedirs", "posedirs", "J_regressor", "kintree_table", "hands_components", "hands_mean")


#: Data constructors a pickle may name (chumpy keeps sets and dicts of bookkeeping beside its arrays).
_SAFE_BUILTINS = frozenset({"object", "set", "frozenset", "list", "dict", "tuple", "slice", "complex", "bytearray", "int", "float", "bool", "str"})


class _ChumpyStandIn:
    """Replaces any chumpy class while unpickling; keeps the pickled state, whose ``x`` is the array."""

    def __init__(self, *args, **kwargs):
        self._args = args

    def __setstate__(self, state):
        self.__dict__.update(state if isinstance(state, dict) else {"_state": state})

    def __array__(self, dtype=None, copy=None):
        x = self.__dict__.get("x")
        if x is None:
            raise ModelAssetError("a chumpy object in the MANO file has no array value 'x'")
        return np.asarray(x, dtype=dtype)


class _RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if module.startswith("chumpy"):
            return _ChumpyStandIn
        if module in ("copy_reg", "copyreg") and name == "_reconstructor":
            import copyreg

            return copyreg._reconstructor
        if module == "_codecs" and name == "encode":
            import codecs

            return codecs.encode  # how protocol-2 pickles written by Python 3 store array bytes
        if module == "__builtin__" or module == "builtins":
            if name in _SAFE_BUILTINS:
                import builtins

                return getattr(builtins, name)
            raise pickle.UnpicklingError(f"builtin {name!r} is not allowed in a MANO file")
        if module.startswith("numpy"):
            module = module.replace("numpy.core", "numpy._core") if module.startswith("numpy.core") else module
            return super().find_class(module, name)
        if module.startswith("scipy.sparse"):
            import scipy.sparse

            return getattr(scipy.sparse, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in a MANO file")


def _array(x) -> np.ndarray:
    if hasattr(x, "toarray"):
        return np.asarray(x.toarray())
    return np.asarray(x)


def read_mano_pickle(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The arrays of a MANO pickle as numpy (J_regressor dense), without importing chumpy."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ModelAssetError(f"{path}: cannot read the MANO file ({exc.strerror or exc})") from exc
    try:
        data = _RestrictedUnpickler(io.BytesIO(raw), encoding="latin1").load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError) as exc:
        raise ModelAssetError(f"{path}: not a MANO model pickle ({exc})") from exc
    if not isinstance(data, dict):
        raise ModelAssetError(f"{path}: not a MANO model pickle (holds a {type(data).__name__})")
    missing = [k for k in MANO_KEYS if k not in data]
    if missing:
        raise ModelAssetError(f"{path}: not a MANO model pickle (missing {', '.join(missing)})")
    return {k: _array(v) for k, v in data.items() if k in MANO_KEYS or k in ("J",)}


def asset_from_mano(path: str | os.PathLike) -> tuple[HandAsset, dict]:
    """Convert a MANO pickle to a HandAsset (joints from J_regressor, jointdirs = J_regressor @ shapedirs: exact).

    Returns (asset, extra) with extra = {"hands_components": (45, 45), "hands_mean": (45,), "side": "right"|"left"}.
    """
    d = read_mano_pickle(path)
    v = d["v_template"].astype(np.float64)  # (778, 3)
    Jr = d["J_regressor"].astype(np.float64)  # (16, 778)
    shapedirs = d["shapedirs"].astype(np.float64)  # (778, 3, 10)
    if v.ndim != 2 or v.shape[1] != 3 or Jr.shape != (16, len(v)) or shapedirs.shape[:2] != v.shape:
        raise ModelAssetError(f"{path}: MANO arrays have unexpected shapes (v_template {v.shape}, J_regressor {Jr.shape})")
    parents = d["kintree_table"][0].astype(np.int64)
    from graspkit.hand.asset import PARENTS

    if parents.shape != (16,) or not np.array_equal(parents[1:], PARENTS[1:]):
        raise ModelAssetError(f"{path}: kinematic tree {parents.tolist()} is not MANO's")
    j = Jr @ v
    jointdirs = np.einsum("jv,vdk->jdk", Jr, shapedirs)
    tips = np.array(MANO_TIPS if len(v) == 778 else [int(np.argmax(np.linalg.norm(v - j[c[-1]], axis=1))) for c in
                                                     (FINGER_JOINTS[f] for f in FINGERS)], dtype=np.int64)
    weights = d["weights"].astype(np.float64)
    groups = np.stack([weights[:, 0]] + [weights[:, list(FINGER_JOINTS[f])].sum(1) for f in FINGERS], axis=1)
    side = "left" if "LEFT" in Path(path).name.upper() else "right"
    asset = HandAsset(
        v_template=v, faces=d["f"].astype(np.int64), weights=weights, shapedirs=shapedirs, j_template=j, jointdirs=jointdirs, tips=tips,
        parts=groups.argmax(1).astype(np.int64), contact_prior=np.zeros(0, dtype=np.int64), joint_frames=joint_frames(j, v[tips]),
        limits=limits_radians(), posedirs=d["posedirs"].astype(np.float64),
        meta={"name": "mano", "version": "1.2", "side": side, "source": str(path), "units": "metres", "license": "MANO licence (the user's own file)"},
    )
    asset.validate(str(path))
    return asset, {"hands_components": d["hands_components"].astype(np.float64), "hands_mean": d["hands_mean"].astype(np.float64), "side": side}
