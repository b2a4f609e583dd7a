"""The learned deformation (graspkit.deform.learned.uformer): batching, invariances, the forward pass's contact rule, training,
the shipped weights."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from conftest import ROOT, SAMPLES, run_cli
from scipy.spatial.transform import Rotation

from graspkit.deform.learned.uformer import (
    C_IN,
    DeformBatch,
    DeformLossWeights,
    DeformModelConfig,
    DeformNet,
    deform_losses,
    mesh_edges,
    uniform_laplacian,
    vertex_features,
)
from graspkit.errors import InputError
from graspkit.nn.layers import PointTransformerLayer
from graspkit.nn.schedule import random_rotations


@pytest.fixture(scope="module")
def press():
    toy = trimesh.load(SAMPLES / "toy.obj", process=False)
    hand = trimesh.load(SAMPLES / "hand.ply", process=False)
    return np.asarray(toy.vertices), np.asarray(toy.faces), np.asarray(hand.vertices), np.asarray(hand.faces)


def _sphere_inputs(subdiv: int, seed: int, cfg: DeformModelConfig):
    """A sphere pressed by a small box: a cheap DeformInputs."""
    s = trimesh.creation.icosphere(subdiv, 0.04)
    rng = np.random.default_rng(seed)
    box = trimesh.creation.icosphere(3, 0.015)  # a fingertip-sized ball
    box.apply_translation([0, 0, 0.04 + 0.015 - 0.004 - 0.004 * rng.random()])
    return vertex_features(s.vertices, s.faces, box.vertices, box.faces, cfg)


def test_features_see_the_press_and_rotate_with_it():
    cfg = DeformModelConfig()
    s = trimesh.creation.icosphere(3, 0.04)
    box = trimesh.creation.icosphere(3, 0.015)  # a fingertip-sized ball, 5 mm into the sphere
    box.apply_translation([0, 0, 0.04 + 0.015 - 0.005])
    a = vertex_features(s.vertices, s.faces, box.vertices, box.faces, cfg)
    assert a.feat.shape == (len(s.vertices), C_IN) and a.constrained.sum() > 5
    top = s.vertices[:, 2] > 0.0395
    assert a.feat[top, 0].mean() > 0.9 and a.feat[s.vertices[:, 2] < 0.03, 0].sum() == 0  # penetrated: the cap under the ball
    assert 0.4 < a.feat[a.constrained, 1].max() <= 0.51  # D: up to 5 mm, in cm
    assert (a.target_disp[a.constrained][:, 2] < 0).all()  # the targets push the cap down
    R = Rotation.from_rotvec([0.4, -0.7, 0.2]).as_matrix()
    t = np.array([0.1, -0.05, 0.02])
    b = vertex_features(s.vertices @ R.T + t, s.faces, box.vertices @ R.T + t, box.faces, cfg)
    assert np.array_equal(a.constrained, b.constrained)
    assert np.allclose(a.feat[:, [0, 1, 8, 9]], b.feat[:, [0, 1, 8, 9]], atol=2e-3)  # scalar channels invariant
    assert np.allclose(a.feat[:, 2:5] @ R.T, b.feat[:, 2:5], atol=2e-3)  # vectors rotate
    assert np.allclose(a.feat[:, 5:8] @ R.T, b.feat[:, 5:8], atol=1e-5)


def test_object_to_hand_contact_also_holds_near_vertices_outside_the_hand():
    """Table 2's ablation: the object-to-hand quantification cannot tell near from inside, so vertices within the
    threshold of a hand vertex but outside the hand are held too; the paper's holds only those inside."""
    s = trimesh.creation.icosphere(3, 0.04)
    ball = trimesh.creation.icosphere(3, 0.015)
    ball.apply_translation([0, 0, 0.04 + 0.015 - 0.003])  # 3 mm into the sphere
    paper = vertex_features(s.vertices, s.faces, ball.vertices, ball.faces, DeformModelConfig())
    o2h = vertex_features(s.vertices, s.faces, ball.vertices, ball.faces, DeformModelConfig(contact="object-to-hand"))
    from graspkit.geometry.solid import Solid

    inside = Solid(ball.vertices, ball.faces).signed_distance(s.vertices) < 0
    assert inside.sum() > 3 and (paper.feat[:, 0] == inside).mean() > 0.99
    assert (o2h.feat[:, 0] > 0).sum() > 1.5 * inside.sum() and (o2h.feat[~inside, 0] > 0).any()
    with pytest.raises(InputError):
        vertex_features(s.vertices, s.faces, ball.vertices, ball.faces, DeformModelConfig(contact="nearest"))


