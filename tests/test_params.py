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
