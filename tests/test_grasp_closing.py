from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspkit.geometry.sdf import SDFGrid
from graspkit.geometry.solid import Solid
from graspkit.grasp.closing import THUMB_CMC, CloseConfig, Closer, angles_to_hand_pose, bent_angles
from graspkit.grasp.synth.placement import PlaceConfig, antipodal_placements, opposed_chords, span_table
from graspkit.hand import HandModel
from graspkit.hand.anatomy import limit_violation, pose_to_angles


@pytest.fixture(scope="module")
def model():
    return HandModel(dtype=torch.float64)


def test_span_opens_as_the_fingers_unbend(model):
    table = span_table(model, ("precision", "medium_wrap"), (0.0, 0.5, 1.0))
    for t in table.values():
        assert t["width"][0] > t["width"][2]  # flat fingers span wider than the canonical pose
        assert np.allclose(np.linalg.norm(t["axis"], axis=1), 1.0)


def test_an_open_thumb_swings_out_at_fraction_0_and_back_at_1(model):
    frames = model.asset.joint_frames
    pose = model.canonical_pose("large_diameter").to(torch.float64)[None].expand(2, 45)
    own = pose_to_angles(pose, frames)[0, THUMB_CMC, 2]
    ang = bent_angles(pose, torch.tensor([[0.0], [1.0]], dtype=torch.float64), frames, np.radians(-20.0))
    assert abs(float(ang[0, THUMB_CMC, 2]) - np.radians(-20.0)) < 1e-9 and abs(float(ang[1, THUMB_CMC, 2] - own)) < 1e-9
    assert abs(float(ang[0, THUMB_CMC + 1, 2])) < 1e-9  # the thumb's other joints are flat like the fingers
    # the extended thumb widens the open hand's span (about 10 cm to 12-13 cm for this hand)
    flat = span_table(model, ("large_diameter",), (0.0,))["large_diameter"]["width"][0]
    wide = span_table(model, ("large_diameter",), (0.0,), np.radians(-20.0))["large_diameter"]["width"][0]
    assert wide > flat + 0.015


def test_opposed_chords_are_opposed_and_end_on_the_surface():
    box = trimesh.creation.box((0.04, 0.06, 0.10))
    cfg = PlaceConfig(antipodal_deg=15.0, antipodal_deg_power=15.0)
    ends, length, angle = opposed_chords(box, 400, np.random.default_rng(0), cfg)
    assert (angle <= 15.0).all()
    assert len(ends) > 20
    d = (ends[:, 1] - ends[:, 0]) / length[:, None]
    cos = np.cos(np.radians(15.0)) - 1e-6
    _, _, tri_a = trimesh.proximity.closest_point(box, ends[:, 0])
    _, _, tri_b = trimesh.proximity.closest_point(box, ends[:, 1])
    na, nb = box.face_normals[tri_a], box.face_normals[tri_b]
    assert ((-na * d).sum(1) >= cos).all() and ((nb * d).sum(1) >= cos).all()  # both inward normals along the chord
    assert np.abs(Solid(box.vertices, box.faces).signed_distance(ends.reshape(-1, 3))).max() < 1e-4
    # on a box, opposed chords run between opposite faces: no shorter than the thinnest side, no longer than the
    # longest side tilted by 15 degrees
    assert length.min() >= 0.04 - 1e-6 and length.max() <= 0.10 / np.cos(np.radians(15)) + 1e-6


