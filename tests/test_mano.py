"""The MANO loader on a synthetic pickle with MANO's exact structure and field names (never real weights)."""

from __future__ import annotations

import pickle
import sys
import types

import numpy as np
import pytest
import scipy.sparse
import torch
from scipy.spatial.transform import Rotation

from graspkit.errors import ModelAssetError
from graspkit.hand import HandModel, load_hand_model
from graspkit.hand.asset import PARENTS


def _fake_chumpy():
    """A stand-in 'chumpy.ch' module so the test can write chumpy-typed objects as MANO's pickles hold them."""
    mod = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = np.asarray(x)
            self._dirty_vars = set()  # chumpy objects carry bookkeeping state beside x

    Ch.__module__ = "chumpy.ch"
    Ch.__qualname__ = "Ch"
    mod.Ch = Ch
    pkg = types.ModuleType("chumpy")
    pkg.ch = mod
    return pkg, mod, Ch


def write_synthetic_mano(path, seed=0):
    """A random hand with MANO's fields: 778 vertices, 1538 faces, 16 joints, 10 betas, 135 pose correctives."""
    rng = np.random.default_rng(seed)
    pkg, mod, Ch = _fake_chumpy()
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = pkg, mod
    try:
        V = 778
        v = rng.normal(size=(V, 3)) * 0.03 + [0.08, 0, 0]
        w = rng.random((V, 16)) ** 8
        w /= w.sum(1, keepdims=True)
        jr = rng.random((16, V)) * (rng.random((16, V)) > 0.97)
        jr /= jr.sum(1, keepdims=True)
        kintree = np.stack([np.r_[4294967295, PARENTS[1:]], np.arange(16)]).astype(np.int64)
        data = {
            "hands_components": rng.normal(size=(45, 45)) * 0.1, "f": rng.integers(0, V, size=(1538, 3)).astype(np.uint32),
            "kintree_table": kintree, "J": Ch(jr @ v), "bs_style": "lbs", "hands_coeffs": rng.normal(size=(1554, 45)),
            "weights": Ch(w), "posedirs": rng.normal(size=(V, 3, 135)) * 1e-3, "hands_mean": rng.normal(size=45) * 0.1,
            "v_template": Ch(v), "shapedirs": Ch(rng.normal(size=(V, 3, 10)) * 1e-3), "bs_type": "lrotmin",
            "J_regressor": scipy.sparse.csc_matrix(jr),
        }
        with open(path, "wb") as f:
            pickle.dump(data, f, protocol=2)
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]
    return data


def reference_lbs(d, hand_pose45, betas, global_orient, transl, hands_mean=None):
    """MANO's forward written out in numpy with loops, independent of graspkit.hand.lbs."""
    v_t, sd, pd = d["v_template"].x, d["shapedirs"].x, d["posedirs"]
    w, jr = d["weights"].x, d["J_regressor"].toarray()
    pose = hand_pose45 + (hands_mean if hands_mean is not None else 0)
    v = v_t + sd @ betas
    J = jr @ v
    full = np.concatenate([global_orient, pose]).reshape(16, 3)
    R = [Rotation.from_rotvec(a).as_matrix() for a in full]
    v = v + pd @ np.concatenate([(R[j] - np.eye(3)).ravel() for j in range(1, 16)])
    G = [None] * 16
    for j in range(16):
        local = np.eye(4)
        local[:3, :3] = R[j]
        local[:3, 3] = J[j] if j == 0 else J[j] - J[PARENTS[j]]
        G[j] = local if j == 0 else G[PARENTS[j]] @ local
    out = np.zeros_like(v)
    for i in range(len(v)):
        T = sum(w[i, j] * (G[j] @ np.block([[np.eye(3), -J[j][:, None]], [np.zeros((1, 3)), 1]])) for j in range(16))
        out[i] = (T @ np.r_[v[i], 1])[:3]
    return out + transl


@pytest.fixture()
def mano_path(tmp_path):
    p = tmp_path / "MANO_RIGHT.pkl"
    data = write_synthetic_mano(p)
    assert "chumpy" not in sys.modules
    return p, data


def test_from_mano_reproduces_hand_computed_lbs(mano_path):
    path, d = mano_path
    model = HandModel.from_mano(path, dtype=torch.float64)
    assert model.num_vertices == 778 and model.side == "right"
    rng = np.random.default_rng(3)
    hp, b, go, t = rng.normal(size=45) * 0.3, rng.normal(size=10), rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.1
    out = model(hand_pose=torch.as_tensor(hp)[None], betas=torch.as_tensor(b)[None], global_orient=torch.as_tensor(go)[None],
                transl=torch.as_tensor(t)[None])
    ref = reference_lbs(d, hp, b, go, t)
    assert np.allclose(out.vertices[0].numpy(), ref, atol=1e-10)
    assert np.allclose(out.keypoints[0, 4].numpy(), ref[745])  # MANO's thumb-tip vertex


def test_from_mano_pca_and_mean(mano_path):
    path, d = mano_path
    model = HandModel.from_mano(path, use_pca=True, num_pca_comps=6, flat_hand_mean=False, dtype=torch.float64)
    coeffs = np.random.default_rng(4).normal(size=6)
    out = model(hand_pose=torch.as_tensor(coeffs)[None])
    full = coeffs @ d["hands_components"][:6]
    ref = reference_lbs(d, full, np.zeros(10), np.zeros(3), np.zeros(3), hands_mean=d["hands_mean"])
    assert np.allclose(out.vertices[0].numpy(), ref, atol=1e-10)


def test_cli_spec_and_bad_files(mano_path, tmp_path):
    path, _ = mano_path
    assert load_hand_model(f"mano:{path}").num_vertices == 778
    bad = tmp_path / "evil.pkl"

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    bad.write_bytes(pickle.dumps({"x": Evil()}))
    with pytest.raises(ModelAssetError, match="not allowed"):
        HandModel.from_mano(bad)
    partial = tmp_path / "partial.pkl"
    partial.write_bytes(pickle.dumps({"v_template": np.zeros((3, 3))}))
    with pytest.raises(ModelAssetError, match="missing"):
        HandModel.from_mano(partial)
