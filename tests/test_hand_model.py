from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from graspkit.hand import HandModel
from graspkit.hand.asset import KEYPOINT_ORDER
from graspkit.hand.lbs import axis_angle_to_matrix, matrix_to_axis_angle


@pytest.fixture(scope="module")
def model64():
    return HandModel(dtype=torch.float64)


def test_zero_pose_returns_template_and_joints(model64):
    out = model64()
    a = model64.asset
    assert torch.allclose(out.vertices[0], torch.as_tensor(a.v_template), atol=1e-12)
    assert torch.allclose(out.joints[0], torch.as_tensor(a.j_template), atol=1e-12)
    kp = out.keypoints[0].numpy()
    assert kp.shape == (21, 3)
    assert np.allclose(kp[0], a.j_template[0])
    assert np.allclose(kp[4], a.v_template[a.tips[0]])  # thumb tip
    assert np.allclose(kp[8], a.v_template[a.tips[1]])  # index tip
    assert np.allclose(kp[20], a.v_template[a.tips[4]])  # little tip
    assert np.allclose(kp[5], a.j_template[1])  # index MCP
    assert list(KEYPOINT_ORDER[:5]) == [0, 13, 14, 15, 16]


def test_global_orient_about_wrist_then_transl(model64):
    rng = np.random.default_rng(0)
    aa, t = rng.normal(size=3), rng.normal(size=3) * 0.1
    betas = torch.as_tensor(rng.normal(size=(1, 10)))
    rest = model64(betas=betas)
    out = model64(betas=betas, global_orient=torch.as_tensor(aa)[None], transl=torch.as_tensor(t)[None])
    R = Rotation.from_rotvec(aa).as_matrix()
    j0 = rest.joints[0, 0].numpy()
    expected = (rest.vertices[0].numpy() - j0) @ R.T + j0 + t
    assert np.allclose(out.vertices[0].numpy(), expected, atol=1e-10)
    assert np.allclose(out.joints[0, 0].numpy(), j0 + t, atol=1e-12)


def test_single_joint_rotation_moves_its_finger_rigidly(model64):
    a = model64.asset
    aa = np.array([0.1, -0.2, 0.7])
    pose = torch.zeros(1, 45, dtype=torch.float64)
    pose[0, 0:3] = torch.as_tensor(aa)  # joint 1: index MCP
    out = model64(hand_pose=pose)
    R = Rotation.from_rotvec(aa).as_matrix()
    j1 = a.j_template[1]
    rigid = a.weights[:, 1:4].sum(1) > 1 - 1e-9  # vertices skinned to the index finger only
    assert rigid.sum() > 50
    expected = (a.v_template[rigid] - j1) @ R.T + j1
    assert np.allclose(out.vertices[0, rigid].numpy(), expected, atol=1e-10)
    untouched = a.weights[:, 1:4].sum(1) < 1e-12
    assert np.allclose(out.vertices[0, untouched].numpy(), a.v_template[untouched], atol=1e-12)
    assert np.allclose(out.joints[0, 3].numpy(), (a.j_template[3] - j1) @ R.T + j1)


def test_rodrigues_matches_scipy_and_roundtrips():
    rng = np.random.default_rng(1)
    aa = rng.normal(size=(50, 3))
    R = axis_angle_to_matrix(torch.as_tensor(aa)).numpy()
    assert np.allclose(R, Rotation.from_rotvec(aa).as_matrix(), atol=1e-12)
    back = matrix_to_axis_angle(torch.as_tensor(R)).numpy()
    assert np.allclose(Rotation.from_rotvec(back).as_matrix(), R, atol=1e-9)
    assert torch.allclose(axis_angle_to_matrix(torch.zeros(3)), torch.eye(3))


