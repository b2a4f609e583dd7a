"""graspkit.hand.mirror: left-hand grasps are the mirror images of right-hand grasps of the mirrored object, for the
learned sampler, the synthesizer and the CLI (the grasp file records the side; eval poses that side)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import trimesh
from conftest import SAMPLES, run_cli

from graspkit.geometry.meshio import load_mesh
from graspkit.hand import HandModel
from graspkit.hand.mirror import OBJECT_MIRROR, left_from_right, mirror_mesh


def _posed(side, params):
    with torch.no_grad():
        out = HandModel(side=side, dtype=torch.float64).pose_grasps(torch.as_tensor(params))
    return out.vertices.numpy()


def test_left_from_right_is_the_mirror_image(rng):
    p = np.zeros((5, 61))
    p[:, :10] = rng.normal(size=(5, 10))
    p[:, 10:13] = rng.normal(size=(5, 3)) * 1.5
    p[:, 13:58] = rng.normal(size=(5, 45)) * 0.3
    p[:, 58:] = rng.normal(size=(5, 3)) * 0.1
    left = left_from_right(p, HandModel(dtype=torch.float64))
    assert np.abs(_posed("left", left) - _posed("right", p) @ OBJECT_MIRROR).max() < 1e-9
    assert np.array_equal(left[:, :10], p[:, :10])  # the same hand shape


def test_mirror_mesh_keeps_it_closed_and_outward():
    m = trimesh.creation.cone(0.03, 0.08)
    mm = mirror_mesh(m)
    assert mm.is_watertight and mm.volume == pytest.approx(m.volume) and mm.volume > 0
    assert np.allclose(mm.vertices[:, 0], -m.vertices[:, 0])


@pytest.fixture(scope="module")
def mug():
    return load_mesh(SAMPLES / "mug.obj").require_mesh()


def test_sample_left_hands_grasp_the_object(mug):
    from graspkit.geometry.solid import Solid
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    left = sample_grasps(mug, SampleConfig(n=3, seed=3, side="left"))
    right = sample_grasps(mirror_mesh(mug), SampleConfig(n=3, seed=3))
    assert left.grasps.hand_model["side"] == "left"
    vl = _posed("left", left.grasps.params)
    assert np.abs(vl - _posed("right", right.grasps.params) @ OBJECT_MIRROR).max() < 1e-9
    obj = Solid(np.asarray(mug.vertices), np.asarray(mug.faces))
    assert np.median([obj.distance(v).min() for v in vl]) < 0.005  # on the mug, not on its mirror image
    assert max(-obj.signed_distance(v).min() for v in vl) < 0.004


def test_synthesize_left(tmp_path):
    from graspkit.grasp.synth.api import synthesize
    from graspkit.grasp.synth.config import SynthConfig

    obj = trimesh.creation.capsule(0.06, 0.02)
    res = synthesize(obj, 3, seed=0, config=SynthConfig(require_hold=False, side="left"), cache_dir=str(tmp_path))
    ref = synthesize(mirror_mesh(obj), 3, seed=0, config=SynthConfig(require_hold=False), cache_dir=str(tmp_path))
    assert res.all_grasps.hand_model["side"] == "left" and len(res.all_grasps) == len(ref.all_grasps) > 0
    assert np.abs(_posed("left", res.all_grasps.params) - _posed("right", ref.all_grasps.params) @ OBJECT_MIRROR).max() < 1e-9


def test_cli_sample_side_left_is_recorded_and_evaluated_left(tmp_path):
    r = run_cli(["sample", SAMPLES / "mug.obj", "-n", "2", "--side", "left", "-o", tmp_path, "-q"])
    assert r.exit_code == 0, r.output
    rec = json.loads((tmp_path / "mug.grasps.json").read_text())
    assert rec["hand_model"]["side"] == "left"
    r = run_cli(["eval", tmp_path / "mug.grasps.json", "--object", SAMPLES / "mug.obj", "--no-sim", "--no-strict", "--protocol", "exact",
                 "-o", tmp_path / "ev", "-q"])
    assert r.exit_code == 0, r.output
    records = json.loads((tmp_path / "ev" / "mug.grasps.eval.json").read_text())["records"]
    from graspkit.metrics.evaluate import EvalConfig, evaluate_hand, prepare_object

    mug = load_mesh(SAMPLES / "mug.obj").require_mesh()
    ec = EvalConfig(volume_protocols=("exact",), simulate_gtta=False, simulate_strict=False)
    obj = prepare_object(mug, ec)
    from graspkit.hand.params import GraspSet

    hv = _posed("left", GraspSet.load(tmp_path / "mug.grasps.json").params)
    faces = HandModel(side="left").faces.numpy()
    for i, r in enumerate(records):  # eval posed the left hand the file names, not a right hand
        want = evaluate_hand(hv[i], faces, obj, ec)
        assert r["penetration_volume_cm3[exact]"] == pytest.approx(want["penetration_volume_cm3[exact]"], rel=1e-6, abs=1e-9)
        assert r["contact[gtta]"]
    assert _hand_cli_writes_left_hands(tmp_path, hv)
    assert run_cli(["sample", SAMPLES / "mug.obj", "--side", "middle", "-o", tmp_path / "x"]).exit_code == 2


def _hand_cli_writes_left_hands(tmp_path, hv) -> bool:
    """graspkit hand writes the left hands the file records (not right hands of the same parameters)."""
    r = run_cli(["hand", tmp_path / "mug.grasps.json", "-o", tmp_path / "hands", "-q"])
    assert r.exit_code == 0, r.output
    for i in range(len(hv)):
        got = np.asarray(trimesh.load(tmp_path / "hands" / f"mug.grasps.hand_{i:03d}.ply", process=False).vertices)
        assert np.abs(got - hv[i]).max() < 1e-6
    return True