def test_a_conditioned_model_is_told_the_material_and_its_prior_holds_that_share():
    s = trimesh.creation.icosphere(3, 0.04)
    ball = trimesh.creation.icosphere(3, 0.015)
    ball.apply_translation([0, 0, 0.04 + 0.015 - 0.004])
    args = (s.vertices, s.faces, ball.vertices, ball.faces)
    plain = vertex_features(*args, DeformModelConfig())
    assert plain.feat.shape[1] == C_IN  # the paper's inputs: the material is not read
    assert np.array_equal(plain.feat, vertex_features(*args, DeformModelConfig(), poisson=0.45, anchor_fraction=0.2).feat)
    cfg = DeformModelConfig(condition=True, dims=(16, 24, 32), depth=1)
    lo = vertex_features(*args, cfg, poisson=0.25, anchor_fraction=0.05)
    hi = vertex_features(*args, cfg, poisson=0.45, anchor_fraction=0.2)
    assert lo.feat.shape[1] == C_IN + 2 and np.allclose(lo.feat[:, C_IN:], [-1.0, -1.0]) and np.allclose(hi.feat[:, C_IN:], [1.0, 1.0])
    held = [int((np.linalg.norm(x.prior, axis=1) == 0).sum()) for x in (lo, hi)]  # the far side the prior holds still
    assert abs(held[0] - 0.05 * len(s.vertices)) <= 1 and abs(held[1] - 0.2 * len(s.vertices)) <= 1
    default = vertex_features(*args, cfg)  # no material given: the FEM's defaults (nu 0.3, 10 % held)
    assert np.allclose(default.feat[:, C_IN:], [(0.3 - 0.35) / 0.1, (0.1 - 0.125) / 0.075], atol=1e-6)
    torch.manual_seed(0)
    net = DeformNet(cfg)
    out = net(DeformBatch.collate([lo, hi]))
    assert out.shape == (2 * len(s.vertices), 3) and torch.isfinite(out).all()


def test_position_encoding_of_the_object_hierarchy_is_invariant_to_a_rigid_motion():
    s = trimesh.creation.icosphere(3, 0.04)
    inp = vertex_features(s.vertices, s.faces, s.vertices[:10], np.array([[0, 1, 2]]), DeformModelConfig())
    R = torch.as_tensor(Rotation.from_rotvec([1.0, 0.3, -0.5]).as_matrix()[None])
    b0 = DeformBatch.collate([inp])
    b1 = DeformBatch.collate([inp], R)
    for lv in range(3):
        e0 = PointTransformerLayer.encoding_inputs(b0.hier.pos[lv], b0.hier.normal[lv], b0.hier.knn[lv])
        e1 = PointTransformerLayer.encoding_inputs(b1.hier.pos[lv], b1.hier.normal[lv], b1.hier.knn[lv])
        assert torch.allclose(e0, e1, atol=2e-4)


@pytest.mark.parametrize("kind", ["uformer", "pointnet"])
def test_local_frame_prediction_turns_with_the_object(kind):
    cfg = DeformModelConfig(kind=kind, dims=(16, 24, 32), depth=1)
    s = trimesh.creation.icosphere(3, 0.04)
    ball = trimesh.creation.icosphere(3, 0.015)
    ball.apply_translation(np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0]) * (0.04 + 0.015 - 0.006))  # off any axis
    inp = vertex_features(s.vertices, s.faces, ball.vertices, ball.faces, cfg)
    torch.manual_seed(0)
    net = DeformNet(cfg).eval()
    last = net.head if kind == "uformer" else net.net.head[-1]
    with torch.no_grad():
        last.weight.normal_(0.0, 0.3)  # the zero-initialised correction, made non-zero
        R = torch.as_tensor(Rotation.from_rotvec([0.3, -1.1, 0.6]).as_matrix()[None])
        a = net(DeformBatch.collate([inp]))
        b = net(DeformBatch.collate([inp], R))
    assert a[~torch.as_tensor(inp.constrained)].abs().max() > 1e-4  # the correction moves free vertices off the prior
    assert torch.allclose(a @ R[0].float().T, b, atol=2e-5)


