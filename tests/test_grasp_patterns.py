"""Grasps a person would not make (graspkit.grasp.patterns), on objects of the broad set whose handle and open
top are known: hands placed by hand, each pattern shown and not shown."""

from __future__ import annotations

import numpy as np

from graspkit.grasp.patterns import palm_normals, unnatural_patterns
from graspkit.metrics.heldout import broad_annotations, build_broad


def _hand(centre, fingers, across, tips, touch):
    """(vertices (1, V, 3), keypoints (1, 21, 3)) of a schematic right hand: its palm at ``centre``, the fingers along
    ``fingers``, ``across`` from the little to the index MCP, fingertips at ``tips`` (5, 3); its vertices are
    ``touch`` (points it presses on) and the keypoints."""
    c, f, a = (np.asarray(v, dtype=np.float64) for v in (centre, fingers, across))
    kp = np.zeros((21, 3))
    kp[0] = c - 0.04 * f
    for k, s in zip((5, 9, 13, 17), (0.03, 0.01, -0.01, -0.03)):  # index, middle, ring, little MCPs
        kp[k] = c + 0.04 * f + s * a
    kp[[4, 8, 12, 16, 20]] = tips
    verts = np.concatenate([np.asarray(touch, dtype=np.float64).reshape(-1, 3), kp])
    return verts[None], kp[None]


def test_the_palm_normal_points_out_of_the_palm():
    _, kp = _hand([0, 0, 0], [1, 0, 0], [0, 1, 0], np.zeros((5, 3)), [[0, 0, 0]])
    assert np.allclose(palm_normals(kp), [[0, 0, -1]]) and np.allclose(palm_normals(kp, "left"), [[0, 0, 1]])


def test_a_claw_over_a_glass_rim_and_fingers_in_its_bowl_are_seen():
    glass, notes = build_broad("wine_glass"), broad_annotations("wine_glass")
    x, y, rim_z, r = notes["rim"]
    on_rim = [[x + r, y, rim_z - 0.002], [x - r, y, rim_z - 0.002]]
    in_bowl = np.tile([x, y, rim_z - 0.04], (5, 1))
    claw = _hand([x, y, rim_z + 0.03], [1, 0, 0], [0, 1, 0], in_bowl, on_rim)  # palm above, facing down into it
    found = unnatural_patterns(*claw, glass, notes)
    assert found["claw_over_rim"].all() and found["fingers_in_cavity"].all()
    side = _hand([x + 0.08, y, rim_z - 0.04], [0, 0, 1], [0, 1, 0], np.tile([x + r + 0.01, y, rim_z - 0.04], (5, 1)), on_rim[:1])
    found = unnatural_patterns(*side, glass, notes)  # from the side, the fingertips outside the bowl
    assert not found["claw_over_rim"].any() and not found["fingers_in_cavity"].any()
    # under the flared bowl, within the opening's radius and above its floor's height, yet outside: the ray up meets the bowl
    under = _hand([x + 0.06, y, rim_z - 0.09], [0, 0, 1], [0, 1, 0], np.tile([x + 0.025, y, rim_z - 0.09], (5, 1)), on_rim[:1])
    assert not unnatural_patterns(*under, glass, notes)["fingers_in_cavity"].any()


def test_a_hand_on_the_body_of_a_pan_is_off_its_handle():
    pan, notes = build_broad("saucepan"), broad_annotations("saucepan")
    lo, hi = notes["handle"]
    on_handle = np.linspace(lo, hi, 30)
    body = np.asarray(pan.vertices)[np.asarray(pan.vertices)[:, 0] < lo[0] - 0.03][:30]
    held = _hand((lo + hi) / 2 + [0, 0, 0.03], [1, 0, 0], [0, 1, 0], np.tile((lo + hi) / 2, (5, 1)), on_handle)
    wrong = _hand(body.mean(0) + [0, 0, 0.03], [1, 0, 0], [0, 1, 0], body[:5], body)
    assert not unnatural_patterns(*held, pan, notes)["off_handle"].any()
    assert unnatural_patterns(*wrong, pan, notes)["off_handle"].all()


def test_patterns_an_object_cannot_show_are_left_out():
    box = build_broad("gable_carton")
    verts, kp = _hand([0, 0, 0.2], [1, 0, 0], [0, 1, 0], np.zeros((5, 3)), [[0, 0, 0.12]])
    assert unnatural_patterns(verts, kp, box, broad_annotations("gable_carton")) == {}
    assert set(unnatural_patterns(verts, kp, box, {}, up="z")) == {"cupped_base"}


