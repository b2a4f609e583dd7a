"""graspkit.grasp.learned.rank: the hold ranker's features are those of the hand's own frame (unchanged when object and hand
turn together) and say nothing touches a hand clear of the object; a fit's loss falls and it learns a planted rule,
deterministically; the shipped ranker loads and orders draws; ``graspkit train ranker`` labels, fits and writes
weights the sampler uses."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import ROOT, SAMPLES, run_cli

from graspkit.geometry.meshio import load_mesh
from graspkit.grasp.closing import CloseConfig, Closer
from graspkit.grasp.learned.config import SampleConfig
from graspkit.grasp.learned.labels import auc, fit_ranker, top_hold
from graspkit.grasp.learned.rank import GTTA_CLIP_CM, LINKS, N_FEATURES, RankerConfig, gtta_label, hold_features, load_ranker, principal_extents, rank_score
from graspkit.grasp.learned.refine import object_sdf, refine_grasps
from graspkit.grasp.learned.sampler import sample_grasps
from graspkit.hand import HandModel
from graspkit.nn.weights import models_dir


@pytest.fixture(scope="module")
def mug():
    return load_mesh(SAMPLES / "mug.obj").require_mesh()


@pytest.fixture(scope="module")
def closed(mug):
    """(hand, cfg, sdf, closed params (6, 61), facts) of six refined draws on the mug."""
    from dataclasses import replace

    cfg = SampleConfig(n=6, seed=4)
    hand = HandModel(dtype=torch.float32)
    sdf = object_sdf(mug, cfg)
    raw = sample_grasps(mug, replace(cfg, refine=False, rank_oversample=1), sdf=sdf).grasps.params
    params, facts = refine_grasps(mug, raw, hand, cfg, sdf)
    return hand, cfg, sdf, params, facts


def _turned(hand, params: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Hands (K, 61) turned by the rotation matrix ``rot`` about the origin, as parameters."""
    from scipy.spatial.transform import Rotation

    p = torch.as_tensor(params, dtype=torch.float32)
    with torch.no_grad():
        root = hand(hand_pose=torch.zeros(len(p), 45), global_orient=torch.zeros(len(p), 3), transl=torch.zeros(len(p), 3),
                    betas=p[:, :10]).joints[:, 0].double().numpy()  # (K, 3) the joint the global rotation turns about
    out = params.copy()
    out[:, 10:13] = Rotation.from_matrix(rot @ Rotation.from_rotvec(params[:, 10:13]).as_matrix()).as_rotvec()
    out[:, 58:61] = (root + params[:, 58:61]) @ rot.T - root
    return out


def test_features_do_not_change_when_object_and_hand_turn_together(mug, closed):
    import trimesh
    from scipy.spatial.transform import Rotation

    hand, cfg, sdf, params, facts = closed
    closer = Closer(hand, CloseConfig(stride=1))
    f = hold_features(sdf, closer, params, mug, facts["touching"])
    assert f.shape == (6, N_FEATURES) and np.isfinite(f).all()
    rot = Rotation.from_euler("xyz", [40, -25, 70], degrees=True).as_matrix()
    turned_mesh = trimesh.Trimesh(np.asarray(mug.vertices) @ rot.T, np.asarray(mug.faces), process=False)
    turned = _turned(hand, params, rot)
    g = hold_features(object_sdf(turned_mesh, cfg), closer, turned, turned_mesh, facts["touching"])
    np.testing.assert_allclose(principal_extents(turned_mesh.vertices), principal_extents(mug.vertices), atol=1e-9)
    # the same features up to the SDF grid's resampling (a new axis-aligned grid for the turned mug): contact shares
    # of points within a fraction of a millimetre of the 3 mm threshold may flip
    per_link_normals = np.stack([f[:, 8 * j + 1:8 * j + 4] for j in range(LINKS)], 1)
    per_link_normals_g = np.stack([g[:, 8 * j + 1:8 * j + 4] for j in range(LINKS)], 1)
    assert np.median(np.abs(per_link_normals - per_link_normals_g)) < 0.02
    w = LINKS * 8
    np.testing.assert_allclose(f[:, w:w + 4], g[:, w:w + 4], atol=0.1)  # evenness and mean normal: the grid's normals
    np.testing.assert_allclose(f[:, w + 4:w + 7], g[:, w + 4:w + 7], atol=1e-4)  # the vertex mean from the palm, dm
    np.testing.assert_allclose(f[:, w + 8:], g[:, w + 8:], atol=1e-5)  # extents, pose, opposition
    # in the world frame the mean normal would have turned by 40-70 degrees: here it stays within the grid's resampling
    world = np.abs(f[:, w + 1:w + 4] - f[:, w + 1:w + 4] @ rot.T).max()
    assert world > 0.3 and np.abs(f[:, w + 1:w + 4] - g[:, w + 1:w + 4]).max() < 0.1


