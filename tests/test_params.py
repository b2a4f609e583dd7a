from __future__ import annotations

import json

import numpy as np
import pytest

from graspkit.errors import InputError, SchemaError
from graspkit.hand.params import LAYOUT, GraspSet

HM = {"name": "graspkit-hand", "version": "1.0", "side": "right"}


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_roundtrip(tmp_path, suffix, rng):
    gs = GraspSet(rng.normal(size=(3, 61)), HM, ["pinch", "disk", ""], {"penetration_volume_cm3": np.array([0.1, 0.2, 0.3])})
    back = GraspSet.load(gs.save(tmp_path / f"g{suffix}"))
    assert np.allclose(back.params, gs.params) and back.hand_model == HM and back.grasp_type == gs.grasp_type
    assert np.allclose(back.metrics["penetration_volume_cm3"], [0.1, 0.2, 0.3])


def test_layout_and_parts(rng):
    hp, t = rng.normal(size=(2, 45)), rng.normal(size=(2, 3))
    gs = GraspSet.from_parts(HM, hp, transl=t)
    assert np.array_equal(gs.part("hand_pose"), hp) and np.array_equal(gs.part("transl"), t)
    assert np.array_equal(gs.params[:, 58:61], t) and LAYOUT["betas"] == (0, 10)
    assert not gs.part("betas").any()


def test_json_is_versioned_and_readable(tmp_path):
    p = GraspSet.from_parts(HM, np.zeros((1, 45))).save(tmp_path / "g.json")
    rec = json.loads(p.read_text())
    assert rec["schema"] == "graspkit.grasps" and rec["schema_version"] == 1 and rec["hand_model"]["name"] == "graspkit-hand"
    assert len(rec["grasps"][0]["params"]) == 61


def test_errors(tmp_path):
    with pytest.raises(InputError):
        GraspSet(np.zeros((2, 60)), HM)
    p = tmp_path / "x.json"
    p.write_text(json.dumps({"schema": "other"}))
    with pytest.raises(SchemaError):
        GraspSet.load(p)


def _file(tmp_path, **changes):
    """A valid one-grasp JSON grasp file with ``changes`` applied to its record (``grasps=...`` replaces the list)."""
    good = GraspSet(np.zeros((1, 61)), {"name": "graspkit-hand", "version": "1", "side": "right"})
    path = good.save(tmp_path / "g.json")
    rec = json.loads(path.read_text())
    rec.update(changes)
    path.write_text(json.dumps(rec))
    return path


def _params(**at) -> list:
    p = [0.0] * 61
    for i, v in at.items():
        p[int(i[1:])] = v
    return p


@pytest.mark.parametrize("params, says", [
    (_params(p58=float("nan")), "grasp 0: transl[0] is nan"),
    (_params(p13=float("inf")), "grasp 0: hand_pose[0] is inf"),
    (_params(p60=1e300), "transl of 1e+300 m is beyond"),
    (_params(p0=1e6), "betas of 1e+06 is beyond"),
    (_params(p10=100.0), "axis-angle of 100 rad is beyond"),
    ([True] * 61, "must be 61 numbers"),
    ([0.0] * 60, "must be 61 numbers"),
])
def test_a_grasp_no_hand_can_take_is_refused_by_its_index(tmp_path, params, says):
    path = _file(tmp_path, grasps=[{"params": [0.0] * 61}, {"params": params}] if "grasp 0" not in says else [{"params": params}])
    with pytest.raises(SchemaError, match="grasp [01]") as exc:
        GraspSet.load(path)
    assert says.split(": ", 1)[-1] in str(exc.value) and str(path) in str(exc.value)


@pytest.mark.parametrize("record, says", [
    ([1, 2, 3], "not a graspkit grasp file"),
    (None, "not a graspkit grasp file"),
    ("deep", "nested too deep"),
])
def test_a_file_that_is_not_a_grasp_record_is_refused(tmp_path, record, says):
    path = tmp_path / "g.json"
    path.write_text("[" * 100_000 + "]" * 100_000 if record == "deep" else json.dumps(record))
    with pytest.raises(SchemaError, match=says):
        GraspSet.load(path)


