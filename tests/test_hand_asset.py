from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspkit.hand import HandModel, load_bundled_asset
from graspkit.hand.anatomy import limit_violation, pose_to_angles
from graspkit.hand.asset import FINGER_JOINTS, FINGERS, PARENTS


def test_template_is_watertight_manifold_outward():
    a = load_bundled_asset()
    m = trimesh.Trimesh(a.v_template, a.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert m.euler_number == 2  # one closed genus-0 surface
    assert len(a.v_template) == 1610 and len(a.faces) == 3216
    # an adult hand: 300-500 cm^3, wrist to middle fingertip 17-22 cm
    assert 300e-6 < m.volume < 500e-6
    assert 0.17 < np.linalg.norm(a.v_template[a.tips[2]] - a.j_template[0]) < 0.22


def test_weights_parts_prior_tips():
    a = load_bundled_asset()
    assert np.allclose(a.weights.sum(1), 1.0, atol=1e-6) and (a.weights >= 0).all()
    assert set(np.unique(a.parts)) == set(range(6)) and len(a.parts) == len(a.v_template)
    for f_idx, finger in enumerate(FINGERS):
        assert a.parts[a.tips[f_idx]] == f_idx + 1, finger
        # the tip is the vertex of its finger furthest from the wrist
        fv = np.flatnonzero(a.parts == f_idx + 1)
        d = np.linalg.norm(a.v_template[fv] - a.j_template[0], axis=1)
        assert np.linalg.norm(a.v_template[a.tips[f_idx]] - a.j_template[0]) >= np.percentile(d, 98)
    # contact prior: on every part, palmar-facing
    assert 150 <= len(a.contact_prior) <= 400
    assert set(np.unique(a.parts[a.contact_prior])) == set(range(6))
    normals = trimesh.Trimesh(a.v_template, a.faces, process=False).vertex_normals
    palm_prior = a.contact_prior[a.parts[a.contact_prior] == 0]
    assert (normals[palm_prior] @ [0, 0, -1] > 0.8).all()


def test_joint_tree_and_frames():
    a = load_bundled_asset()
    assert np.array_equal(PARENTS, [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])
    for R in a.joint_frames:
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0.999
    # finger joints: twist points to the child joint; bend axis points to the thumb side for the four fingers
    for finger in ("index", "middle", "ring", "little"):
        j1, j2, _ = FINGER_JOINTS[finger]
        t = a.j_template[j2] - a.j_template[j1]
        assert a.joint_frames[j1][:, 0] @ (t / np.linalg.norm(t)) > 0.999
        assert a.joint_frames[j1][:, 2] @ [0, 1, 0] > 0.7


def test_canonical_poses_within_limits_and_bend_towards_palm():
    model = HandModel(dtype=torch.float64)
    a = model.asset
    names = model.canonical_pose_names
    for required in ("medium_wrap", "power_sphere", "large_diameter", "tripod", "precision", "pinch", "lateral_pinch", "disk"):
        assert required in names
    rest = model().vertices[0]
    j = torch.as_tensor(a.j_template)
    palm_point = j[[0, 1, 4, 7, 10]].mean(0) + torch.tensor([0.0, 0.0, -0.03], dtype=torch.float64)  # 3 cm in front of the palm
    for name in names:
        pose = model.canonical_pose(name)
        assert float(limit_violation(pose.numpy(), a.joint_frames, a.limits)) == 0.0, name
        if name == "flat":
            continue
        out = model(hand_pose=pose[None])
        # every fingertip closes towards the palm, never bends backwards
        before = (rest[a.tips] - palm_point).norm(dim=-1)
        after = (out.vertices[0, a.tips] - palm_point).norm(dim=-1)
        assert (after < before - 0.01).all(), (name, before, after)
    # an over-bent finger violates the limits
    bad = model.canonical_pose("flat").clone().numpy()
    bad[3:6] = a.joint_frames[2] @ np.radians([0, 0, 130])  # index PIP 130 degrees
    assert limit_violation(bad, a.joint_frames, a.limits) > 0
    assert np.degrees(pose_to_angles(bad, a.joint_frames)[1, 2]) == pytest.approx(130.0)


def test_random_betas_give_plausible_hands():
    model = HandModel(dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    betas = torch.randn(64, 10, generator=g, dtype=torch.float64)
    out = model(betas=betas)
    lengths = (out.vertices[:, model.asset.tips[2]] - out.joints[:, 0]).norm(dim=-1)
    assert lengths.min() > 0.14 and lengths.max() < 0.26
    assert 0.18 < lengths.mean() < 0.215
    assert lengths.std() > 0.003  # the shape space really varies the hand
    for i in range(0, 64, 16):
        m = model.to_trimesh(out, i)
        assert m.is_watertight and 150e-6 < m.volume < 700e-6