def test_a_hand_clear_of_the_object_touches_nothing(mug, closed):
    hand, cfg, sdf, params, facts = closed
    away = params.copy()
    away[:, 58:61] += np.array([0.0, 0.0, 0.3])  # 30 cm above the mug
    f = hold_features(sdf, Closer(hand, CloseConfig(stride=3)), away, mug, np.zeros((len(away), LINKS), dtype=bool))
    shares = f[:, 0:LINKS * 8:8]
    assert (shares == 0).all() and (f[:, LINKS * 8] == 0).all() and (f[:, -1] == 0).all()
    assert (f[:, 7:LINKS * 8:8] == -10.0).all()  # every link's nearest point clipped at 10 mm clear
    near = hold_features(sdf, Closer(hand, CloseConfig(stride=3)), params, mug, facts["touching"])
    assert (near[:, 0:LINKS * 8:8].sum(1) > 0).all()  # the refined hands touch


def test_fit_learns_a_planted_rule_and_its_loss_falls():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3000, N_FEATURES)).astype(np.float32)
    hold = (x[:, 5] + 0.5 * x[:, 40] + 0.3 * rng.normal(size=3000)) > 0.8
    feats = {"coarse": x, "full": x * 2.0 + 1.0}
    cfg = RankerConfig(epochs=15, seed=3)
    net, hist = fit_ranker(feats, hold, cfg)
    for stage in ("coarse", "full"):
        losses = [h["loss"] for h in hist if h["stage"] == stage]
        assert losses[-1] < 0.6 * losses[0]
    xt = rng.normal(size=(400, N_FEATURES)).astype(np.float32)
    ht = (xt[:, 5] + 0.5 * xt[:, 40]) > 0.8
    assert auc(net.score("coarse", xt), ht) > 0.9 and auc(net.score("full", xt * 2.0 + 1.0), ht) > 0.9
    net2, _ = fit_ranker(feats, hold, cfg)
    assert np.array_equal(net.score("full", xt), net2.score("full", xt))


def test_gtta_heads_learn_a_planted_displacement():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3000, N_FEATURES)).astype(np.float32)
    hold = x[:, 5] > 0.8
    disp_m = np.clip(0.04 + 0.02 * x[:, 9:10] + 0.003 * rng.normal(size=(3000, 3)), 0.0, None)  # (N, 3) metres, 3 directions
    disp_m[0, :] = np.nan  # every direction failed: left out of the fit
    disp_m[1, 0] = np.nan  # one failed: the mean of the others
    label = gtta_label(disp_m)
    assert np.isnan(label[0]) and np.isclose(label[1], 100 * disp_m[1, 1:].mean(), rtol=1e-5)
    assert np.nanmax(label) <= GTTA_CLIP_CM
    cfg = RankerConfig(epochs=15, seed=3, gtta=True)
    net, hist = fit_ranker({"coarse": x, "full": x}, hold, cfg, gtta=label)
    assert set(net.heads) == {"coarse", "full", "coarse_gtta", "full_gtta"}
    losses = [h["loss"] for h in hist if h["stage"] == "full_gtta"]
    assert losses[-1] < 0.3 * losses[0]
    xt = rng.normal(size=(400, N_FEATURES)).astype(np.float32)
    truth = np.clip(4.0 + 2.0 * xt[:, 9], 0.0, GTTA_CLIP_CM)
    assert np.corrcoef(net.gtta_cm("full", xt), truth)[0, 1] > 0.9
    assert np.array_equal(rank_score(net, "full", xt), net.score("full", xt))  # no weight: the ranker's score
    plain, _ = fit_ranker({"coarse": x, "full": x}, hold, RankerConfig(epochs=2))
    assert plain.gtta_cm("full", xt) is None


def test_top_hold_keeps_each_groups_best():
    score = np.array([0.1, 0.9, 0.5, 0.2, 0.8, 0.3])
    hold = np.array([True, False, False, False, True, True])
    group = np.array([0, 0, 0, 1, 1, 1])
    assert top_hold(score, hold, group, 1) == 50.0  # group 0 keeps draw 0 (held), group 1 draw 3 (dropped)
    assert top_hold(score, hold, group, 2) == 50.0
    assert auc(-hold.astype(float), hold) == 1.0 and auc(hold.astype(float), hold) == 0.0


def test_shipped_ranker_loads_and_orders_draws(mug, closed):
    hand, cfg, sdf, params, facts = closed
    card = json.loads((models_dir() / "hold_ranker.card.json").read_text())
    for key in ("data", "command", "seed", "epochs", "training_seconds", "validation"):
        assert key in card, key
    assert card["model"] == "hold_ranker" and len(card["data"]["sha256"]) == 64
    assert (models_dir() / "hold_ranker.safetensors").stat().st_size < 1e6
    net, config, _ = load_ranker("hold_ranker")
    f = hold_features(sdf, Closer(hand, CloseConfig(stride=1)), params, mug, facts["touching"])
    s = net.score("full", f)
    assert s.shape == (6,) and np.isfinite(s).all() and np.array_equal(s, net.score("full", f))
    res = sample_grasps(mug, SampleConfig(n=4, seed=2))
    assert res.model["ranker"]["name"] == "hold_ranker" and res.model["ranker"]["card"]["model"] == "hold_ranker"
    plain = sample_grasps(mug, SampleConfig(n=4, seed=2, ranker=None))
    assert "ranker" not in plain.model and plain.grasps.params.shape == res.grasps.params.shape


