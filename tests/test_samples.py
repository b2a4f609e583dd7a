from __future__ import annotations

import numpy as np
import trimesh
from conftest import SAMPLES

from graspkit.hand.params import GraspSet
from graspkit.samples import make_hand_press, make_mug, make_toy


def test_committed_samples_match_their_generator():
    grasps, hand = make_hand_press()
    for name, fresh in (("mug.obj", make_mug()), ("toy.obj", make_toy()), ("hand.ply", hand)):
        committed = trimesh.load(SAMPLES / name, process=False)
        assert committed.vertices.shape == fresh.vertices.shape, name
        assert np.allclose(committed.vertices, fresh.vertices, atol=1e-6), name  # OBJ text / PLY float32 rounding


def test_mug_geometry():
    mug = make_mug()
    assert mug.is_watertight and mug.volume > 0
    assert np.allclose(mug.bounds[:, 2], [0.0, 0.095], atol=1e-6)
    # a mug has one through-hole (the handle) and a cavity open at the top: genus 1
    assert mug.euler_number == 0
    # the cavity: the centre axis above the base is outside the solid
    assert not mug.contains([[0, 0, 0.05]])[0] and mug.contains([[0.038, 0, 0.05]])[0]


def test_toy_is_closed_and_plush_sized():
    toy = make_toy()
    assert toy.is_watertight and toy.is_winding_consistent and toy.volume > 0
    assert 5000 <= len(toy.vertices) <= 20000
    assert 0.2 < toy.extents.max() < 0.3
    assert toy.euler_number == 2  # one closed surface of genus 0


def test_sample_hand_presses_into_the_toy():
    from graspkit.geometry.contact import quantify_contact
    from graspkit.geometry.solid import vertex_normals

    grasps, hand = make_hand_press()
    assert np.allclose(GraspSet.load(SAMPLES / "hand_press.json").params, grasps.params)
    toy = make_toy()
    res = quantify_contact(toy.vertices, vertex_normals(toy.vertices, toy.faces), hand.vertices, hand.faces,
                           vertex_normals(hand.vertices, hand.faces))
    assert hand.is_watertight
    assert res.penetrated.sum() > 100
    # the palm sinks 8-10 mm into the belly: deep enough to deform, not through the toy
    assert 0.006 < np.percentile(res.depth[res.penetrated], 95) < 0.012


def test_to_manifold_accepts_closed_solids_and_refuses_open_ones():
    """manifold3d 4.x raises on a non-manifold mesh where 3.x flagged it; graspkit sees None either way."""
    from graspkit.geometry.solid import to_manifold
    from graspkit.metrics.penetration import exact_volume

    mug = make_mug()
    man = to_manifold(mug.vertices, mug.faces)
    assert man is not None and abs(man.volume() - mug.volume) < 1e-9
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)  # one side missing
    assert to_manifold(open_box.vertices, open_box.faces) is None
    assert exact_volume(open_box.vertices, open_box.faces, box.vertices, box.faces) is None
    shifted = box.vertices + [0.01, 0.0, 0.0]  # two 2 cm cubes overlapping by half: 4 cm^3
    assert abs(exact_volume(shifted, box.faces, box.vertices, box.faces) - 4.0) < 1e-4
