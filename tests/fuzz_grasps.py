"""A seeded corpus of malformed, hostile and good grasp files (and model files), for the fuzz tests
(tests/test_fuzz_readers.py).

``make_grasp_corpus(folder, seed)`` writes one file of every kind below and returns ``{file name: expectation}``:
"good" (must be read), "bad" (must be refused in one line, never reported ok) or "either" (legitimate either way;
must not crash). Good files hold grasps of the sample mug's validated canonical grasps (``samples/hand_press.json``).
"""

from __future__ import annotations

import copy
import io
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

SAMPLES = Path(__file__).resolve().parents[1] / "samples"


def _base() -> dict:
    return json.loads((SAMPLES / "hand_press.json").read_text())


def _with(edit: Callable[[dict], object]) -> Callable[[np.random.Generator], str]:
    """A JSON grasp file: the base record, edited in place by ``edit`` (its return value is ignored)."""
    def write(rng):
        rec = _base()
        edit(rec)
        return json.dumps(rec)
    return write


def _param(i: int, value) -> Callable[[dict], None]:
    def edit(rec):
        rec["grasps"][0]["params"][i] = value
    return edit


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _npz_base(rng, **change) -> bytes:
    rec = _base()
    params = np.array([g["params"] for g in rec["grasps"]], dtype=np.float64)
    arrays = {"schema": np.array("graspkit.grasps"), "schema_version": np.array(1), "params": params,
              "hand_model": np.array(json.dumps(rec["hand_model"])), "grasp_type": np.array([""] * len(params))}
    arrays.update(change)
    return _npz({k: v for k, v in arrays.items() if v is not None})


def _mm(rec):
    rec["units"]["transl"] = "mm"
    for g in rec["grasps"]:
        g["params"][58:61] = [x * 1000 for x in g["params"][58:61]]


def _cm(rec):
    rec["units"]["transl"] = "cm"
    for g in rec["grasps"]:
        g["params"][58:61] = [x * 100 for x in g["params"][58:61]]


def _side(rec, side):
    rec["hand_model"]["side"] = side


def _many(rec):
    rec["grasps"] = [copy.deepcopy(rec["grasps"][0]) for _ in range(200)]