@pytest.mark.parametrize("graded", [False, True, "lever"], ids=["fixed", "graded", "lever"])
def test_closing_stops_each_finger_at_the_surface(model, graded):
    """After approach and closing, touching links press in by about the squeeze, no deeper than the squeeze plus
    one closing step's travel, the thumb touches, and the pose stays inside the joint limits; also with the learned
    sampler's graded steps, traced approach and banded SDF grid, and with steps bounded by the fingers' levers."""
    rng = np.random.default_rng(0)
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=48)
    sdf = SDFGrid.from_mesh(cyl.vertices, cyl.faces, 64, 0.05, dtype=torch.float64, band_m=0.02 if graded else None)
    cfg = (CloseConfig(squeeze_mm=1.0, graded=True, fast_factor=16, fast_clearance_mm=24.0, lever_steps=graded == "lever") if graded
           else CloseConfig(squeeze_mm=1.0))
    closer = Closer(model, cfg)
    pre, _ = antipodal_placements(cyl, sdf, closer, 8, rng, ("precision", "medium_wrap", "power_sphere"))
    assert len(pre) >= 4
    params, facts = closer.close(sdf, pre.params, pre.grasp_type)
    p = torch.as_tensor(params)
    with torch.no_grad():
        out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
    solid = Solid(cyl.vertices, cyl.faces)
    thumb_touches = 0
    for b in range(len(params)):
        depth_mm = -solid.signed_distance(out.vertices[b].numpy()).min() * 1000
        assert depth_mm < 3.0  # squeeze 1 mm + under 1 mm of closing step + the grid's interpolation error
        thumb_touches += bool(facts["touching"][b, 13:].any())
    assert thumb_touches >= len(params) - 1
    assert float(limit_violation(p[:, 13:58], model.asset.joint_frames, model.asset.limits).max()) < 1e-6
    # the fingers did close: every hand bends more than its open pre-shape
    bend_after = pose_to_angles(p[:, 13:58], model.asset.joint_frames)[..., 2].sum(-1)
    bend_pre = (pose_to_angles(torch.as_tensor(pre.params[:, 13:58]), model.asset.joint_frames)[..., 2] * closer.fractions(pre.grasp_type)).sum(-1)
    assert (bend_after > bend_pre + 0.3).all()


def test_a_joints_lever_bounds_how_far_its_rotation_moves_its_fingers_points(model):
    """``Closer.levers``: turning one joint by a small angle, in random poses of random hands, moves no point of its
    link or a distal link of its finger farther than the angle times the joint's lever, and the bound is not loose by
    more than the bones' bends can shorten a finger (the farthest point moves at least half of it)."""
    gen = torch.Generator().manual_seed(0)
    closer = Closer(model)
    B = 6
    betas = torch.randn(B, 10, generator=gen, dtype=torch.float64)
    lever = closer.levers(model.rest_shapes(betas, closer.ids))  # (B, 15) metres
    assert (lever > 0.015).all() and (lever < 0.15).all()
    frames = torch.as_tensor(np.asarray(model.asset.joint_frames)[1:], dtype=torch.float64)
    span, low = torch.tensor([0.2, 0.2, 1.2], dtype=torch.float64), torch.tensor([0.1, 0.1, 0.0], dtype=torch.float64)
    ang = torch.rand(B, 15, 3, generator=gen, dtype=torch.float64) * span - low  # (B, 15, 3) radians: bends of 0-1.2
    da = 0.01  # radians

    def points(a):
        with torch.no_grad():
            return model(hand_pose=angles_to_hand_pose(a, frames), betas=betas, vertex_ids=closer.ids).vertices  # (B, P, 3)

    x0 = points(ang)
    for j in range(15):
        a = ang.clone()
        a[:, j, 2] += da
        move = (points(a) - x0).norm(dim=-1)  # (B, P)
        distal = closer.stop_links[j][closer.link]  # (P,) points of joint j+1's link and the links distal to it
        worst = move[:, distal].amax(1)
        assert (worst <= lever[:, j] * da * (1 + 1e-6)).all(), j
        assert (worst >= 0.5 * lever[:, j] * da).all(), j


def test_surround_is_low_for_a_wrap_and_one_for_a_one_sided_or_distant_hand(model):
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=48)
    sdf = SDFGrid.from_mesh(cyl.vertices, cyl.faces, 64, 0.05, dtype=torch.float64)
    closer = Closer(model)
    pre, _ = antipodal_placements(cyl, sdf, closer, 8, np.random.default_rng(0), ("medium_wrap", "power_sphere"))
    closed, _ = closer.close(sdf, pre.params, pre.grasp_type)
    wraps = closer.surround(sdf, closed)
    # a flat open hand resting on the top of a wide slab: every point near the surface sees the normal +z
    slab = trimesh.creation.box((0.4, 0.4, 0.02))
    slab_sdf = SDFGrid.from_mesh(slab.vertices, slab.faces, 48, 0.05, dtype=torch.float64)
    flat = np.zeros((2, 61))
    with torch.no_grad():
        v = model(hand_pose=torch.zeros(1, 45, dtype=torch.float64)).vertices[0].numpy()
    flat[0, 58:61] = [0, 0, 0.01 + 0.002 - v[:, 2].min()]  # 2 mm above the slab: near, not inside
    flat[1, 58:61] = [0, 0, 0.5]  # far above: no point near
    one_sided = closer.surround(slab_sdf, flat)
    assert one_sided[0] > 0.95 and one_sided[1] == 1.0
    assert np.median(wraps) < 0.8 and (wraps < one_sided[0]).all()


