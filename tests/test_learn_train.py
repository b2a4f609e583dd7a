"""graspkit.learn.train and weights: a tiny run lowers the loss, resumes bitwise, and its weights load and sample."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from graspkit.learn.data import load_grasp_data
from graspkit.learn.grasp import GraspModelConfig
from graspkit.learn.train import TrainConfig, train_grasp

DATA = Path(__file__).resolve().parents[1] / "data" / "grasps"


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    import os

    old = os.environ.get("GRASPKIT_CACHE_DIR")
    os.environ["GRASPKIT_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    try:
        data = load_grasp_data(DATA, max_objects=12)
    finally:
        if old is None:
            os.environ.pop("GRASPKIT_CACHE_DIR")
        else:
            os.environ["GRASPKIT_CACHE_DIR"] = old
    data.split[:] = "train"
    data.split[-2:] = "val"  # a validation set of objects never trained on
    return data


def _tiny(kind: str, epochs: int = 6) -> TrainConfig:
    return TrainConfig(model=GraspModelConfig(kind=kind, hidden=64, hand_dim=32, pose_dim=32, type_dim=16, code_dim=8, uformer_dims=(16, 24, 32),
                                              prior_dim=16, prior_layers=2),
                       epochs=epochs, batch=32, lr=3e-3, prior_epochs=2, prior_rotations=1, seed=0)


def test_split_is_by_object(tiny_data):
    train, val = tiny_data.grasp_rows("train"), tiny_data.grasp_rows("val")
    assert len(train) and len(val)
    assert not set(tiny_data.obj[train]) & set(tiny_data.obj[val])
    # the contact map is the object points near the hand: a grasp touches its object
    assert tiny_data.contact.any(1).all()


@pytest.mark.parametrize("kind", ["dvqvae", "cvae"])
def test_tiny_training_lowers_the_loss(tiny_data, tmp_path, kind):
    state = train_grasp(tiny_data, _tiny(kind), tmp_path / kind)
    train = [r for r in state["history"] if r["split"] == "train" and r["stage"] == "vae"]
    assert train[-1]["vertex"] < 0.7 * train[0]["vertex"]
    assert train[-1]["loss"] < train[0]["loss"]
    rows = list(csv.DictReader(open(tmp_path / kind / "log.csv")))
    assert {r["split"] for r in rows} == {"train", "val"}


def test_resume_gives_the_same_weights(tiny_data, tmp_path):
    cfg = _tiny("dvqvae", epochs=2)
    full = train_grasp(tiny_data, cfg, tmp_path / "full")

    class Stop(Exception):
        pass

    steps = {"n": 0}

    def interrupt(stage, done, total, terms):
        steps["n"] += 1
        if stage == "train" and done > total // 2 + 1:  # after the first epoch's checkpoint
            raise Stop

    with pytest.raises(Stop):
        train_grasp(tiny_data, cfg, tmp_path / "cut", progress=interrupt)
    resumed = train_grasp(tiny_data, cfg, tmp_path / "cut")
    a = torch.load(tmp_path / "full" / "checkpoint.pt", weights_only=True)["model"]
    b = torch.load(tmp_path / "cut" / "checkpoint.pt", weights_only=True)["model"]
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert [r.get("loss") for r in full["history"]] == [r.get("loss") for r in resumed["history"]]


def test_weights_round_trip_and_sample(tiny_data, tmp_path):
    import trimesh

    from graspkit.learn.grasp import build_model
    from graspkit.learn.sampler import SampleConfig, sample_grasps
    from graspkit.learn.weights import load_model, save_weights

    cfg = _tiny("dvqvae2", epochs=1)
    train_grasp(tiny_data, cfg, tmp_path / "run")
    net = build_model(cfg.model)
    net.load_state_dict(torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)["model"])
    import json
    from dataclasses import asdict

    path = save_weights(net, json.loads(json.dumps(asdict(cfg))), tmp_path / "m.safetensors", {"model": "tiny"})
    back, config, card = load_model(str(path))
    assert card == {"model": "tiny"} and config["model"]["kind"] == "dvqvae2"
    for k, v in net.state_dict().items():
        assert torch.equal(back.state_dict()[k], v), k
    box = trimesh.creation.box((0.06, 0.05, 0.12))
    a = sample_grasps(box, SampleConfig(n=4, model=str(path), refine=False, seed=3))
    b = sample_grasps(box, SampleConfig(n=4, model=str(path), refine=False, seed=3))
    assert a.grasps.params.shape == (4, 61) and np.isfinite(a.grasps.params).all()
    assert np.array_equal(a.grasps.params, b.grasps.params)