def grasp_kinds() -> dict[str, tuple[str, str, Callable]]:
    """kind -> (file name, expectation, writer(rng) -> bytes | str)."""
    nan = float("nan")
    return {
        # good controls and their legitimate neighbours
        "good_json": ("good.json", "good", _with(lambda r: None)),
        "good_npz": ("good_npz.npz", "good", lambda rng: _npz_base(rng)),
        "good_mm": ("good_mm.json", "good", _with(_mm)),  # declared millimetres: converted on load
        "good_cm": ("good_cm.json", "good", _with(_cm)),
        "good_no_units": ("good_no_units.json", "good", _with(lambda r: r.pop("units"))),
        "good_no_layout": ("good_no_layout.json", "good", _with(lambda r: r.pop("layout"))),
        "good_left": ("good_left.json", "good", _with(lambda r: _side(r, "left"))),
        "good_unicode": ("griff ü 手.json", "good", _with(lambda r: None)),
        "good_many": ("good_many.json", "good", _with(_many)),
        "good_extra_field": ("good_extra.json", "good", _with(lambda r: r.update(note="made by hand"))),
        "bom": ("bom.json", "either", lambda rng: "\ufeff" + _with(lambda r: None)(rng)),
        "hand_mano": ("made_with_mano.json", "bad", _with(lambda r: r["hand_model"].update(name="mano"))),  # not the bundled hand
        # not a grasp file at all
        "empty": ("empty.json", "bad", lambda rng: b""),
        "random_bytes": ("random.json", "bad", lambda rng: rng.bytes(512)),
        "invalid_utf8": ("latin1.json", "bad", lambda rng: b'{"schema": "graspkit.grasps", "x": "\xff\xfe"}'),
        "truncated": ("truncated.json", "bad", lambda rng: _with(lambda r: None)(rng)[: 300]),
        "top_list": ("top_list.json", "bad", lambda rng: "[1, 2, 3]"),
        "top_null": ("top_null.json", "bad", lambda rng: "null"),
        "top_string": ("top_string.json", "bad", lambda rng: '"grasps"'),
        "deep": ("deep.json", "bad", lambda rng: "[" * 100_000 + "]" * 100_000),
        "deep_in_grasps": ("deep_in.json", "bad", _with(lambda r: r.update(grasps=json.loads("[" * 500 + "]" * 500)))),
        "schema_wrong": ("schema_wrong.json", "bad", _with(lambda r: r.update(schema="graspkit.eval"))),
        "schema_missing": ("schema_missing.json", "bad", _with(lambda r: r.pop("schema"))),
        "schema_future": ("schema_future.json", "bad", _with(lambda r: r.update(schema_version=999))),
        "schema_version_text": ("schema_abc.json", "bad", _with(lambda r: r.update(schema_version="abc"))),
        # the grasps list
        "grasps_dict": ("grasps_dict.json", "bad", _with(lambda r: r.update(grasps={"0": r["grasps"][0]}))),
        "grasps_missing": ("grasps_missing.json", "bad", _with(lambda r: r.pop("grasps"))),
        "grasps_empty": ("grasps_empty.json", "bad", _with(lambda r: r.update(grasps=[]))),
        "grasp_not_object": ("grasp_number.json", "bad", _with(lambda r: r.update(grasps=[1, 2]))),
        "params_missing": ("params_missing.json", "bad", _with(lambda r: r["grasps"][0].pop("params"))),
        "params_short": ("params_60.json", "bad", _with(lambda r: r["grasps"][0]["params"].pop())),
        "params_long": ("params_62.json", "bad", _with(lambda r: r["grasps"][0]["params"].append(0.0))),
        "params_strings": ("params_strings.json", "bad", _with(lambda r: r["grasps"][0].update(params=[str(x) for x in r["grasps"][0]["params"]]))),
        "params_bools": ("params_bools.json", "bad", _with(lambda r: r["grasps"][0].update(params=[True] * 61))),
        "params_null": ("params_null.json", "bad", _with(_param(20, None))),
        "params_nested": ("params_nested.json", "bad", _with(lambda r: r["grasps"][0].update(params=[r["grasps"][0]["params"]]))),
        "params_nan": ("params_nan.json", "bad", _with(_param(30, nan))),
        "params_inf": ("params_inf.json", "bad", _with(_param(59, float("inf")))),
        "transl_1e300": ("transl_1e300.json", "bad", _with(_param(58, 1e300))),
        "transl_5km": ("transl_5km.json", "bad", _with(_param(60, 5000.0))),
        "betas_1e6": ("betas_1e6.json", "bad", _with(_param(0, 1e6))),
        "rotation_1e4": ("rotation_1e4.json", "bad", _with(_param(11, 1e4))),
        "pose_1e3": ("pose_1e3.json", "bad", _with(_param(40, 1e3))),
        # what the file declares
        "units_furlong": ("units_furlong.json", "bad", _with(lambda r: r["units"].update(transl="furlong"))),
        "units_degrees": ("units_degrees.json", "bad", _with(lambda r: r["units"].update(hand_pose="deg"))),
        "units_list": ("units_list.json", "bad", _with(lambda r: r.update(units=["m"]))),
        "layout_bogus": ("layout_bogus.json", "bad", _with(lambda r: r.update(layout={"transl": [0, 3]}))),
        "hand_model_missing": ("hand_missing.json", "bad", _with(lambda r: r.pop("hand_model"))),
        "hand_model_list": ("hand_list.json", "bad", _with(lambda r: r.update(hand_model=["graspkit-hand"]))),
        "hand_model_side": ("hand_side.json", "bad", _with(lambda r: _side(r, "middle"))),
        "hand_model_unknown": ("hand_unknown.json", "bad", _with(lambda r: r["hand_model"].update(name="robot-gripper"))),
        "grasp_type_number": ("type_number.json", "bad", _with(lambda r: r["grasps"][0].update(grasp_type=7))),
        "metrics_text": ("metrics_text.json", "bad", _with(lambda r: r["grasps"][0].update(metrics={"q": "high"}))),
        # NPZ
        "npz_random": ("random.npz", "bad", lambda rng: rng.bytes(400)),
        "npz_truncated": ("truncated.npz", "bad", lambda rng: _npz_base(rng)[:200]),
        "npz_no_params": ("npz_no_params.npz", "bad", lambda rng: _npz_base(rng, params=None)),
        "npz_shape": ("npz_shape.npz", "bad", lambda rng: _npz_base(rng, params=np.zeros((2, 60)))),
        "npz_empty": ("npz_empty.npz", "bad", lambda rng: _npz_base(rng, params=np.zeros((0, 61)), grasp_type=np.array([], dtype=str))),
        "npz_nan": ("npz_nan.npz", "bad", lambda rng: _npz_base(rng, params=np.full((1, 61), np.nan), grasp_type=np.array([""]))),
        "npz_pickle": ("npz_pickle.npz", "bad", lambda rng: _npz_base(rng, params=np.array([{"evil": 1}], dtype=object))),
        "npz_hand_model": ("npz_hand_model.npz", "bad", lambda rng: _npz_base(rng, hand_model=np.array("{not json"))),
        "npz_schema": ("npz_schema.npz", "bad", lambda rng: _npz_base(rng, schema=np.array("graspkit.voxels"))),
        "npz_int8": ("npz_int8.npz", "either", lambda rng: _npz_base(rng, params=np.zeros((1, 61), dtype=np.int8), grasp_type=np.array([""]))),
    }


#: Files ``info`` may describe as what they are (JSON, an .npz, a grasp file of another hand) rather than refuse:
#: it reads any file; the other readers must refuse them as grasp files.
INFO_EITHER = {"top_list.json", "top_null.json", "top_string.json", "schema_wrong.json", "schema_missing.json", "npz_schema.npz",
               "made_with_mano.json", "hand_unknown.json"}


def make_grasp_corpus(folder: Path, seed: int = 0) -> dict[str, str]:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    out = {}
    for name, expect, write in grasp_kinds().values():
        data = write(rng)
        (folder / name).write_bytes(data.encode() if isinstance(data, str) else data)
        out[name] = expect
    return out