def test_an_unknown_roll_choice_is_refused_where_the_config_is_made():
    from graspkit.errors import InputError

    with pytest.raises(InputError, match="roll_choice"):
        PlaceConfig(roll_choice="best")


def test_kick_needs_the_decomposition_and_picks_the_roll_that_moves_the_object_least(model, tmp_path):
    """``roll_choice="kick"`` simulates the best-surrounding closed rolls of each chord and keeps the one whose object
    moves least in the first steps; "wrap" keeps the best-surrounding one, which is among those simulated, so on the
    same chords (the same seed draws the same chords and rolls) kick's choices move the object no more than wrap's."""
    from graspkit.errors import InputError
    from graspkit.metrics.simulate import ObjectDecomposition, kick_displacement

    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=48)
    sdf = SDFGrid.from_mesh(cyl.vertices, cyl.faces, 64, 0.05, dtype=torch.float64)
    closer = Closer(model)
    types = ("medium_wrap", "power_sphere")
    with pytest.raises(InputError, match="decomposition"):
        antipodal_placements(cyl, sdf, closer, 4, np.random.default_rng(0), types, PlaceConfig(roll_choice="kick"))
    dec = ObjectDecomposition(cyl.vertices, cyl.faces, tmp_path)
    kicked = {}
    for choice in ("wrap", "kick"):
        pre, _ = antipodal_placements(cyl, sdf, closer, 6, np.random.default_rng(3), types, PlaceConfig(roll_choice=choice), dec)
        closed, _ = closer.close(sdf, pre.params, pre.grasp_type)
        with torch.no_grad():
            p = torch.as_tensor(closed)
            out = model(hand_pose=p[:, 13:58], betas=p[:, :10], global_orient=p[:, 10:13], transl=p[:, 58:61])
        kicked[choice] = np.array([kick_displacement(v.numpy(), out.faces.numpy(), dec) for v in out.vertices])
    assert len(kicked["kick"]) == len(kicked["wrap"]) > 0
    assert (kicked["kick"] <= kicked["wrap"] + 1e-9).all() and kicked["kick"].sum() < kicked["wrap"].sum()


def test_closing_again_gives_the_remembered_hands(model):
    """``Closer.close`` remembers the hands it closed on one SDF grid: asking again (in another batch, mixed with new
    hands) returns exactly what closing them alone gives, and a new grid forgets."""
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=48)
    sdf = SDFGrid.from_mesh(cyl.vertices, cyl.faces, 64, 0.05, dtype=torch.float64)
    pre, _ = antipodal_placements(cyl, sdf, Closer(model), 8, np.random.default_rng(5), ("medium_wrap", "power_sphere"))
    assert len(pre) >= 4
    closer = Closer(model)
    a, fa = closer.close(sdf, pre.params[:3], pre.grasp_type[:3])
    b, fb = closer.close(sdf, pre.params[::-1], pre.grasp_type[::-1])  # three remembered, the rest new, reversed
    fresh, ff = Closer(model).close(sdf, pre.params[::-1], pre.grasp_type[::-1])
    # equal to rounding: the skinning's GEMM may sum in an order that depends on how many hands a batch has
    assert np.allclose(b, fresh, rtol=0, atol=1e-9) and np.array_equal(fb["touching"], ff["touching"])
    assert np.allclose(fb["depth_mm"], ff["depth_mm"], rtol=0, atol=1e-6)
    assert np.array_equal(b[::-1][:3], a) and np.array_equal(fb["touching"][::-1][:3], fa["touching"])  # recalled: the same bits
    assert not np.array_equal(a[:, 13:58], pre.params[:3, 13:58])  # the fingers did close
    other = SDFGrid.from_mesh(cyl.vertices * 1.1, cyl.faces, 64, 0.05, dtype=torch.float64)
    c, _ = closer.close(other, pre.params[:3], pre.grasp_type[:3])
    assert not np.array_equal(c, a)  # another object: closed anew, not recalled


