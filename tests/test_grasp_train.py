"""graspkit.grasp.learned.train and weights: a tiny run lowers the loss, resumes bitwise, and its weights load and sample."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import torch

from graspkit.grasp.learned.data import load_grasp_data
from graspkit.grasp.learned.models import GraspModelConfig
from graspkit.grasp.learned.train import TrainConfig, train_grasp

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

    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.models import FORMAT, build_model, load_model
    from graspkit.grasp.learned.sampler import sample_grasps
    from graspkit.nn.weights import save_weights

    cfg = _tiny("dvqvae2", epochs=1)
    train_grasp(tiny_data, cfg, tmp_path / "run")
    net = build_model(cfg.model)
    net.load_state_dict(torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True)["model"])
    import json
    from dataclasses import asdict

    path = save_weights(net, json.loads(json.dumps(asdict(cfg))), tmp_path / "m.safetensors", {"model": "tiny"}, format=FORMAT)
    back, config, card = load_model(str(path))
    assert card == {"model": "tiny"} and config["model"]["kind"] == "dvqvae2"
    for k, v in net.state_dict().items():
        assert torch.equal(back.state_dict()[k], v), k
    box = trimesh.creation.box((0.06, 0.05, 0.12))
    a = sample_grasps(box, SampleConfig(n=4, model=str(path), refine=False, seed=3))
    b = sample_grasps(box, SampleConfig(n=4, model=str(path), refine=False, seed=3))
    assert a.grasps.params.shape == (4, 61) and np.isfinite(a.grasps.params).all()
    assert np.array_equal(a.grasps.params, b.grasps.params)


@pytest.mark.parametrize("truth", [False, True])
@pytest.mark.parametrize("kind", ["dvqvae2", "dvqvae", "cvae"])
def test_a_training_step_keeps_every_tensor_on_the_models_device(tiny_data, kind, truth):
    """What ``--device cuda`` needs, checked without a GPU: the model on torch's meta device (tests/meta_device.py),
    a batch made, the losses and the prior's loss back-propagated; a tensor made on the CPU anywhere on the way
    raises. ``truth``: the value every data-dependent branch sees (both sides are taken)."""
    from meta_device import HostReads

    from graspkit.grasp.learned.models import LossWeights, build_model, grasp_losses
    from graspkit.grasp.learned.train import _batches, _chunks, make_batch
    from graspkit.hand import HandModel
    from graspkit.nn.schedule import random_rotations

    hand = HandModel(dtype=torch.float32)
    model = build_model(_tiny(kind).model, hand).to("meta")
    assert hand.v_template.device.type == "meta" and model.prior_ids.device.type == "meta" and model.part_ids[0].device.type == "meta"
    chunks = _batches(_chunks(tiny_data, tiny_data.grasp_rows("train")[:16], 4, None), 16)[0]
    R = random_rotations(len(chunks), torch.Generator().manual_seed(0))  # drawn on the CPU, as training does
    with HostReads(truth):
        ob, obj_of, p, gv, contact = make_batch(tiny_data, chunks, R, hand, kind == "dvqvae2")
        out, extra = model(ob, gv, obj_of)
        terms = grasp_losses(model, out, extra, p, gv, ob, obj_of, contact, LossWeights(), 0.5, 0.5)
        terms["loss"].backward()
        if kind != "cvae":
            oi = model.encode_object(ob)["obj_index"][obj_of]
            model.prior_loss(oi, torch.stack([q.indices for q in model.encode_hand(gv)], 1)).backward()
    assert {v.device.type for v in terms.values()} == {"meta"}
    grads = [q.grad for q in model.parameters()]
    assert all(g is not None and g.device.type == "meta" for g in grads)


def test_check_device_says_what_is_missing():
    from graspkit.errors import InputError
    from graspkit.grasp.learned.train import check_device

    assert check_device("cpu") == torch.device("cpu")
    with pytest.raises(InputError, match="not a device"):
        check_device("gpu0")
    with pytest.raises(InputError, match="cpu or cuda"):
        check_device("meta")
    if not torch.cuda.is_available():  # CI's machines
        with pytest.raises(InputError, match="no CUDA GPU"):
            check_device("cuda")
        from conftest import run_cli

        res = run_cli(["train", "grasp", "--device", "cuda:0", "--max-objects", "2"])
        assert res.exit_code == 2 and "CUDA" in res.output
