"""Grasp synthesis: energy terms against hand-computed values, the optimiser lowers the energy, validation is real."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspkit.errors import InputError
from graspkit.geometry.sdf import SDFGrid
from graspkit.grasp.closing import angles_to_hand_pose
from graspkit.grasp.geometry import CapsuleProxy
from graspkit.grasp.synth.api import synthesize
from graspkit.grasp.synth.config import SynthConfig
from graspkit.grasp.synth.init import InitConfig, initial_placements
from graspkit.grasp.synth.optimize import _Problem, contact_distance, force_closure, inside_depth, optimise, pose_prior, self_penetration
from graspkit.grasp.types import types_for_object
from graspkit.hand import HandModel
from graspkit.hand.anatomy import limit_violation


def test_contact_distance_smooth_l1():
    sd = torch.tensor([[-0.5, 0.5, 3.0]])  # mm
    m = torch.tensor([[True, True, False]])
    # |0| -> 0; |1.0| at beta 1 -> 0.5 * 1^2 = 0.5; the masked 3 mm contact is ignored
    assert contact_distance(sd, m, -0.5).item() == pytest.approx(0.5)
    assert contact_distance(torch.tensor([[2.5]]), torch.tensor([[True]]), -0.5).item() == pytest.approx(3.0 - 0.5)  # |x| - 0.5


def test_force_closure_antipodal_vs_same_side():
    c = torch.zeros(3)
    x = torch.tensor([[[0.05, 0, 0], [-0.05, 0, 0]]])
    n_out = x / 0.05  # outward normals of a sphere
    assert force_closure(x, n_out, c, 0.1).item() == pytest.approx(0.0, abs=1e-12)
    same = torch.tensor([[[0.05, 0, 0], [0.05, 0.001, 0]]])
    n_same = torch.tensor([[[1.0, 0, 0], [1.0, 0, 0]]])
    # net force (2, 0, 0) -> 4; torque: r2 x n = (0.5, 0.01, 0) x (1, 0, 0) = (0, 0, -0.01) -> 1e-4
    assert force_closure(same, n_same, c, 0.1).item() == pytest.approx(4.0 + 1e-4, rel=1e-6)


def test_penetration_terms_sum_the_depth_inside_in_mm():
    sd = torch.tensor([[-0.002, 0.001, -0.0005], [0.003, 0.0, 0.01]])  # metres, negative inside
    assert torch.allclose(inside_depth(sd), torch.tensor([2.5, 0.0]))


def test_self_penetration_counts_overlap_between_paired_capsules_only():
    # three "capsules" of one sphere each: 0 and 1 overlap by 5 mm, 2 overlaps 0 by 10 mm but is not a pair of it
    spheres = torch.tensor([[[[0.0, 0, 0]], [[0.015, 0, 0]], [[-0.01, 0, 0]]]])  # (1, 3, 1, 3)
    radius = torch.tensor([0.01, 0.01, 0.01])
    assert self_penetration(spheres, radius, torch.tensor([[0, 1]])).item() == pytest.approx(5.0, rel=1e-5)
    assert self_penetration(spheres, radius, torch.tensor([[0, 1], [1, 2]])).item() == pytest.approx(5.0, rel=1e-5)  # 1-2: 25 mm apart
    assert self_penetration(spheres, radius, torch.tensor([[0, 2]])).item() == pytest.approx(10.0, rel=1e-5)


def test_pose_prior_and_joint_limits_by_hand():
    ang = torch.zeros(1, 15, 3, dtype=torch.float64)
    ang[0, 0, 2], ang[0, 4, 1] = 0.3, -0.15
    assert pose_prior(ang, 0.3).item() == pytest.approx(1.0 + 0.25)
    model = HandModel(dtype=torch.float64)
    a = model.asset
    frames = torch.as_tensor(np.asarray(a.joint_frames)[1:])
    lim = torch.as_tensor(np.asarray(a.limits)[1:])
    inside = 0.5 * (lim[..., 0] + lim[..., 1])[None]  # every angle mid-range
    assert float(limit_violation(angles_to_hand_pose(inside, frames), a.joint_frames, a.limits)) == pytest.approx(0.0, abs=1e-10)
    over = inside.clone()
    over[0, 3, 2] = lim[3, 2, 1] + 0.1  # the index MCP bent 0.1 rad past its limit, the thumb IP 0.2 rad below its own
    over[0, 14, 2] = lim[14, 2, 0] - 0.2
    assert float(limit_violation(angles_to_hand_pose(over, frames), a.joint_frames, a.limits)) == pytest.approx(0.01 + 0.04, rel=1e-6)


def test_sdf_grid_and_capsules():
    s = trimesh.creation.icosphere(4, 0.05)
    g = SDFGrid.from_mesh(s.vertices, s.faces, 48, 0.03, dtype=torch.float64)
    pts = torch.tensor([[0.02, 0, 0], [0.07, 0, 0], [0, 0.0, -0.06], [0.2, 0, 0]], dtype=torch.float64)
    assert torch.allclose(g(pts), torch.tensor([-0.03, 0.02, 0.01, 0.15], dtype=torch.float64), atol=1.5e-3)  # off the kink at the centre
    model = HandModel(dtype=torch.float64)
    caps = CapsuleProxy.from_model(model)
    assert len(caps.radius) == 19 and (caps.radius > 0.003).all() and (caps.radius < 0.03).all()
    out = model()
    a, b = caps.segments(out.joints, out.keypoints[:, [4, 8, 12, 16, 20]])
    # the hand's own joints lie inside its capsules, a point 10 cm away does not
    assert (caps.signed_distance(out.joints, a, b) < 0).all()
    assert caps.signed_distance(torch.tensor([[[0.0, 0.0, 0.3]]], dtype=torch.float64), a, b).item() > 0.2


def test_types_for_object_by_size():
    assert "pinch" in types_for_object(np.array([0.2, 0.05, 0.02]))
    assert "medium_wrap" in types_for_object(np.array([0.2, 0.08, 0.08]))


def test_optimiser_lowers_the_energy():
    box = trimesh.creation.box((0.06, 0.06, 0.12))
    model = HandModel()
    cfg = SynthConfig(iterations=40)
    rng = np.random.default_rng(0)
    problem = _Problem(model, box, cfg, rng)
    init = initial_placements(box, model, 4, rng, InitConfig(standoff_m=0.015, grasp_types=("medium_wrap",)))
    cids, cmask = problem.contacts_for(init.grasp_type, np.random.default_rng(1))
    p = torch.as_tensor(init.params, dtype=torch.float32)
    tp = torch.stack([model.canonical_pose(t) for t in init.grasp_type])
    before = problem.energy(p[:, 13:58], p[:, 10:13], p[:, 58:61], cids, cmask, tp)["total"]
    params, terms = optimise(problem, init, np.random.default_rng(1))
    assert terms["total"].mean() < 0.7 * before.mean().item()
    assert params.shape == (4, 61) and np.isfinite(params).all()


def test_synthesize_validates_with_real_physics(tmp_path):
    from graspkit.metrics.simulate import ObjectDecomposition, strict_test

    box = trimesh.creation.box((0.03, 0.05, 0.09))
    res = synthesize(box, 12, seed=0, config=SynthConfig(require_hold=True), cache_dir=str(tmp_path))
    m = res.all_grasps.metrics
    assert sum(res.reject_reasons.values()) + res.n_accepted == 12  # every wanted candidate accounted for
    assert np.isfinite(m["penetration_volume_cm3[exact]"]).all() and np.isfinite(m["penetration_depth_cm[exact]"]).all()
    assert res.n_accepted >= 1
    # an accepted grasp passed every gate: penetration bounds, contact and the strict hold test ...
    for i in np.flatnonzero(m["accepted"] == 1):
        assert m["penetration_depth_cm[exact]"][i] <= 0.3 and m["holds[strict]"][i] == 1 and m["contact[gtta]"][i] == 1
    # ... and holds when simulated again in full (no early stop), as a fresh hand mesh from its parameters
    g = res.grasps
    model = HandModel(dtype=torch.float64)
    p = torch.as_tensor(g.params[:1])
    with torch.no_grad():
        out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    again = strict_test(out.vertices[0].numpy(), out.faces.numpy(), ObjectDecomposition(box.vertices, box.faces, tmp_path))
    assert again.holds and max(again.displacement_m.values()) < 0.02


def test_synthesize_by_optimisation_still_runs(tmp_path):
    box = trimesh.creation.box((0.05, 0.05, 0.10))
    res = synthesize(box, 2, seed=0, config=SynthConfig(method="optimize", iterations=20, require_hold=False), cache_dir=str(tmp_path))
    assert res.n_candidates == 2 and sum(v for k, v in res.reject_reasons.items()) + res.n_accepted == 2


def test_type_cap_keeps_the_best_of_a_dominant_type():
    from graspkit.grasp.synth.api import cap_types

    types = ["pinch"] * 6 + ["tripod"] * 2
    keep = np.ones(8, dtype=bool)
    score = np.array([5, 1, 4, 2, 3, 6, 1, 1], dtype=float)
    out = cap_types(types, keep, score, 0.5)
    assert out[6] and out[7]  # the minority type is untouched
    assert out[:6].sum() == 4 and set(np.flatnonzero(out[:6])) == {1, 3, 4, 2}  # the 4 lowest scores of the pinches
    assert cap_types(["pinch"] * 3, np.ones(3, bool), np.zeros(3), 0.5).all()  # one type only: nothing to balance


def test_synthesize_rounds_stops_once_enough_are_validated(tmp_path):
    from graspkit.grasp.synth.api import synthesize_rounds

    box = trimesh.creation.box((0.03, 0.05, 0.09))
    cfg = SynthConfig(require_hold=False)
    model = HandModel()
    res = synthesize_rounds(box, 4, 3, 6, seed=5, config=cfg, model=model, cache_dir=str(tmp_path))
    # the rounds are synthesize's with seeds 5, 6, ...: the same candidates, counted and merged
    alone = [synthesize(box, 3, seed=5 + r, config=cfg, model=model, cache_dir=str(tmp_path)) for r in range(res.rounds)]
    validated = np.cumsum([a.n_accepted for a in alone])
    assert res.n_candidates == sum(a.n_candidates for a in alone) == len(res.all_grasps)
    np.testing.assert_allclose(res.all_grasps.params, np.concatenate([a.all_grasps.params for a in alone]))
    assert validated[-1] >= 4 and (res.rounds == 1 or validated[-2] < 4)  # stopped at the first round that reached 4
    assert res.n_accepted == 4 == len(res.grasps) and res.reject_reasons.get("surplus", 0) == validated[-1] - 4
    np.testing.assert_allclose(res.grasps.params, np.concatenate([a.grasps.params for a in alone if a.grasps is not None])[:4])
    assert int((res.all_grasps.metrics["accepted"] == 1).sum()) == 4  # the surplus is not marked accepted
    with pytest.raises(InputError):
        synthesize_rounds(box, 0, 3, 6, config=cfg, model=model)


def test_synthesize_rounds_gives_up_on_an_object_no_hand_holds(tmp_path):
    from graspkit.grasp.synth.api import synthesize_rounds

    wall = trimesh.creation.box((0.4, 0.4, 0.3))  # no chord a hand spans: every round validates nothing
    res = synthesize_rounds(wall, 1, 2, 50, config=SynthConfig(require_hold=False), cache_dir=str(tmp_path), patience=3)
    assert res.rounds == 3 and res.n_accepted == 0 and res.grasps is None


def test_from_below_marks_hands_under_the_lowest_share_of_the_height():
    from graspkit.grasp.types import from_below

    obj = np.array([[0, 0, 0.0], [0.05, 0.05, 0.20]])  # a 20 cm tall object standing on z = 0
    hands = np.zeros((4, 2, 3))
    hands[:, :, 2] = np.array([[-0.01], [0.02], [0.031], [0.15]])  # centroids below, in, just above the lowest 15 %, high
    assert from_below(hands, obj, "z").tolist() == [True, True, False, False]
    assert from_below(hands[:, :, [0, 2, 1]], obj[:, [0, 2, 1]], "y").tolist() == [True, True, False, False]


def test_synthesize_up_turns_down_grasps_from_below():
    box = trimesh.creation.box((0.05, 0.05, 0.12))
    box.apply_translation([0, 0, 0.06])  # standing on z = 0
    res = synthesize(box, 6, seed=1, config=SynthConfig(up="z", require_hold=False))
    every = res.all_grasps
    from graspkit.grasp.types import from_below

    model = HandModel(dtype=torch.float64)
    p = torch.as_tensor(every.params)
    with torch.no_grad():
        hv = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61]).vertices.numpy()
    low = from_below(hv, np.asarray(box.vertices), "z")
    assert res.reject_reasons["from_below"] == int(low.sum()) >= 1  # seed 1 places one of six under the box
    assert not (every.metrics["accepted"][low] == 1).any()


def test_a_wide_box_synthesis_validates_with_the_thumb_abducted(tmp_path):
    """An 11 x 12 x 16 cm box is narrower than no chord but the widest tier of spans: the thumb swung open and
    abducted to the joints' limits (PlaceConfig.wide_thumb_spread_deg) spans 12-14.6 cm within the anatomical limits,
    and grasps of it validate in the strict test, where without that tier no chord had a placement."""
    from graspkit.grasp.synth.placement import PlaceConfig, span_table, thumb_spread_pose
    from graspkit.hand.anatomy import pose_to_angles

    hand = HandModel(dtype=torch.float32)
    widest = span_table(hand, ("medium_wrap",), (0.0, 0.2), np.radians(-20), np.radians(-30))["medium_wrap"]["width"]
    usual = span_table(hand, ("medium_wrap",), (0.0, 0.2), np.radians(-20))["medium_wrap"]["width"]
    assert widest[0] > 0.13 and widest[0] > usual[0] + 0.02, (widest, usual)
    pose = thumb_spread_pose(hand, "medium_wrap", np.radians(-30)).double()
    a = hand.asset
    assert float(limit_violation(pose[None], a.joint_frames, a.limits)) < 1e-8  # at the spread's limit, not past it
    assert np.degrees(float(pose_to_angles(pose[None], a.joint_frames)[0, 12, 1])) == pytest.approx(-30, abs=1e-3)
    box = trimesh.creation.box((0.11, 0.12, 0.16))
    res = synthesize(box, 24, seed=0, config=SynthConfig(), cache_dir=str(tmp_path))
    assert res.grasps is not None and len(res.grasps) >= 1
    assert all(res.grasps.metrics["holds[strict]"] == 1)
    none = synthesize(box, 24, seed=0, config=SynthConfig(place=PlaceConfig(wide_thumb_spread_deg=None)), cache_dir=str(tmp_path))
    assert none.grasps is None or len(none.grasps) < len(res.grasps)
