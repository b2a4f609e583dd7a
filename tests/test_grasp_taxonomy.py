"""The grasp type labeller (graspkit.grasp.taxonomy): Feix's coarse classes and types from the touching links and
the posed hand, on hands posed with the bundled model's canonical grasps."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspkit.grasp.taxonomy import COARSE, TYPES, coarse_class, label_grasps, type_counts
from graspkit.hand.asset import FINGER_JOINTS


def _touching(*parts: str) -> np.ndarray:
    """(1, 16) links touching: "palm", a finger (all its links), or FINGER.N (its Nth link, 1 proximal)."""
    t = np.zeros((1, 16), dtype=bool)
    for p in parts:
        if p == "palm":
            t[0, 0] = True
        elif "." in p:
            f, n = p.split(".")
            t[0, FINGER_JOINTS[f][int(n) - 1]] = True
        else:
            t[0, list(FINGER_JOINTS[p])] = True
    return t


@pytest.fixture(scope="module")
def poses():
    """Keypoints (1, 21, 3) of the bundled hand in some of its canonical grasps."""
    from graspkit.hand import HandModel

    model = HandModel(dtype=torch.float64)
    out = {}
    for name in ("medium_wrap", "power_sphere", "pinch", "tripod", "lateral_pinch"):
        pose = model.canonical_pose(name).to(torch.float64).reshape(1, 45)
        out[name] = model(hand_pose=pose).keypoints.numpy()
    return out


def test_every_type_has_a_coarse_class():
    assert set(COARSE.values()) == {"power", "intermediate", "precision"} and coarse_class("wrap") == "power"
    assert coarse_class("lateral") == "intermediate" and coarse_class("tripod") == "precision" and coarse_class("") == ""
    assert set(type_counts(["wrap", "wrap", ""])) == {*TYPES, ""} and type_counts(["wrap", "wrap", ""])["wrap"] == 2


def test_the_contacts_decide_the_class(poses):
    kp = poses["medium_wrap"]
    assert label_grasps(_touching("palm", "thumb", "index", "middle", "ring", "little"), kp) == ["wrap"]
    assert label_grasps(_touching("palm", "index", "middle", "ring"), kp) == ["hook"]  # the thumb off
    assert label_grasps(_touching("thumb.3", "index.3"), poses["pinch"]) == ["pinch"]
    assert label_grasps(_touching("thumb.3", "index.3", "middle.3"), poses["tripod"]) == ["tripod"]
    assert label_grasps(_touching("thumb.3", "index.2"), poses["lateral_pinch"]) == ["lateral"]  # the thumb on the index's side
    assert label_grasps(_touching("index.3"), kp) == [""]  # one finger alone holds nothing


def test_spread_fingers_make_a_sphere_and_parallel_ones_a_wrap(poses):
    every = _touching("palm", "thumb", "index", "middle", "ring", "little")
    assert label_grasps(every, poses["medium_wrap"]) == ["wrap"]
    assert label_grasps(every, poses["power_sphere"]) in (["power_sphere"], ["power_disk"])


def test_sample_keeps_only_the_type_asked_for(tmp_path):
    import json

    import trimesh
    from conftest import SAMPLES, run_cli

    from graspkit.errors import InputError, ResultError
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    mug = trimesh.load(SAMPLES / "mug.obj", process=False)
    wraps = sample_grasps(mug, SampleConfig(n=4, grasp_type="wrap", seed=0)).grasps
    assert 1 <= len(wraps) <= 4 and set(wraps.grasp_type) == {"wrap"}
    precise = sample_grasps(mug, SampleConfig(n=4, grasp_type="precision", seed=0)).grasps
    assert len(precise) and {coarse_class(t) for t in precise.grasp_type} == {"precision"}
    with pytest.raises(ResultError, match="none of the .* is a hook grasp"):
        sample_grasps(mug, SampleConfig(n=2, grasp_type="hook", seed=0, rank_oversample=2, type_oversample=1, retrieve=0))  # 4 candidates
    with pytest.raises(InputError, match="refined"):
        sample_grasps(mug, SampleConfig(n=2, grasp_type="wrap", refine=False))
    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--type", "tripod", "-o", tmp_path, "-q"])
    assert res.exit_code in (0, 1)
    if res.exit_code == 0:
        assert {g["grasp_type"] for g in json.loads((tmp_path / "mug.grasps.json").read_text())["grasps"]} == {"tripod"}
    assert run_cli(["sample", SAMPLES / "mug.obj", "--type", "claw", "-o", tmp_path / "x"]).exit_code == 2


def test_the_types_sample_takes_are_the_labellers():
    from graspkit.errors import InputError
    from graspkit.grasp.taxonomy import check_type

    for name in (*TYPES, "power", "intermediate", "precision"):
        assert check_type(name) == name
    with pytest.raises(InputError, match="claw.*give one of wrap"):
        check_type("claw")
