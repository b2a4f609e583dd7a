"""graspkit.grasp.learned.models: rotations, the skeletal gate, the dual-stage decoder's stop-gradient, losses."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspkit.grasp.learned.models import DVQVAE, GraspModelConfig, ObjectBatch, contact_loss, joint_angles, penetration_loss, rot6d_to_matrix, rotate_params
from graspkit.hand import HandModel
from graspkit.nn.schedule import random_rotations


@pytest.fixture(scope="module")
def hand():
    return HandModel(dtype=torch.float32)


@pytest.fixture(autouse=True)
def _torch_seed():
    torch.manual_seed(0)


def _object_batch(B=2, N=128, need_hier=True):
    from graspkit.geometry.voxel import point_hierarchy
    from graspkit.grasp.learned.data import ObjectCloud

    clouds = []
    for b in range(B):
        rng = np.random.default_rng(b)
        p = rng.normal(size=(N, 3))
        n = p / np.linalg.norm(p, axis=1, keepdims=True)
        h = point_hierarchy(n * 0.04, k=16)
        clouds.append(ObjectCloud((n * 0.04).astype(np.float32), n.astype(np.float32), h["assign"], h["knn"]))
    return ObjectBatch.from_clouds(clouds, need_hier=need_hier)


def test_rotate_params_moves_the_hand_rigidly(hand):
    g = torch.Generator().manual_seed(0)
    p = torch.zeros(3, 61)
    p[:, :10] = torch.randn(3, 10, generator=g)
    p[:, 10:13] = torch.randn(3, 3, generator=g)
    p[:, 13:58] = 0.2 * torch.randn(3, 45, generator=g)
    p[:, 58:61] = 0.1 * torch.randn(3, 3, generator=g)
    R = random_rotations(3, g)
    hv = lambda q: hand(hand_pose=q[:, 13:58], betas=q[:, :10], global_orient=q[:, 10:13], transl=q[:, 58:61]).vertices  # noqa: E731
    assert torch.allclose(hv(rotate_params(p, R, hand)), hv(p) @ R.transpose(1, 2), atol=1e-5)


def test_rot6d_gives_rotations():
    R = rot6d_to_matrix(torch.randn(5, 6))
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3).expand(5, 3, 3), atol=1e-5)
    assert torch.allclose(torch.linalg.det(R), torch.ones(5), atol=1e-5)


def test_joint_angles_straight_and_bent(hand):
    flat = joint_angles(hand(hand_pose=torch.zeros(1, 45)).keypoints)
    assert flat.shape == (1, 15) and (flat > 2.3).all()  # the rest hand's fingers are nearly straight (interior angle near pi)
    fist = joint_angles(hand(hand_pose=hand.canonical_pose("medium_wrap")[None]).keypoints)
    assert fist.mean() < flat.mean() - 0.3  # a wrap bends them


def test_gate_is_bounded_and_corrects_only_the_pose(hand):
    m = DVQVAE(GraspModelConfig(kind="dvqvae", hidden=32, prior_layers=2), hand)
    for w in m.gate_g.parameters():
        torch.nn.init.normal_(w, std=50.0)  # extreme weights: the gate must stay in (0, 1)
    torch.nn.init.normal_(m.gate_out.weight)
    betas, pose = torch.randn(8, 10), torch.randn(8, 45)
    new, g = m.gated(betas, pose)
    assert (g >= 0).all() and (g <= 1).all()
    corr = m.gate_out(m.gate_t(m.gate_tok(pose.reshape(-1, 15, 3)) + m.gate_pos)).reshape(-1, 45)
    assert torch.allclose(new, pose + g * corr, atol=1e-5)
    assert ((new - pose).abs() <= corr.abs() + 1e-6).all()  # a bounded share of the transformer's correction


def test_dual_stage_decoder_stops_the_gradient_at_z_h(hand):
    m = DVQVAE(GraspModelConfig(kind="dvqvae", hidden=32, prior_layers=2), hand)
    ob = _object_batch(need_hier=False)
    obj = m.encode_object(ob)
    codes = torch.randn(2, 6, m.cfg.code_dim)
    out = m.decode(codes, obj["z_t"], obj["z_p"])
    (out.R.sum() + out.aux["transl"].sum()).backward()  # the position stage's outputs only
    posture_grads = [p.grad for p in m.dec_posture.parameters()]
    assert all(g is None or float(g.abs().max()) == 0.0 for g in posture_grads)  # sg(z_h): nothing reaches the posture decoder
    assert any(p.grad is not None and float(p.grad.abs().max()) > 0 for p in m.enc_recon.parameters())
    assert any(p.grad is not None and float(p.grad.abs().max()) > 0 for p in m.enc_pose.parameters())
    m.zero_grad()
    out = m.decode(codes, obj["z_t"].detach(), obj["z_p"].detach())
    out.vertices.sum().backward()  # the vertices depend on the posture directly
    assert any(p.grad is not None and float(p.grad.abs().max()) > 0 for p in m.dec_posture.parameters())


def test_uformer_model_samples_finite_grasps_deterministically(hand):
    m = DVQVAE(GraspModelConfig(kind="dvqvae2", hidden=32, prior_layers=2), hand).eval()
    ob = _object_batch(B=1)
    a = m.sample(ob, 5, generator=torch.Generator().manual_seed(1))
    b = m.sample(ob, 5, generator=torch.Generator().manual_seed(1))
    assert a.params.shape == (5, 61) and torch.isfinite(a.params).all()
    assert torch.equal(a.params, b.params)


def test_penetration_loss_counts_only_points_inside():
    # object: the plane z = 0 sampled as points with normal +z; hand points above (outside) and 3 mm below (inside)
    xs = torch.linspace(-0.02, 0.02, 9)
    grid = torch.stack(torch.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
    obj = torch.cat([grid, torch.zeros(len(grid), 1)], 1)[None]
    nrm = torch.tensor([0.0, 0, 1]).expand_as(obj)
    outside = torch.tensor([[[0.0, 0, 0.004], [0.005, 0.005, 0.001]]])
    inside = torch.tensor([[[0.0, 0, -0.003], [0.005, 0.005, -0.001]]])
    assert penetration_loss(outside, obj, nrm).item() == 0.0
    assert penetration_loss(inside, obj, nrm).item() == pytest.approx(0.3 ** 2 + 0.1 ** 2, rel=1e-4)  # cm^2, summed


def test_contact_loss_is_the_mean_squared_distance_of_contact_points():
    obj = torch.tensor([[[0.0, 0, 0], [0.01, 0, 0], [0.05, 0, 0]]])
    prior = torch.tensor([[[0.0, 0, 0.002]]])
    contact = torch.tensor([[True, True, False]])
    want = (0.2 ** 2 + (1.0 ** 2 + 0.2 ** 2)) / 2
    assert contact_loss(prior, obj, contact).item() == pytest.approx(want, rel=1e-4)
