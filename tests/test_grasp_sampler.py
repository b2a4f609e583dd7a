"""graspkit.grasp.learned.sampler with the shipped weights: K grasps of the right shape, finite, deterministic with a seed;
the refinement touches without sinking in; --up keeps hands off the base; the CLI default is the learned sampler."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import SAMPLES, run_cli

from graspkit.geometry.meshio import load_mesh
from graspkit.grasp.learned.config import SampleConfig
from graspkit.grasp.learned.sampler import sample_grasps
from graspkit.hand import HandModel
from graspkit.nn.weights import models_dir

SHIPPED = ("dvqvae2", "dvqvae", "cvae")


@pytest.fixture(scope="module")
def mug():
    return load_mesh(SAMPLES / "mug.obj").require_mesh()


def _hands(params):
    model = HandModel(dtype=torch.float64)
    p = torch.as_tensor(params)
    with torch.no_grad():
        out = model.pose_grasps(p)
    return out.vertices.numpy(), out.faces.numpy()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_weights_have_a_card_and_sample(mug, name):
    path = models_dir() / f"{name}.safetensors"
    card = json.loads((models_dir() / f"{name}.card.json").read_text())
    for key in ("data", "command", "seed", "epochs", "training_seconds", "validation"):
        assert key in card, key
    assert card["model"] == name and len(card["data"]["sha256"]) == 64 and path.stat().st_size < 15e6
    a = sample_grasps(mug, SampleConfig(n=6, model=name, refine=False, seed=7))
    b = sample_grasps(mug, SampleConfig(n=6, model=name, refine=False, seed=7))
    c = sample_grasps(mug, SampleConfig(n=6, model=name, refine=False, seed=8))
    assert a.grasps.params.shape == (6, 61) and np.isfinite(a.grasps.params).all()
    assert np.array_equal(a.grasps.params, b.grasps.params) and not np.array_equal(a.grasps.params, c.grasps.params)
    assert a.model["kind"] == name


def test_refinement_touches_without_sinking_in(mug):
    from graspkit.geometry.solid import Solid

    obj = Solid(np.asarray(mug.vertices), np.asarray(mug.faces))
    res = sample_grasps(mug, SampleConfig(n=8, seed=1))
    hv, _ = _hands(res.grasps.params)
    depth_mm = np.array([-obj.signed_distance(v).min() * 1000 for v in hv])
    near_mm = np.array([obj.distance(v).min() * 1000 for v in hv])
    assert (depth_mm < 4.0).all()  # links stop at a 0.75 mm squeeze; a step's overshoot at most
    assert (near_mm < 5.0).mean() >= 0.75  # the hands touch the mug (gtta's 5 mm contact)
    assert (res.grasps.metrics["touching_links"] >= 1).mean() >= 0.75


def test_refined_fingers_rest_on_a_coin_instead_of_closing_through_it():
    """A 2.3 mm coin lying flat (its faces between two planes of the refinement's grid, so no link ever reads the
    0.75 mm squeeze): with ``close_exit`` the links stop in it, and little of the coin is inside the hand; without,
    fingers close through it, the coin ends up inside them (up to all of its 1.13 cm³)."""
    import trimesh

    from graspkit.metrics.penetration import exact_volume

    coin = trimesh.creation.cylinder(radius=0.0125, height=0.0023, sections=48)
    inside = {}
    for exit_ in (True, False):
        res = sample_grasps(coin, SampleConfig(n=8, seed=0, close_exit=exit_, handles="off"))
        hv, hf = _hands(res.grasps.params)
        inside[exit_] = np.array([exact_volume(v, hf, coin.vertices, coin.faces) for v in hv])  # (8,) cm³ of the coin in the hand
        assert (res.grasps.metrics["touching_links"] >= 2).all()
    assert (inside[True] < 0.45).all() and inside[True].mean() < 0.25
    assert inside[False].mean() > 2 * inside[True].mean()


def test_refinement_swings_the_thumb_open_before_closing(mug):
    from graspkit.grasp.closing import CloseConfig, Closer
    from graspkit.grasp.learned.refine import refine_grasps
    from graspkit.metrics.simulate import hand_link_groups

    raw = sample_grasps(mug, SampleConfig(n=6, seed=3, refine=False, rank_oversample=1)).grasps.params
    hand = HandModel(dtype=torch.float32)
    groups = hand_link_groups(hand.num_vertices)
    p = torch.as_tensor(raw, dtype=torch.float32)
    closer = Closer(hand, CloseConfig(open_fraction=0.15))
    spans = {}
    for deg in (0.0, SampleConfig().refine_thumb_open_deg):
        pose = closer.preshape(p, ["precision"] * len(p), np.full(len(p), np.radians(deg)))
        with torch.no_grad():
            v = hand(hand_pose=pose, global_orient=p[:, 10:13], transl=p[:, 58:61], betas=p[:, :10]).vertices.numpy()
        spans[deg] = np.linalg.norm(v[:, groups[15]].mean(1) - v[:, groups[3]].mean(1), axis=1)  # thumb to index tip, metres
    assert SampleConfig().refine_thumb_open_deg == -20.0
    assert (spans[-20.0] > spans[0.0] + 0.005).all()  # the open pre-shape spans wider objects
    cfg0, cfg20 = SampleConfig(refine_thumb_open_deg=0.0), SampleConfig()
    c0, _ = refine_grasps(mug, raw, hand, cfg0)
    c20, f20 = refine_grasps(mug, raw, hand, cfg20)
    assert not np.allclose(c0[:, 13:58], c20[:, 13:58]) and (f20["touching"].sum(1) >= 1).all()


def test_prescreen_passes_on_the_draws_the_full_closing_ranks_best(mug):
    """The coarse closing (the defaults: every 6th vertex, 40 steps) is a proxy for the full one: the finalists it passes on rank,
    among all draws closed on the full hand, well above the middle (a random pick: 0.5), over four seeds (one seed alone
    swings: 0.27-0.37 of the draws on the mug at the defaults); and the grasps kept touch."""
    from dataclasses import replace

    from graspkit.grasp.learned.rank import rank_refined
    from graspkit.grasp.learned.refine import object_sdf, refine_grasps
    from graspkit.grasp.learned.sampler import prescreen

    hand = HandModel(dtype=torch.float32)
    means = []
    for seed in (3, 4, 5, 6):
        cfg = SampleConfig(n=10, seed=seed)
        sdf = object_sdf(mug, cfg)
        raw = sample_grasps(mug, replace(cfg, n=cfg.n * cfg.rank_oversample, refine=False), sdf=sdf).grasps.params  # (120, 61)
        full, facts = refine_grasps(mug, raw, hand, cfg, sdf)
        rank_full = np.empty(len(raw), dtype=np.int64)
        rank_full[rank_refined(mug, full, facts, hand, cfg, sdf)] = np.arange(len(raw))  # 0 best
        passed = prescreen(mug, raw, hand, cfg, sdf)
        assert len(passed) == cfg.n * cfg.finalists
        means.append(rank_full[passed].mean() / len(raw))
    assert np.mean(means) < 0.35 and max(means) < 0.42
    res = sample_grasps(mug, cfg, sdf=sdf)
    assert len(res.grasps.params) == cfg.n and (res.grasps.metrics["touching_links"] >= 3).mean() >= 0.8


def test_hull_volume_estimates_the_hand_inside_the_convex_hull(mug):
    """The ranking's estimate of the volume that the paper's dvq counts: against manifold3d's exact intersection of
    the hand with the mug's convex hull (its cavity and the handle's hole included), on sampled grasps; 0 far away;
    and a weight on it in the ranking keeps hands with less of it."""
    from graspkit.grasp.closing import Closer
    from graspkit.grasp.learned.rank import hull_planes, hull_volume_cm3
    from graspkit.metrics.penetration import exact_volume

    params = sample_grasps(mug, SampleConfig(n=12, seed=2, rank_oversample=4)).grasps.params
    planes = hull_planes(mug.vertices)
    hand = HandModel(dtype=torch.float32)
    est = hull_volume_cm3(planes, Closer(hand), params)
    hull = mug.convex_hull
    hv, hf = _hands(params)
    exact = np.array([exact_volume(v, hf, np.asarray(hull.vertices), np.asarray(hull.faces)) for v in hv])
    assert exact.max() > 0.5  # some hands lie inside the hull, or the comparison says nothing
    assert abs(est.mean() - exact.mean()) < 0.35 * exact.mean() and np.corrcoef(est, exact)[0, 1] > 0.7
    far = params.copy()
    far[:, 58:61] += 0.3  # 30 cm away
    assert np.all(hull_volume_cm3(planes, Closer(hand), far) == 0)
    assert SampleConfig().rank_hull_weight == 0.1 and SampleConfig().rank_hull_gate
    base = sample_grasps(mug, SampleConfig(n=6, seed=4, rank_hull_weight=0.0))
    weighted = sample_grasps(mug, SampleConfig(n=6, seed=4, rank_hull_weight=0.2, rank_hull_gate=False))
    gated = sample_grasps(mug, SampleConfig(n=6, seed=4, rank_hull_weight=0.2, rank_hull_gate=True))
    vol = {k: hull_volume_cm3(planes, Closer(hand), r.grasps.params).mean() for k, r in (("base", base), ("weighted", weighted), ("gated", gated))}
    # the gate scales the term by the chance of not holding (< 1): it moves the ranking less than the term alone
    assert vol["weighted"] < vol["gated"] < vol["base"], vol
    # the gate needs the ranker's probability: without a ranker a gated term is left out, an ungated one counts
    from graspkit.grasp.learned.rank import hull_ranks

    assert hull_ranks(SampleConfig()) and not hull_ranks(SampleConfig(ranker=None)) and hull_ranks(SampleConfig(ranker=None, rank_hull_gate=False))
    plain = SampleConfig(n=6, seed=4, ranker=None)
    assert np.array_equal(sample_grasps(mug, plain).grasps.params, sample_grasps(mug, replace(plain, rank_hull_weight=0.0)).grasps.params)


def test_up_keeps_hands_off_the_base(mug):
    from graspkit.grasp.types import from_below

    res = sample_grasps(mug, SampleConfig(n=10, up="z", seed=2))
    hv, _ = _hands(res.grasps.params)
    low = from_below(hv, np.asarray(mug.vertices), "z")
    assert np.array_equal(low, res.grasps.metrics["from_below"] == 1)
    assert low.sum() <= 1


def test_cli_sample_defaults_to_the_learned_sampler(tmp_path):
    from graspkit.hand.params import GraspSet

    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--seed", "4", "-o", tmp_path, "-q"])
    assert res.exit_code == 0, res.stdout
    gs = GraspSet.load(tmp_path / "mug.grasps.json")
    prov = json.loads((tmp_path / "mug.grasps.json.prov.json").read_text())
    assert len(gs) == 3 and prov["model"]["kind"] == "dvqvae2" and prov["model"]["card"]["command"].startswith("graspkit train grasp")
    assert prov["model"]["ranker"]["card"]["command"].startswith("graspkit train ranker")  # the grasps name the ranker that chose them
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mug.grasps.json", "mug.grasps.json.prov.json", "summary.json"]
    plain = tmp_path / "plain"
    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--seed", "4", "--ranker", "none", "-o", plain, "-q"])
    assert res.exit_code == 0, res.stdout
    prov = json.loads((plain / "mug.grasps.json.prov.json").read_text())
    assert "ranker" not in prov["model"] and prov["config"]["ranker"] is None
    assert not np.array_equal(GraspSet.load(plain / "mug.grasps.json").params, gs.params)  # another ranking, other grasps
    hull = tmp_path / "hull"
    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--seed", "4", "--hull-weight", "0.2", "--no-hull-gate", "-o", hull, "-q"])
    assert res.exit_code == 0, res.stdout
    assert [json.loads((hull / "mug.grasps.json.prov.json").read_text())["config"][k] for k in ("rank_hull_weight", "rank_hull_gate")] == [0.2, False]
    assert [json.loads((tmp_path / "mug.grasps.json.prov.json").read_text())["config"][k] for k in ("rank_hull_weight", "rank_hull_gate")] == [0.1, True]
    few = tmp_path / "few"
    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--seed", "4", "--draws", "2", "-o", few, "-q"])
    assert res.exit_code == 0, res.stdout
    assert json.loads((few / "mug.grasps.json.prov.json").read_text())["config"]["rank_oversample"] == 2
    assert json.loads((tmp_path / "mug.grasps.json.prov.json").read_text())["config"]["rank_oversample"] == SampleConfig().rank_oversample == 12
    assert not np.array_equal(GraspSet.load(few / "mug.grasps.json").params, gs.params)  # other draws ranked, other grasps
    res = run_cli(["sample", SAMPLES / "mug.obj", "--method", "close", "--ranker", "none", "-o", tmp_path / "x", "-q"])
    assert res.exit_code != 0 and "--ranker" in res.output
    res = run_cli(["sample", SAMPLES / "mug.obj", "--method", "close", "--draws", "4", "-o", tmp_path / "x", "-q"])
    assert res.exit_code != 0 and "--draws" in res.output


def test_cli_sample_never_imports_open3d(tmp_path):
    """The default ``graspkit sample`` (learned draws, refined and ranked on the banded SDF grid) runs without open3d,
    whose import was 0.8 s of the 5 s command: the grid comes from libigl (``synth.geometry._banded_signed_distance``)."""
    import subprocess
    import sys

    code = ("import sys\nfrom graspkit.cli.main import app\n"
            f"try:\n    app(['sample', {str(SAMPLES / 'mug.obj')!r}, '-n', '2', '-o', {str(tmp_path)!r}, '-q'])\nexcept SystemExit:\n    pass\n"
            "sys.stderr.write('OPEN3D=' + str('open3d' in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert (tmp_path / "mug.grasps.json").is_file(), out.stderr
    assert out.stderr.split("OPEN3D=")[-1].strip() == "False", out.stderr


def test_validate_keeps_only_grasps_that_hold_and_stops_testing_once_enough_held(mug, tmp_path):
    """``sample_validated``: every grasp returned holds in the strict test (rerun here from the grasps alone), there
    are exactly n of them, and no grasp is tested after the n-th held (``drawn`` counts the tests)."""
    from graspkit.grasp.learned.sampler import sample_validated
    from graspkit.metrics.simulate import ObjectDecomposition, strict_test

    res, counts = sample_validated(mug, SampleConfig(n=2, seed=3), max_rounds=10, cache_dir=str(tmp_path))
    # held is exactly n: the testing stopped at the n-th grasp that held (before, a round's every grasp was tested)
    assert counts["held"] == 2 and len(res.grasps) == 2 and (res.grasps.metrics["holds[strict]"] == 1).all()
    assert counts["drawn"] >= 2 and counts["rounds"] >= 1
    dec = ObjectDecomposition(np.asarray(mug.vertices), np.asarray(mug.faces), str(tmp_path))
    hv, faces = _hands(res.grasps.params)
    assert all(strict_test(v, faces, dec, stop_early=True).holds for v in hv)


def test_validate_over_rounds_records_which_grasps_the_library_gave(mug, tmp_path):
    """With the retrieval, ``--validate``'s first round ranks the library's grasps and later rounds the model's draws
    alone: a run of two rounds keeps grasps of both, and its ``retrieved`` metric covers every grasp (it once failed
    with a KeyError when a second round was needed)."""
    from graspkit.grasp.learned.sampler import sample_validated

    res, counts = sample_validated(mug, SampleConfig(n=3, seed=0), max_rounds=10, cache_dir=str(tmp_path), round_depth=1)
    assert counts["rounds"] == 2 and counts["held"] == 3  # the first round's 3 best: 2 held
    got = res.grasps.metrics["retrieved"]
    assert len(got) == 3 and got[0] == 1 and got[-1] == 0  # the second round's grasp is the model's


def test_strict_tests_in_two_processes_keep_the_same_grasps_and_counts(mug, tmp_path):
    """``StrictTester`` with two processes reads the verdicts in the ranking's order: ``sample_validated`` keeps the
    same grasps, bitwise, and counts the same tests as with one; and the tester's verdicts are ``strict_test``'s."""
    from graspkit.grasp.learned.sampler import sample_validated
    from graspkit.metrics.simulate import ObjectDecomposition, StrictTester, strict_test

    cfg = SampleConfig(n=3, seed=5, retrieve=0)  # the learned draws alone: with the library's grasps all three first tested hold
    one, c1 = sample_validated(mug, cfg, max_rounds=10, cache_dir=str(tmp_path))
    two, c2 = sample_validated(mug, cfg, max_rounds=10, cache_dir=str(tmp_path), test_workers=2)
    assert c1 == c2 and c1["drawn"] > c1["held"]  # some tested grasps dropped, so the order mattered
    np.testing.assert_array_equal(one.grasps.params, two.grasps.params)
    dec = ObjectDecomposition(np.asarray(mug.vertices), np.asarray(mug.faces), str(tmp_path))
    res = sample_grasps(mug, SampleConfig(n=6, seed=1))
    hv, faces = _hands(res.grasps.params)
    with StrictTester(faces, dec, workers=2) as tester:
        ok, tested = tester.first_holding(hv, need=len(hv) + 1)  # never enough: every hand tested
    assert tested == len(hv)
    assert ok.tolist() == [strict_test(v, faces, dec, stop_early=True).holds for v in hv]
