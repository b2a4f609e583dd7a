from __future__ import annotations

import numpy as np
import trimesh

from conftest import SAMPLES
from graspkit.samples import make_hand_proxy, make_mug, make_toy


def test_committed_samples_match_their_generator():
    for name, fn in (("mug.obj", make_mug), ("toy.obj", make_toy), ("hand_proxy.ply", make_hand_proxy)):
        committed = trimesh.load(SAMPLES / name, process=False)
        fresh = fn()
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
