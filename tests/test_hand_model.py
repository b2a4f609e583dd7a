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


def _chained_reference(rot: np.ndarray, joints: np.ndarray, parents) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics joint by joint in numpy with 4x4 matrices: posed joints (B, J, 3) and rotations (B, J, 3, 3)."""
    B, J = joints.shape[:2]
    world = np.zeros((B, J, 4, 4))
    for j in range(J):
        local = np.tile(np.eye(4), (B, 1, 1))
        local[:, :3, :3] = rot[:, j]
        local[:, :3, 3] = joints[:, j] - (joints[:, parents[j]] if parents[j] >= 0 else 0.0)
        world[:, j] = local if parents[j] < 0 else world[:, parents[j]] @ local
    return world[:, :, :3, 3], world[:, :, :3, :3]


@pytest.mark.parametrize("parents", [None, [-1, 0, 1, 1, 0, 4]], ids=["mano-fingers", "other-tree"])
def test_forward_kinematics_matches_chaining_joint_by_joint(model64, parents):
    """MANO's five fingers chained a level at a time, and any other tree joint by joint, give the transforms of
    4x4 matrices multiplied down the tree one joint at a time; the skinning transforms map each rest joint to its
    posed position."""
    from scipy.spatial.transform import Rotation

    from graspkit.hand import lbs

    par = model64.parents.tolist() if parents is None else parents
    J = len(par)
    assert (lbs._chains(torch.as_tensor(par)) is not None) == (parents is None)
    rng = np.random.default_rng(4)
    rot = Rotation.random(3 * J, random_state=4).as_matrix().reshape(3, J, 3, 3)
    joints = rng.normal(size=(3, J, 3)) * 0.05
    posed, R, t = lbs.rigid_transforms(torch.as_tensor(rot), torch.as_tensor(joints), torch.as_tensor(par))
    ref_posed, ref_R = _chained_reference(rot, joints, par)
    assert np.abs(posed.numpy() - ref_posed).max() < 1e-12 and np.abs(R.numpy() - ref_R).max() < 1e-12
    mapped = (R @ torch.as_tensor(joints)[..., None])[..., 0] + t
    assert torch.allclose(mapped, posed, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_rest_shapes_pose_the_same_hands_as_their_betas(side):
    """Posing hands from their blended rest shapes gives the hands of their betas (every vertex, a subset with its
    keypoints, and a subset of the hands taken by index)."""
    model = HandModel(side=side, dtype=torch.float64)
    g = torch.Generator().manual_seed(6)
    B = 4
    hp, b = torch.randn(B, 45, generator=g, dtype=torch.float64) * 0.3, torch.randn(B, 10, generator=g, dtype=torch.float64)
    go, tr = torch.randn(B, 3, generator=g, dtype=torch.float64), torch.randn(B, 3, generator=g, dtype=torch.float64) * 0.1
    full = model(hand_pose=hp, betas=b, global_orient=go, transl=tr)
    again = model(hand_pose=hp, global_orient=go, transl=tr, rest=model.rest_shapes(b))
    assert torch.allclose(again.vertices, full.vertices, atol=1e-12) and again.faces.shape == full.faces.shape
    ids = torch.arange(0, model.num_vertices, 5)
    rest = model.rest_shapes(b, ids)
    assert rest.vertices.shape == (B, len(ids) + 5, 3) and len(rest) == B
    sub = model(hand_pose=hp, global_orient=go, transl=tr, rest=rest)
    assert torch.allclose(sub.vertices, full.vertices[:, ids], atol=1e-12) and torch.allclose(sub.keypoints, full.keypoints, atol=1e-12)
    pick = torch.tensor([2, 0])
    two = model(hand_pose=hp[pick], global_orient=go[pick], transl=tr[pick], rest=rest[pick])
    assert torch.allclose(two.vertices, full.vertices[pick][:, ids], atol=1e-12)