def test_placements_are_drawn_from_chords_with_room_for_the_palm(model):
    """On a wide flat box most opposed chords through its thickness leave the palm inside the box; drawing the wanted
    placements from the chords checked to have room finds many more than drawing first and dropping, and every
    placement's open pre-shape stays within the allowed depth."""
    box = trimesh.creation.box((0.16, 0.21, 0.072))
    sdf = SDFGrid.from_mesh(box.vertices, box.faces, 64, 0.05, dtype=torch.float64)
    closer = Closer(model)
    types = ("medium_wrap", "power_sphere")
    found = {}
    for k in (1, 8):
        cfg = PlaceConfig(chords_checked=k, roll_choice="penetration")
        pre, _ = antipodal_placements(box, sdf, closer, 12, np.random.default_rng(0), types, cfg)
        found[k] = len(pre)
        if len(pre):
            assert (closer.preshape_depth(sdf, pre.params, pre.grasp_type) <= cfg.max_preshape_depth_mm + 1e-9).all()
    assert found[8] >= 3 * max(found[1], 1) and found[8] <= 12


def test_an_object_without_opposed_chords_gives_no_placements(model):
    """A lone square sheet has no chord to span (every cast ray leaves it): an empty set, not a crash."""
    sheet = trimesh.Trimesh([[-0.04, -0.04, 0], [0.04, -0.04, 0], [0.04, 0.04, 0], [-0.04, 0.04, 0]], [[0, 1, 2], [0, 2, 3]])
    ends, length, _ = opposed_chords(sheet, 64, np.random.default_rng(0), PlaceConfig())
    assert len(length) == 0
    sdf = SDFGrid.from_mesh(sheet.vertices, sheet.faces, 16, 0.05, dtype=torch.float64)
    pre, widths = antipodal_placements(sheet, sdf, Closer(model), 4, np.random.default_rng(0), ("precision", "medium_wrap"))
    assert len(pre) == 0 and len(widths) == 0


def test_the_thumb_swings_open_only_for_chords_too_wide_for_the_hand(model):
    """A 10 cm can is wider than every power type's span with the thumb flat (8-9 cm): its placements come from
    chords only the swung-open thumb spans, and their pre-shapes start with the thumb at -20 degrees; a 5 cm
    cylinder's chords fit the flat thumb, and none of its hands opens the thumb."""
    closer = Closer(model)
    types = ("medium_wrap", "large_diameter", "power_sphere")
    wide_deg = PlaceConfig().wide_thumb_open_deg
    can = trimesh.creation.cylinder(radius=0.051, height=0.14, sections=64)
    sdf = SDFGrid.from_mesh(can.vertices, can.faces, 64, 0.05, dtype=torch.float64)
    flat, _ = antipodal_placements(can, sdf, closer, 8, np.random.default_rng(0), types, PlaceConfig(wide_thumb_open_deg=None))
    pre, widths = antipodal_placements(can, sdf, closer, 8, np.random.default_rng(0), types)
    assert len(pre) > len(flat)
    opened = pre.metrics["thumb_open_rad"] < 0
    assert opened.sum() >= len(pre) - len(flat)
    flat_span = max(span_table(model, types, PlaceConfig().fractions)[t]["width"].max() for t in types)
    assert (widths[opened] > flat_span).all()  # only chords the flat thumb cannot span
    assert np.allclose(pre.metrics["thumb_open_rad"][opened], np.radians(wide_deg))
    # the pre-shape's thumb CMC starts at the opening, and closing from there differs from closing with a flat thumb
    frames = model.asset.joint_frames
    i = int(np.flatnonzero(opened)[0])
    p = torch.as_tensor(pre.params[i:i + 1])
    shape = closer.preshape(p, pre.grasp_type[i:i + 1], pre.metrics["thumb_open_rad"][i:i + 1])
    assert abs(float(pose_to_angles(shape, frames)[0, THUMB_CMC, 2]) - np.radians(wide_deg)) < 1e-6
    a, _ = closer.close(sdf, pre.params[i:i + 1], pre.grasp_type[i:i + 1], pre.metrics["thumb_open_rad"][i:i + 1])
    b, _ = closer.close(sdf, pre.params[i:i + 1], pre.grasp_type[i:i + 1])  # remembered apart: another opening
    assert not np.allclose(a, b)
    thin = trimesh.creation.cylinder(radius=0.025, height=0.12, sections=48)
    sdf_thin = SDFGrid.from_mesh(thin.vertices, thin.faces, 64, 0.05, dtype=torch.float64)
    pre_thin, _ = antipodal_placements(thin, sdf_thin, closer, 8, np.random.default_rng(0), types)
    assert len(pre_thin) >= 4 and (pre_thin.metrics["thumb_open_rad"] == 0).all()