def test_the_shape_alone_finds_a_claw_and_fingers_in_the_bowl_but_not_a_stem_or_handle_grasp():
    """``cavity_patterns`` needs no annotation and no up axis: the constructed claw over the glass is seen by both
    detectors; a hand round the stem (inside the glass's convex hull, in open space) and one with its fingers through
    the sample mug's handle (inside the hull, in a loop rays leave along its axis) by neither."""
    import trimesh

    from graspkit.geometry.sdf import SDFGrid
    from graspkit.grasp.learned.rank import hull_planes
    from graspkit.grasp.patterns import cavity_patterns

    def grid(m):  # the sampler's: 64 nodes a side over the box plus 5 cm, exact within 2 cm of the surface
        return SDFGrid.from_mesh(np.asarray(m.vertices), np.asarray(m.faces), 64, 0.05, band_m=0.02)

    glass, notes = build_broad("wine_glass"), broad_annotations("wine_glass")
    x, y, rim_z, r = notes["rim"]
    solid, planes = grid(glass), hull_planes(np.asarray(glass.vertices))
    in_bowl = np.tile([x, y, rim_z - 0.04], (5, 1))
    _, claw = _hand([x, y, rim_z + 0.03], [1, 0, 0], [0, 1, 0], in_bowl, [[x + r, y, rim_z]])
    found = cavity_patterns(claw, solid, planes)
    assert found["fingers_in_cavity"].all() and found["palm_into_opening"].all()
    stem_z = float(glass.bounds[0][2]) + 0.04  # the stem, below the bowl
    _, stem = _hand([x + 0.025, y, stem_z], [0, 0, 1], [0, -1, 0], np.tile([x - 0.012, y, stem_z], (5, 1)), [[x, y, stem_z]])
    found = cavity_patterns(stem, solid, planes)
    assert not found["fingers_in_cavity"].any() and not found["palm_into_opening"].any()
    from conftest import SAMPLES

    mug = trimesh.load(SAMPLES / "mug.obj", process=False)
    msolid, mplanes = grid(mug), hull_planes(np.asarray(mug.vertices))
    through = np.tile([0.056, 0.0, 0.05], (5, 1))  # in the handle's loop
    _, handle = _hand([0.09, 0.0, 0.05], [0, 0, 1], [0, -1, 0], through, [[0.072, 0, 0.05]])
    assert np.allclose(palm_normals(handle), [[-1, 0, 0]])  # facing the mug through its handle
    found = cavity_patterns(handle, msolid, mplanes)
    assert not found["fingers_in_cavity"].any() and not found["palm_into_opening"].any()
    inside_mug = np.tile([0.0, 0.0, 0.05], (5, 1))
    _, dip = _hand([0.0, 0.0, 0.125], [1, 0, 0], [0, 1, 0], inside_mug, [[0.04, 0, 0.095]])
    assert cavity_patterns(dip, msolid, mplanes)["fingers_in_cavity"].all()


def test_the_sampler_ranks_claws_and_fingers_in_the_cup_last():
    """On the sample mug (a cup with a handle), ``demote_cavity`` puts the grasps ``cavity_patterns`` flags after the
    others, and fewer of the returned grasps have fingers in the cup or the palm over its opening than without."""
    from conftest import SAMPLES

    from graspkit.geometry.meshio import load_closed_mesh
    from graspkit.grasp.learned.config import SampleConfig
    from graspkit.grasp.learned.sampler import sample_grasps

    mug = load_closed_mesh(SAMPLES / "mug.obj").mesh
    notes = {"rim": (0.0, 0.0, 0.095, 0.04), "cavity": (0.037, 0.006)}  # the sample mug's open top, for the annotated count
    counts = {}
    for demote in (True, False):
        g = sample_grasps(mug, SampleConfig(n=20, seed=0, demote_cavity=demote)).grasps
        import torch

        from graspkit.hand import HandModel

        out = HandModel(dtype=torch.float64).pose_grasps(torch.as_tensor(g.params))
        found = unnatural_patterns(out.vertices.numpy(), out.keypoints.numpy(), mug, notes)
        counts[demote] = int((found["claw_over_rim"] | found["fingers_in_cavity"]).sum())
        if demote:
            flags = g.metrics["cavity_or_opening"]
            assert (np.diff(flags) >= 0).all()  # flagged grasps only after the unflagged ones
    assert counts[True] < counts[False], counts