@pytest.mark.parametrize("changes, says", [
    ({"grasps": []}, "has no grasps"),
    ({"grasps": {"params": [0.0] * 61}}, "'grasps' must be a list"),
    ({"layout": {"bogus": [0, 61]}}, "declares the layout"),
    ({"units": {"transl": "furlong"}}, "units.transl 'furlong'"),
    ({"units": {"hand_pose": "deg"}}, "units.hand_pose 'deg'"),
    ({"hand_model": "mano"}, "'hand_model' must be an object"),
    ({"hand_model": {"name": "x", "side": "up"}}, "hand_model.side"),
    ({"schema_version": "abc"}, "schema_version 'abc'"),
])
def test_declarations_graspkit_cannot_honour_are_refused(tmp_path, changes, says):
    with pytest.raises(SchemaError, match=says):
        GraspSet.load(_file(tmp_path, **changes))


def test_a_translation_in_millimetres_is_read_in_metres(tmp_path):
    g = GraspSet.load(_file(tmp_path, units={"transl": "mm"}, grasps=[{"params": _params(p58=120.0, p60=-5.0)}]))
    np.testing.assert_allclose(g.params[0, 58:61], [0.12, 0.0, -0.005])


def test_an_npz_grasp_file_is_checked_too(tmp_path):
    good = GraspSet(np.zeros((2, 61)), {"name": "graspkit-hand", "version": "1", "side": "right"})
    path = good.save(tmp_path / "g.npz")
    assert len(GraspSet.load(path)) == 2
    with np.load(path) as z:
        arrays = dict(z)
    arrays["params"] = np.full((2, 61), np.nan)
    np.savez(path, **arrays)
    with pytest.raises(SchemaError, match="grasp 0: betas\\[0\\] is nan"):
        GraspSet.load(path)


def test_an_empty_grasp_set_says_so():
    g = GraspSet(np.zeros((0, 61)), {"name": "x"})
    assert len(g) == 0 and g.params.shape == (0, 61)
    assert GraspSet([], {"name": "x"}).params.shape == (0, 61)


@pytest.mark.parametrize("suffix", [".json", ".npz"])
def test_the_source_units_travel_with_the_grasps(tmp_path, suffix, rng):
    g = GraspSet(rng.normal(size=(2, 61)) * 0.1, {"name": "graspkit-hand", "version": "1.0", "side": "right"},
                 source={"file": "mug_mm.obj", "units": "mm", "scale_to_m": 0.001})
    back = GraspSet.load(g.save(tmp_path / f"g{suffix}"))
    assert back.source == {"file": "mug_mm.obj", "units": "mm", "scale_to_m": 0.001}
    assert GraspSet.load(GraspSet(g.params, g.hand_model).save(tmp_path / f"plain{suffix}")).source == {}


def test_grasps_of_another_hand_model_are_refused_when_posed(tmp_path):
    from graspkit.errors import InputError as Refused
    from graspkit.hand import hand_for_grasps

    assert hand_for_grasps({"name": "graspkit-hand", "side": "left"}).side == "left"
    with pytest.raises(Refused, match="'mano'.*--hand mano:PATH"):
        hand_for_grasps({"name": "mano", "side": "right"}, source="g.json")
    with pytest.raises(Refused, match="robot-gripper"):
        hand_for_grasps({"name": "robot-gripper"})


def test_subset_keeps_each_grasp_with_its_type_metrics_and_source():
    from graspkit.hand.params import GraspSet

    rng = np.random.default_rng(0)
    g = GraspSet(rng.normal(size=(4, 61)), {"name": "graspkit-hand", "version": "1.0", "side": "right"}, ["wrap", "pinch", "", "hook"],
                 {"a": np.arange(4.0)}, {"file": "mug.obj", "units": "m", "scale_to_m": 1.0})
    for index, want in ((np.array([True, False, True, False]), [0, 2]), ([3, 1], [3, 1]), (slice(2), [0, 1])):
        s = g.subset(index)
        assert np.array_equal(s.params, g.params[want]) and s.grasp_type == [g.grasp_type[i] for i in want]
        assert s.metrics["a"].tolist() == [float(i) for i in want] and s.source == g.source