def test_finger_depth_is_link_depth_on_the_fingers_asked_for(model):
    """The closing loop's per-finger posing gives the deepest penetration of ``link_depth`` on the links of the
    fingers asked for, hand by hand (rows of a larger batch's rest shapes), and -inf on the palm and the others."""
    box = trimesh.creation.box((0.06, 0.05, 0.08))
    sdf = SDFGrid.from_mesh(box.vertices, box.faces, 48, 0.05, dtype=torch.float64)
    for stride in (1, 3):
        closer = Closer(model, CloseConfig(stride=stride))
        g = torch.Generator().manual_seed(stride)
        B = 6
        hp = torch.randn(B, 45, generator=g, dtype=torch.float64) * 0.4
        go = torch.randn(B, 3, generator=g, dtype=torch.float64)
        tr = torch.randn(B, 3, generator=g, dtype=torch.float64) * 0.03
        betas = torch.randn(B, 10, generator=g, dtype=torch.float64)
        ref, _ = closer.link_depth(sdf, hp, go, tr, betas)
        assert (ref[:, 1:] > -20.0).any()  # some links reach into the box or near it: the values are not all trivial
        rest = model.rest_shapes(betas, closer.ids)
        rows = torch.tensor([4, 1, 3])
        fingers = torch.rand(len(rows), 5, generator=g) < 0.5
        fingers[0] = True
        got = closer.finger_depth(sdf, hp[rows], go[rows], tr[rows], rest, fingers, rows)
        want_link = torch.cat([torch.zeros(len(rows), 1, dtype=torch.bool), fingers[:, closer.joint_finger]], dim=1)  # (3, 16)
        assert torch.allclose(got[want_link], ref[rows][want_link], atol=1e-9)
        assert torch.isinf(got[~want_link]).all() and (got[~want_link] < 0).all()


@pytest.mark.parametrize("thickness_mm,thin", [(2.3, True), (6.0, False)])
def test_fingers_stop_in_a_wall_thinner_than_the_squeeze_instead_of_closing_through_it(model, thickness_mm, thin):
    """A flat hand lowered onto a slab and closed: on a 2.3 mm slab (a coin's thickness; on the grid it reads at most
    0.34 mm deep, under the 0.75 mm squeeze) the fingers close through it without ``stop_on_exit`` and stop inside
    it with it; on a 6 mm slab both stop by the squeeze, at the same pose."""
    t = thickness_mm / 1000.0
    p = torch.zeros(1, 61, dtype=torch.float64)  # identity orientation: the palm faces -z
    with torch.no_grad():
        v = model.pose_grasps(p).vertices[0].numpy()
    centre = (v.min(0) + v.max(0)) / 2
    p[0, 58:61] = torch.as_tensor([-centre[0], -centre[1], t / 2 + 0.01 - v[:, 2].min()])  # 1 cm above the slab
    slab = trimesh.creation.box((0.25, 0.25, t))
    sdf = SDFGrid.from_mesh(slab.vertices, slab.faces, 64, 0.05, dtype=torch.float64, band_m=0.02)
    out = {}
    for exit_ in (False, True):
        closer = Closer(model, CloseConfig(squeeze_mm=0.75, graded=True, fast_factor=16, fast_clearance_mm=24.0, lever_steps=True,
                                           stop_on_exit=exit_))
        params, facts = closer.close(sdf, p.numpy(), ["precision"])
        with torch.no_grad():
            w = model.pose_grasps(params).vertices[0].numpy()
        out[exit_] = (params, facts["touching"][0].sum(), int((w[:, 2] < -t / 2).sum()))
    if thin:
        assert out[False][1] == 0  # the fingers went through and curled past it: nothing touches
        assert out[True][1] >= 3 and out[True][2] == 0  # three fingertips rest in the slab, no point beyond its far face
    else:
        assert np.allclose(out[False][0], out[True][0]) and out[True][1] >= 3