def test_labelled_files_closed_otherwise_are_stale(tmp_path):
    """A run folder's labelled file is reused only when its draws were closed as asked: the thumb swing and the
    prescreen's stride and steps (files from before the prescreen was recorded: every 3rd vertex, 60 steps)."""
    from graspkit.grasp.learned.labels import LEGACY_PRESCREEN, _stale, resolved_closing

    p = tmp_path / "a.npz"
    np.savez(p, thumb_open_deg=np.float64(-20), prescreen_stride=np.int64(6), prescreen_steps=np.int64(40))
    assert not _stale(p, 0, (-20.0, 6, 40))
    assert _stale(p, 0, (-20.0, 3, 60)) and _stale(p, 0, (-20.0, 6, 60)) and _stale(p, 0, (0.0, 6, 40))
    assert _stale(p, 3, (-20.0, 6, 40))  # gtta labels asked for, none there
    legacy = tmp_path / "b.npz"
    np.savez(legacy, thumb_open_deg=np.float64(0))
    assert LEGACY_PRESCREEN == (3, 60) and not _stale(legacy, 0, (0.0, 3, 60)) and _stale(legacy, 0, (0.0, 6, 40))
    assert _stale(tmp_path / "missing.npz", 0, (0.0, 3, 60))
    d = SampleConfig()
    assert resolved_closing() == (d.refine_thumb_open_deg, d.prescreen_stride, d.prescreen_steps)
    assert resolved_closing(0, 3, 60) == (0.0, 3, 60)


def test_cli_train_ranker_labels_fits_and_the_sampler_uses_it(tmp_path):
    out = tmp_path / "rk"
    r = run_cli(["train", "ranker", "--data", ROOT / "data" / "grasps", "--objects", "2", "--val-objects", "1", "--draws", "4",
                 "--gtta-dirs", "3", "--epochs", "3", "--workers", "1", "-o", out, "-q"])
    assert r.exit_code == 0, r.output
    assert len(list((out / "draws").glob("*.npz"))) == 2 and len(list((out / "val").glob("*.npz"))) == 1
    card = json.loads((out / "model.card.json").read_text())
    assert card["data"]["training_draws"] == 8 and card["validation"]["draws"] == 4
    assert card["command"].startswith("graspkit train ranker") and "--objects 2" in card["command"]
    net, _, _ = load_ranker(str(out / "model.safetensors"))
    assert set(net.heads) == {"coarse", "full", "coarse_gtta", "full_gtta"}  # with gtta labels
    lab = np.load(out / "draws" / "00000.npz")
    assert lab["gtta"].shape == (4, 3) and np.allclose(np.linalg.norm(lab["gtta_dir"], axis=2), 1.0, atol=1e-6)
    assert np.nanmax(lab["gtta"]) < 0.2  # metres: 35 steps of free fall go 10.4 cm
    assert "gtta_cm_best_1" in card["validation"]["full"]
    assert float(lab["thumb_open_deg"]) == SampleConfig().refine_thumb_open_deg and "--thumb-open-deg -20" in card["command"]
    d = SampleConfig()
    assert (int(lab["prescreen_stride"]), int(lab["prescreen_steps"])) == (d.prescreen_stride, d.prescreen_steps)
    assert f"--prescreen-stride {d.prescreen_stride} --prescreen-steps {d.prescreen_steps}" in card["command"]
    # asked for draws closed otherwise, the run folder's files are labelled anew, not reused
    r = run_cli(["train", "ranker", "--data", ROOT / "data" / "grasps", "--objects", "2", "--val-objects", "1", "--draws", "4",
                 "--thumb-open-deg", "0", "--prescreen-stride", "3", "--prescreen-steps", "60", "--epochs", "1", "--workers", "1", "-o", out, "-q"])
    assert r.exit_code == 0, r.output
    again = np.load(out / "draws" / "00000.npz")
    assert float(again["thumb_open_deg"]) == 0.0 and not np.array_equal(again["full"], lab["full"])
    assert (int(again["prescreen_stride"]), int(again["prescreen_steps"])) == (3, 60)
    mug = load_mesh(SAMPLES / "mug.obj").require_mesh()
    res = sample_grasps(mug, SampleConfig(n=3, seed=0, ranker=str(out / "model.safetensors")))
    assert res.grasps.params.shape == (3, 61) and res.model["ranker"]["weights"].endswith("model.safetensors")