def test_batched_presses_of_different_sizes_match_single_runs():
    cfg = DeformModelConfig(dims=(16, 24, 32), depth=1)
    items = [_sphere_inputs(2, 0, cfg), _sphere_inputs(3, 1, cfg)]
    assert len(items[0].vertices) != len(items[1].vertices)
    torch.manual_seed(0)
    net = DeformNet(cfg).eval()
    with torch.no_grad():
        both = net(DeformBatch.collate(items))
        n0 = len(items[0].vertices)
        assert torch.allclose(both[:n0], net(DeformBatch.collate(items[:1])), atol=1e-6)
        assert torch.allclose(both[n0:], net(DeformBatch.collate(items[1:])), atol=1e-6)


def test_forward_puts_penetrated_vertices_on_their_targets_and_losses_vanish_at_the_truth():
    cfg = DeformModelConfig(dims=(16, 24, 32), depth=1)
    inp = _sphere_inputs(3, 0, cfg)
    b = DeformBatch.collate([inp])
    torch.manual_seed(0)
    pred = DeformNet(cfg)(b)
    c = torch.as_tensor(inp.constrained)
    assert torch.equal(pred[c], b.target_disp[c])
    terms = deform_losses(b.target_disp.clone(), b.target_disp, b, DeformLossWeights())
    assert float(terms["loss"]) == pytest.approx(0.0, abs=0.01)  # float32 cdist: the Chamfer of a set to itself is ~1e-3 mm
    # the uniform Laplacian of a mesh moved rigidly is the Laplacian rotated
    x = torch.as_tensor(inp.vertices, dtype=torch.float64)
    e = torch.as_tensor(mesh_edges(inp.faces))
    R = torch.as_tensor(Rotation.from_rotvec([0.2, 0.1, -0.3]).as_matrix())
    assert torch.allclose(uniform_laplacian(x @ R.T + 1.0, e), uniform_laplacian(x, e) @ R.T, atol=1e-12)


def test_tail_term_is_the_mean_of_each_pairs_worst_vertices_and_max_is_the_worst():
    cfg = DeformModelConfig(dims=(16, 24, 32), depth=1)
    items = [_sphere_inputs(3, 0, cfg), _sphere_inputs(2, 1, cfg)]
    b = DeformBatch.collate(items)
    gt = b.target_disp.clone()
    pred = gt.clone()
    n0 = len(items[0].vertices)
    pred[3, 0] += 0.008  # one vertex 8 mm off in the first pair
    pred[n0 + 5, 1] += 0.002  # one 2 mm off in the second
    w = DeformLossWeights(tail=1.0, tail_fraction=0.01)
    terms = deform_losses(pred, gt, b, w)
    k0, k1 = int(np.ceil(0.01 * n0)), int(np.ceil(0.01 * (len(pred) - n0)))
    assert float(terms["tail"]) == pytest.approx(0.5 * (8.0 / k0 + 2.0 / k1), rel=1e-4)
    assert float(terms["max_mm"]) == pytest.approx(5.0, rel=1e-4)
    plain = deform_losses(pred, gt, b, DeformLossWeights())
    assert "tail" not in plain and float(terms["loss"]) == pytest.approx(float(plain["loss"]) + float(terms["tail"]), abs=0.01)
    # its gradient reaches the worst vertex
    p = pred.clone().requires_grad_(True)
    deform_losses(p, gt, b, DeformLossWeights(displacement=0, laplacian=0, normal=0, chamfer=0, tail=1.0))["loss"].backward()
    assert float(p.grad[3].abs().sum()) > 0


def test_tiny_training_lowers_the_loss(tmp_path, monkeypatch):
    from graspkit.deform.learned.data import load_deform_data
    from graspkit.deform.learned.train import DeformTrainConfig, train_deform

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    cfg = DeformTrainConfig(model=DeformModelConfig(dims=(16, 24, 32), depth=1), epochs=8, batch=2, lr=3e-3, seed=0, threads=1)
    data = load_deform_data("data/deform", cfg.model, max_shards=1)
    assert set(data.split) == {"train"} and len(data.inputs) >= 8
    state = train_deform(data, cfg, tmp_path / "run")
    rows = [r for r in state["history"] if r["split"] == "train"]
    assert rows[-1]["loss"] < 0.9 * rows[0]["loss"] and rows[-1]["error_mm"] < rows[0]["error_mm"]
    # resuming a finished run changes nothing; another configuration in the same folder is refused
    again = train_deform(data, cfg, tmp_path / "run")
    assert again["history"] == state["history"]
    from graspkit.errors import InputError

    with pytest.raises(InputError):
        train_deform(data, DeformTrainConfig(model=cfg.model, epochs=7, threads=1), tmp_path / "run")