def test_gradcheck_float64():
    model = HandModel(dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    inputs = [(torch.randn(2, n, generator=g, dtype=torch.float64) * s).requires_grad_() for n, s in ((45, 0.3), (10, 1.0), (3, 0.5), (3, 0.05))]
    sel = torch.arange(0, model.num_vertices, 37)

    def f(hp, b, go, t):
        out = model(hand_pose=hp, betas=b, global_orient=go, transl=t)
        return out.vertices[:, sel], out.keypoints

    assert torch.autograd.gradcheck(f, inputs, eps=1e-6, atol=1e-6)


def test_float32_and_batch():
    m32, m64 = HandModel(dtype=torch.float32), HandModel(dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    hp, b = torch.randn(5, 45, generator=g) * 0.3, torch.randn(5, 10, generator=g)
    o32, o64 = m32(hand_pose=hp, betas=b), m64(hand_pose=hp.double(), betas=b.double())
    assert o32.vertices.dtype == torch.float32 and o32.vertices.shape == (5, 1610, 3)
    assert torch.allclose(o32.vertices.double(), o64.vertices, atol=1e-5)
    one = m64(hand_pose=hp[2:3].double(), betas=b[2:3].double())
    assert torch.allclose(one.vertices[0], o64.vertices[2])
    # normals are unit and outward (a point pushed along its normal leaves the closed hand)
    shaped = m64(betas=b[:1].double())  # unposed: no self-intersection
    mesh = m64.to_trimesh(shaped, 0)
    n = shaped.vertex_normals[0].numpy()
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    probe = mesh.vertices[::50] + 0.002 * n[::50]
    assert not mesh.contains(probe).any()


def test_left_hand_is_the_mirror_with_outward_normals():
    right, left = HandModel(dtype=torch.float64), HandModel(side="left", dtype=torch.float64)
    rng = np.random.default_rng(2)
    hp, go, t = (torch.as_tensor(rng.normal(size=(1, k)) * s) for k, s in ((45, 0.3), (3, 0.5), (3, 0.1)))
    mirror_aa = torch.tensor([-1.0, 1.0, -1.0], dtype=torch.float64)
    ol = left(hand_pose=hp, global_orient=go, transl=t)
    orr = right(hand_pose=(hp.reshape(1, 15, 3) * mirror_aa).reshape(1, 45), global_orient=go * mirror_aa, transl=t * torch.tensor([1.0, -1, 1]))
    flip = torch.tensor([1.0, -1.0, 1.0], dtype=torch.float64)
    assert torch.allclose(ol.vertices, orr.vertices * flip, atol=1e-10)
    m = left.to_trimesh(ol)
    assert m.is_watertight and m.volume > 0
    # the thumb of a left hand at rest is on -y
    rest = left()
    assert rest.vertices[0, left.asset.tips[0], 1] < -0.03


def test_bad_shapes_raise():
    from graspkit.errors import InputError

    m = HandModel()
    with pytest.raises(InputError, match=r"hand_pose must be \(B, 45\)"):
        m(hand_pose=torch.zeros(1, 44))
    with pytest.raises(InputError, match=r"betas must be \(B, 10\)"):
        m(betas=torch.zeros(1, 9))
    with pytest.raises(InputError):
        m.canonical_pose("nonsense")


def test_vertex_subset_matches_full_forward(model64):
    g = torch.Generator().manual_seed(3)
    hp = torch.randn(2, 45, generator=g, dtype=torch.float64) * 0.3
    go, t = torch.randn(2, 3, generator=g, dtype=torch.float64), torch.randn(2, 3, generator=g, dtype=torch.float64)
    ids = torch.arange(0, model64.num_vertices, 7)
    full, sub = model64(hp, None, go, t), model64(hp, None, go, t, vertex_ids=ids)
    assert torch.allclose(sub.vertices, full.vertices[:, ids]) and torch.allclose(sub.keypoints, full.keypoints)


def test_shared_shape_path_matches_general_path(model64):
    from graspkit.hand import lbs

    g = torch.Generator().manual_seed(5)
    hp = torch.randn(3, 45, generator=g, dtype=torch.float64) * 0.3
    b = torch.randn(1, 10, generator=g, dtype=torch.float64)
    fast = model64(hand_pose=hp, betas=b)  # one shape for the batch: the two-GEMM path
    slow = model64(hand_pose=hp, betas=b.expand(3, 10).clone() + 0.0)  # per-hand rows (equal values): the general path
    assert torch.allclose(fast.vertices, slow.vertices, atol=1e-12)
    from scipy.spatial.transform import Rotation

    R = torch.as_tensor(Rotation.random(32, random_state=3).as_matrix()).reshape(2, 16, 3, 3)
    t = torch.randn(2, 16, 3, generator=g, dtype=torch.float64)
    v = model64.v_template
    assert torch.allclose(lbs.skin_shared_rest(v, model64.weights, R, t), lbs.skin_vertices(v.expand(2, -1, -1), model64.weights, R, t), atol=1e-12)


def test_a_shape_per_hand_matches_blend_then_skin():
    """The one-GEMM path for hands with their own betas equals blending the shape first and skinning after (numpy)."""
    from graspkit.hand import lbs

    model = HandModel(dtype=torch.float64)
    g = torch.Generator().manual_seed(3)
    B = 3
    hp, b = torch.randn(B, 45, generator=g, dtype=torch.float64) * 0.4, torch.randn(B, 10, generator=g, dtype=torch.float64)
    go, tr = torch.randn(B, 3, generator=g, dtype=torch.float64), torch.randn(B, 3, generator=g, dtype=torch.float64) * 0.1
    out = model(hand_pose=hp, betas=b, global_orient=go, transl=tr).vertices.numpy()
    a = model.asset
    w = np.asarray(a.weights, dtype=np.float64)
    w = w / w.sum(1, keepdims=True)
    for i in range(B):
        v_shaped = a.v_template + np.einsum("vck,k->vc", a.shapedirs[:, :, :10], b[i].numpy())
        j_rest = a.j_template + np.einsum("jck,k->jc", a.jointdirs[:, :, :10], b[i].numpy())
        rot = lbs.axis_angle_to_matrix(torch.cat([go[i:i + 1], hp[i:i + 1]], 1).reshape(1, 16, 3))
        _, R, t = lbs.rigid_transforms(rot, torch.as_tensor(j_rest)[None], model.parents)
        R, t = R[0].numpy(), t[0].numpy() + tr[i].numpy()
        ref = np.einsum("vj,jab,vb->va", w, R, v_shaped) + w @ t
        assert np.abs(out[i] - ref).max() < 1e-12
