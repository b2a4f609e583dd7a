"""graspkit.grasp.learned.retrieve: the descriptor ignores rotations, the alignment finds the rotation that moved an object,
retrieved grasps move with their object, a library survives its file, and the shipped one feeds the sampler."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from graspkit.grasp.learned.data import GraspData, ObjectCloud
from graspkit.grasp.learned.retrieve import align, build_library, load_library, principal, retrieve, save_library
from graspkit.hand import HandModel
from graspkit.nn.weights import models_dir


def _asymmetric_points(seed: int = 0) -> np.ndarray:
    """(1024, 3) surface points of a cone with a box beside its base: no two principal-axis sign choices alike."""
    cone = trimesh.creation.cone(0.03, 0.12)
    box = trimesh.creation.box((0.02, 0.05, 0.02))
    box.apply_translation((0.035, 0.0, 0.01))
    mesh = trimesh.util.concatenate([cone, box])
    pts = np.asarray(mesh.sample(1024, seed=seed), dtype=np.float64)
    return pts - (pts.min(0) + pts.max(0)) / 2


def _posed(params: np.ndarray) -> np.ndarray:
    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        return hand.pose_grasps(torch.as_tensor(params)).vertices.numpy()


def _grasp(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.zeros((1, 61))
    p[0, 10:13] = rng.normal(0, 1, 3)
    p[0, 13:58] = rng.normal(0, 0.2, 45)
    p[0, 58:61] = rng.normal(0, 0.05, 3)
    return p


def _library(pts: np.ndarray, grasps: np.ndarray):
    data = GraspData(params=grasps.astype(np.float32), obj=np.zeros(len(grasps), dtype=np.int64), contact=np.zeros((len(grasps), len(pts)), dtype=bool),
                     objects=[ObjectCloud(pts.astype(np.float32), np.zeros_like(pts, dtype=np.float32), [], [])], recipe_ids=["r0"],
                     split=np.array(["train"]), data_hash="test")
    return build_library(data, points=512)


def test_descriptor_is_rotation_invariant_and_alignment_finds_the_rotation():
    pts = _asymmetric_points()
    R0 = Rotation.from_rotvec([0.4, -1.1, 2.0]).as_matrix()
    t0 = np.array([0.01, -0.02, 0.005])
    moved = pts @ R0.T + t0
    d, axes, mean = principal(pts)
    dm, axes_m, mean_m = principal(moved)
    np.testing.assert_allclose(dm, d, atol=1e-9)  # extents along the principal axes: a rotation leaves them alone
    R, t, dist = align(pts, axes, mean, axes_m, mean_m, cKDTree(moved))
    np.testing.assert_allclose(R, R0, atol=1e-6)
    np.testing.assert_allclose(pts @ R.T + t, moved, atol=1e-9)
    assert dist < 1e-9


def test_retrieved_grasps_move_with_their_object(tmp_path):
    pts = _asymmetric_points(1)
    grasps = np.concatenate([_grasp(2), _grasp(3)])
    tensors, config = _library(pts, grasps)
    path = save_library(tensors, config, tmp_path / "lib.safetensors", card={"model": "grasp_library"})
    lib = load_library(str(path))
    assert json.loads((tmp_path / "lib.card.json").read_text())["model"] == "grasp_library"
    assert lib.points.shape == (1, 512, 3) and list(lib.offsets) == [0, 2] and lib.grasps.shape == (2, 61)
    R0 = Rotation.from_rotvec([-0.7, 0.3, 1.3]).as_matrix()
    t0 = np.array([-0.004, 0.008, 0.002])
    new = pts @ R0.T + t0  # the same object, turned and shifted
    got = retrieve(new, 3, lib, HandModel(dtype=torch.float32))  # k beyond the library: all it has
    assert got.shape == (2, 61) and np.isfinite(got).all()
    # the retrieved hands are the library's hands moved as the object moved (within float16 points' and float32's rounding)
    np.testing.assert_allclose(_posed(got), _posed(grasps) @ R0.T + t0, atol=2e-4)
    assert retrieve(new, 0, lib, HandModel(dtype=torch.float32)).shape == (0, 61)


def test_shipped_library_has_a_card_and_feeds_the_sampler():
    from conftest import SAMPLES

    from graspkit.geometry.meshio import load_mesh
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    card = json.loads((models_dir() / "grasp_library.card.json").read_text())
    for key in ("data", "command", "points_per_object"):
        assert key in card, key
    lib = load_library()
    assert lib.offsets[-1] == len(lib.grasps) == card["data"]["grasps"] and len(lib.points) == card["data"]["objects"]
    assert np.isfinite(lib.grasps).all() and np.all(np.diff(lib.offsets) > 0)
    mug = load_mesh(SAMPLES / "mug.obj").require_mesh()
    res = sample_grasps(mug, SampleConfig(n=4, seed=3, retrieve=4))
    a, b = res.grasps.params, sample_grasps(mug, SampleConfig(n=4, seed=3, retrieve=4)).grasps.params
    assert a.shape == (4, 61) and np.isfinite(a).all()
    np.testing.assert_array_equal(a, b)
    assert set(np.unique(res.grasps.metrics["retrieved"])) <= {0.0, 1.0}  # each grasp says where it came from
    assert res.model["library"]["neighbours"] == 4 and res.model["library"]["card"]["model"] == "grasp_library"
    assert SampleConfig().retrieve == 16  # the default
    assert "retrieved" not in sample_grasps(mug, SampleConfig(n=2, seed=3, retrieve=0)).grasps.metrics


def test_retrieve_must_not_be_negative():
    from graspkit.errors import InputError
    from graspkit.grasp.learned.config import SampleConfig

    with pytest.raises(InputError, match="retrieve"):
        SampleConfig(retrieve=-1)


def test_sample_command_takes_retrieve(tmp_path):
    from conftest import SAMPLES, run_cli

    from graspkit.hand.params import GraspSet

    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--seed", "4", "--retrieve", "4", "-o", tmp_path, "-q"])
    assert res.exit_code == 0, res.stdout
    prov = json.loads((tmp_path / "mug.grasps.json.prov.json").read_text())
    assert prov["config"]["retrieve"] == 4 and prov["model"]["library"]["card"]["command"].startswith("python scripts/build_grasp_library.py")
    assert len(GraspSet.load(tmp_path / "mug.grasps.json")) == 3
    res = run_cli(["sample", SAMPLES / "mug.obj", "--method", "close", "--retrieve", "4", "-o", tmp_path / "x", "-q"])
    assert res.exit_code == 2 and "--retrieve" in res.stderr  # a usage error: retrieval is a learned method's option