@pytest.mark.parametrize("truth", [False, True])
@pytest.mark.parametrize("kind", ["uformer", "pointnet"])
def test_a_training_step_keeps_every_tensor_on_the_models_device(tmp_path, monkeypatch, kind, truth):
    """As tests/test_grasp_train.py's for the grasp samplers: model and batch on torch's meta device (tests/meta_device.py),
    the losses back-propagated; a tensor made on the CPU on the way raises."""
    from meta_device import HostReads

    from graspkit.deform.learned.data import load_deform_data
    from graspkit.deform.learned.train import _batch

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    cfg = DeformModelConfig(kind=kind, dims=(16, 24, 32), depth=1)
    data = load_deform_data("data/deform", cfg, max_shards=1)
    model = DeformNet(cfg).to("meta")
    rows = data.rows("train")[:3]
    g = torch.Generator().manual_seed(0)
    with HostReads(truth):
        b, gt = _batch(data, rows, random_rotations(len(rows), g), "meta")
        terms = deform_losses(model(b), gt, b, DeformLossWeights(tail=0.1, chamfer_points=64), g)
        terms["loss"].backward()
    assert {v.device.type for v in terms.values()} == {"meta"}
    assert all(q.grad is not None and q.grad.device.type == "meta" for q in model.parameters())


def test_shipped_weights_load_and_deform_the_sample_with_vertex_order_kept(press):
    from graspkit.deform.learned.uformer import get_deform_model, predict_deformation
    from graspkit.geometry.solid import Solid

    model, card, path = get_deform_model("uformer")
    assert path.name == "uformer.safetensors" and card["command"].startswith("graspkit train deform")
    assert len(card["data"]["sha256"]) == 64 and card["validation"]["final"]["error_mm"] > 0
    v, f, hv, hf = press
    a = predict_deformation(model, v, f, hv, hf)
    b = predict_deformation(model, v, f, hv, hf)
    assert a.vertices.shape == v.shape and np.isfinite(a.vertices).all() and np.array_equal(a.vertices, b.vertices)
    assert -Solid(hv, hf).signed_distance(a.vertices).min() < 0.5e-3  # nothing left inside the hand
    d = a.vertices - v
    moved = np.linalg.norm(d, axis=1)
    assert 0.004 < moved.max() < 0.03 and a.n_constraints > 100
    # the press pushes the belly in (+y, away from the hand) and the far side moves far less than the contact
    touched = moved > 0.5 * moved.max()
    assert (d[touched, 1] > 0).mean() > 0.9
    dist = np.linalg.norm(v - v[touched].mean(0), axis=1)
    far = dist > np.percentile(dist, 70)  # the third of the toy farthest from the press
    assert np.median(moved[far]) < 0.2 * moved.max()


def test_cli_deform_defaults_to_the_learned_model(tmp_path):
    import json

    assert run_cli(["deform", SAMPLES / "toy.obj", SAMPLES / "hand.ply", "-o", tmp_path, "-q"]).exit_code == 0
    out = trimesh.load(tmp_path / "toy.deformed.obj", process=False)
    src = trimesh.load(SAMPLES / "toy.obj", process=False)
    assert out.vertices.shape == src.vertices.shape and np.array_equal(out.faces, src.faces)
    side = json.loads((tmp_path / "toy.deformed.obj.prov.json").read_text())
    assert side["config"]["method"] == "uformer" and side["metrics"]["model"] == "uformer.safetensors"


