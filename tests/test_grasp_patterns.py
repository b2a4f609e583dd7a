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