def test_push_out_follows_the_fems_rule_ahead_of_the_finger_and_the_closest_point_without_normals():
    """A vertex left 3 mm inside a 1 cm slab (the "finger") from its top, its rest normal up: the FEM's active set
    (and ``push_out`` given the rest normals) puts it where the ray along its inverted normal leaves the slab, 7 mm
    down, ACTIVE_MARGIN_M beyond; the closest point (no normals) pops it back out on top. Vertices outside stay."""
    from graspkit.deform.learned.uformer import push_out
    from graspkit.deform.targets import ACTIVE_MARGIN_M

    slab = trimesh.creation.box(extents=(0.04, 0.04, 0.01))  # z in [-5, 5] mm
    x = np.array([[0.0, 0.0, 0.002], [0.0, 0.0, 0.02], [0.03, 0.0, 0.0]])
    normals = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    fem_rule, moved = push_out(x, slab.vertices, slab.faces, normals=normals)
    assert moved == 1
    np.testing.assert_allclose(fem_rule[0], [0.0, 0.0, -0.005 - ACTIVE_MARGIN_M], atol=1e-5)
    np.testing.assert_array_equal(fem_rule[1:], x[1:])
    closest, moved = push_out(x, slab.vertices, slab.faces)
    assert moved == 1
    np.testing.assert_allclose(closest[0], [0.0, 0.0, 0.005], atol=1e-5)
    np.testing.assert_array_equal(closest[1:], x[1:])


def test_harmonic_prior_meets_the_targets_holds_the_far_side_and_stays_between():
    from graspkit.deform.learned.uformer import harmonic_prior

    s = trimesh.creation.icosphere(3, 0.04)
    v = np.asarray(s.vertices)
    con = v[:, 2] > 0.036
    td = np.zeros_like(v)
    td[con, 2] = -0.005  # the cap pushed 5 mm down
    x = harmonic_prior(v, mesh_edges(s.faces), con, td, 0.1)
    assert np.array_equal(x[con], td[con])
    far = np.argsort(-np.linalg.norm(v - (v[con] + td[con]).mean(0), axis=1))[: int(0.1 * len(v))]
    assert np.abs(x[far]).max() == 0.0
    # a harmonic field takes its extremes on the fixed vertices: every free z displacement lies in [-5 mm, 0]
    assert x[:, 2].min() >= -0.005 - 1e-12 and x[:, 2].max() <= 1e-12
    assert np.abs(x[:, :2]).max() < 1e-12  # nothing pushes sideways
    mid = np.abs(v[:, 2]) < 0.005  # the equator moves, less than the cap
    assert -0.005 < x[mid, 2].mean() < -0.0005


def test_cli_train_deform_writes_weights_a_card_and_they_load(tmp_path, monkeypatch):
    import json

    from graspkit.deform.learned.uformer import load_deform_model

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "run"
    assert run_cli(["train", "deform", "--max-shards", "1", "--epochs", "1", "--threads", "1", "-o", out, "-q"]).exit_code == 0
    card = json.loads((out / "model.card.json").read_text())
    assert card["command"].endswith("--max-shards 1 --threads 1") and card["data"]["pairs"] >= 8 and card["epochs"] == 1
    model, config, back = load_deform_model(str(out / "model.safetensors"))
    assert back == card and config["model"]["kind"] == "uformer"
    if not torch.cuda.is_available():  # said plainly, not half-run
        res = run_cli(["train", "deform", "--device", "cuda", "-o", out])
        assert res.exit_code == 2 and "CUDA" in res.output


def test_cli_train_deform_on_two_datasets_keeps_each_split(tmp_path, monkeypatch):
    import json
    import shutil

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    second = tmp_path / "second"
    second.mkdir()
    shutil.copy(ROOT / "data" / "deform" / "shard_00005.npz", second)  # object 1, held back in its dataset
    out = tmp_path / "run"
    args = ["train", "deform", "--data", ROOT / "data" / "deform", "--data", second, "--max-shards", "1", "--epochs", "1", "--threads", "1"]
    assert run_cli([*args, "-o", out, "-q"]).exit_code == 0
    card = json.loads((out / "model.card.json").read_text())
    d = card["data"]
    assert d["folder"] == [str(ROOT / "data" / "deform"), str(second)] and card["command"].count("--data") == 2
    # the first folder's first shard trains (object 0), the second's is the validation set, its object kept apart
    assert d["train_pairs"] >= 8 and d["val_pairs"] >= 8 and d["val_objects"] == [1_000_001]
    # which shards of each (growing) folder the weights saw
    assert d["shards_with_pairs"] == {str(ROOT / "data" / "deform"): 1, str(second): 1} and d["last_shard"][str(second)] == 5
    assert any(r["split"] == "val" for r in card["validation"].values() if isinstance(r, dict))
