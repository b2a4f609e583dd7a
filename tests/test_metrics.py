"""Evaluation metrics against analytic cases (issue: graspkit eval)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspkit.hand import HandModel
from graspkit.metrics.diversity import canonical_keypoints_cm, kmeans_diversity
from graspkit.metrics.penetration import DVQ_GRID_RES_M, GTTA_PITCH_M, contact_flags, penetration
from graspkit.metrics.simulate import GRAVITY_MS2, GTTA_STEPS, TIME_STEP_S, ObjectDecomposition, gtta_displacement, kick_displacement


def _sphere(r, c=(0, 0, 0), sub=5):
    s = trimesh.creation.icosphere(sub, r)
    s.apply_translation(c)
    return s


def test_far_hand_zero_volume_no_contact_free_fall(tmp_path):
    box = trimesh.creation.box((0.06, 0.06, 0.04))
    hand = _sphere(0.02, (0.5, 0, 0), 3)
    for proto in ("exact", "dvq", "gtta"):
        r = penetration(hand.vertices, hand.faces, box.vertices, box.faces, proto)
        assert r.volume_cm3 == 0.0 and r.depth_cm == 0.0, proto
    flags = contact_flags(hand.vertices, box.vertices, box.faces, 0.0)
    assert flags == {"gtta": False, "halo": False, "dvq": False}
    d = gtta_displacement(hand.vertices, hand.faces, ObjectDecomposition(box.vertices, box.faces, tmp_path))
    t = GTTA_STEPS * TIME_STEP_S
    assert d == pytest.approx(0.5 * GRAVITY_MS2 * t**2, abs=0.005)  # 10.4 cm within a few mm (semi-implicit Euler: 10.7)


def test_kick_of_a_free_object_is_its_free_fall(tmp_path):
    """No hand within reach: after n steps of semi-implicit Euler the object has fallen g dt^2 n (n + 1) / 2
    (pybullet's default damping takes off well under 1 %)."""
    box = trimesh.creation.box((0.06, 0.06, 0.04))
    hand = _sphere(0.02, (0.5, 0, 0), 3)
    dec = ObjectDecomposition(box.vertices, box.faces, tmp_path)
    for n in (12, 24):
        assert kick_displacement(hand.vertices, hand.faces, dec, n) == pytest.approx(GRAVITY_MS2 * TIME_STEP_S**2 * n * (n + 1) / 2, rel=0.01)


def test_cube_inside_sphere_volumes():
    a = 0.04
    cube = trimesh.creation.box((a, a, a))
    hand = _sphere(0.05)
    exact = penetration(hand.vertices, hand.faces, cube.vertices, cube.faces, "exact").volume_cm3
    assert exact == pytest.approx(a**3 * 1e6, rel=0.01)
    # dvq (as the peers code it) returns 0 when no hand vertex is inside the object, even though the object sits
    # wholly inside the hand: reproduced on purpose, listed in docs/metrics.md
    assert penetration(hand.vertices, hand.faces, cube.vertices, cube.faces, "dvq").volume_cm3 == 0.0
    # the other way round (the cube is the hand, inside a sphere object) dvq measures it, within one grid cell layer
    ball = _sphere(0.05)
    dvq = penetration(cube.vertices, cube.faces, ball.vertices, ball.faces, "dvq").volume_cm3
    area_res = 6 * a * a * DVQ_GRID_RES_M * 1e6
    assert abs(dvq - a**3 * 1e6) <= area_res
    assert penetration(cube.vertices, cube.faces, ball.vertices, ball.faces, "exact").volume_cm3 == pytest.approx(a**3 * 1e6, rel=0.01)
    # ... and gtta sees nothing there: no surface voxel of the sphere lies inside the cube (surface-shell counting)
    assert penetration(cube.vertices, cube.faces, ball.vertices, ball.faces, "gtta").volume_cm3 == 0.0
    # gtta counts the cube's 5 mm surface voxels whose centres lie in the hand: here all of them
    centres = cube.voxelized(GTTA_PITCH_M).points
    inside = np.linalg.norm(centres, axis=1) < 0.05
    gtta = penetration(hand.vertices, hand.faces, cube.vertices, cube.faces, "gtta").volume_cm3
    assert gtta == pytest.approx(inside.sum() * GTTA_PITCH_M**3 * 1e6)


def test_sphere_overlapping_sphere_volumes():
    r, d = 0.03, 0.04
    hand, obj = _sphere(r), _sphere(r, (d, 0, 0))
    h = r - d / 2
    lens_cm3 = 2 * np.pi * h**2 * (3 * r - h) / 3 * 1e6
    exact = penetration(hand.vertices, hand.faces, obj.vertices, obj.faces, "exact")
    assert exact.volume_cm3 == pytest.approx(lens_cm3, rel=0.01)
    assert exact.depth_cm == pytest.approx((2 * r - d) * 100, abs=0.02)  # the hand vertex deepest inside
    dvq = penetration(hand.vertices, hand.faces, obj.vertices, obj.faces, "dvq").volume_cm3
    lens_area = 2 * (2 * np.pi * r * h)  # the two spherical caps
    assert abs(dvq - lens_cm3) <= lens_area * DVQ_GRID_RES_M * 1e6
    centres = obj.voxelized(GTTA_PITCH_M).points
    n_analytic = (np.linalg.norm(centres, axis=1) < r).sum()
    gtta = penetration(hand.vertices, hand.faces, obj.vertices, obj.faces, "gtta").volume_cm3
    assert abs(gtta / (GTTA_PITCH_M**3 * 1e6) - n_analytic) <= 0.02 * n_analytic + 1  # icosphere facets vs the true sphere


def test_non_watertight_object_falls_back_to_grid():
    r, d = 0.03, 0.04
    hand, obj = _sphere(r), _sphere(r, (d, 0, 0))
    res = penetration(hand.vertices, hand.faces, obj.vertices, obj.faces, "exact", obj_watertight=False)
    assert res.protocol == "exact-fallback-grid" and res.volume_cm3 > 0


def test_contact_definitions_differ_for_a_touching_hand():
    box = trimesh.creation.box((0.06, 0.06, 0.04))
    hand = _sphere(0.02, (0, 0, 0.02 + 0.02 + 0.003))  # 3 mm above the top face
    flags = contact_flags(hand.vertices, box.vertices, box.faces, 0.0)
    assert flags == {"gtta": True, "halo": False, "dvq": False}


def test_palm_resting_on_box_does_not_move(tmp_path):
    from graspkit.hand import HandModel

    m = HandModel(dtype=torch.float64)
    out = m(hand_pose=m.canonical_pose("flat")[None])
    hv = out.vertices[0].numpy()
    palm = m.asset.contact_prior[m.asset.parts[m.asset.contact_prior] == 0]
    c = hv[palm].mean(axis=0)
    half = 0.015
    foot = (np.abs(hv[:, 0] - c[0]) < half + 0.005) & (np.abs(hv[:, 1] - c[1]) < half + 0.005)
    top = hv[foot, 2].min()  # the palm's lowest point over the box: the box's top face touches it
    box = trimesh.creation.box((2 * half, 2 * half, 0.03))
    box.apply_translation([c[0], c[1], top - 0.015])
    d = gtta_displacement(hv, out.faces.numpy(), ObjectDecomposition(box.vertices, box.faces, tmp_path), gravity_dir=(0, 0, 1))
    assert d < 0.003  # vs 10.7 cm of free fall


def test_kmeans_diversity_entropy_and_size(rng):
    centres = rng.normal(size=(20, 8)) * 10
    X = np.repeat(centres, 10, axis=0) + rng.normal(size=(200, 8)) * 0.01
    d = kmeans_diversity(X, "test", seed=0)
    assert 2.8 < d.entropy <= np.log(20) + 1e-9  # natural log, at most ln 20
    assert kmeans_diversity(X, "test", seed=0).entropy == d.entropy  # seeded
    assert kmeans_diversity(X[:10], "test") is None  # fewer samples than clusters


def test_canonical_keypoints_are_rigid_invariant(rng):
    from scipy.spatial.transform import Rotation

    from graspkit.hand import HandModel

    m = HandModel(dtype=torch.float64)
    kp = m(hand_pose=torch.as_tensor(rng.normal(size=(3, 45)) * 0.2)).keypoints.numpy()
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    moved = kp @ R.T + rng.normal(size=3)
    a, b = canonical_keypoints_cm(kp), canonical_keypoints_cm(moved)
    assert np.allclose(a, b, atol=1e-8)
    assert np.allclose(a.reshape(3, 21, 3)[:, 0], 0) and np.allclose(a.reshape(3, 21, 3)[:, 9, [0, 2]], 0, atol=1e-8)


def test_strict_hand_is_split_so_every_side_gets_contacts(tmp_path):
    """Bullet keeps one 4-point contact manifold per pair of bodies. A cube caged by four plates 0.5 mm deep (one
    static mesh, as a hand is) gets 4 contact points in all and jitters; split into pieces (as ``strict`` simulates
    the hand) every plate holds it and it stays put under gravity from all six directions."""
    from graspkit.metrics.simulate import STRICT_DIRECTIONS, STRICT_HAND_PIECES, _simulate, hand_pieces, pieces_in_reach

    cube = trimesh.creation.box((0.05, 0.05, 0.05))
    plates = []
    for ax in (0, 1):
        for s in (-1, 1):
            e = [0.05, 0.05, 0.05]
            e[ax] = 0.01
            p = trimesh.creation.box(e)
            t = np.zeros(3)
            t[ax] = s * (0.03 - 0.0005)
            p.apply_translation(t)
            plates.append(p)
    cage = trimesh.util.concatenate(plates)
    pieces = hand_pieces(cage.faces, cage.vertices, STRICT_HAND_PIECES)
    assert sum(len(p) for p in pieces) == len(cage.faces)
    assert np.array_equal(np.sort(np.concatenate(pieces), axis=0), np.sort(cage.faces, axis=0))  # each face once
    dec = ObjectDecomposition(cube.vertices, cube.faces, tmp_path)
    near = pieces_in_reach(cage.faces, cage.vertices, dec)
    assert len(near) == len(pieces)  # every plate touches the cube: none is out of reach
    split = [_simulate(cage.vertices, cage.faces, dec, d, 0.8, 0.8, 240, None, near) for d in STRICT_DIRECTIONS.values()]
    whole = [_simulate(cage.vertices, cage.faces, dec, d, 0.8, 0.8, 240, None, None) for d in STRICT_DIRECTIONS.values()]
    assert max(split) < 0.003
    assert max(whole) > 2 * max(split)  # the single-body artifact the split removes


def test_strict_hand_is_sixteen_convex_links_partitioning_the_skin(tmp_path):
    """A hand of the model's topology is simulated as one convex solid per link, its vertices split by their largest
    skinning weight: 16 groups, every vertex in one; links far from the object are left out; another topology falls
    back to the mesh pieces."""
    from graspkit.hand import HandModel
    from graspkit.metrics.simulate import hand_link_groups, links_in_reach, strict_hand

    model = HandModel(dtype=torch.float64)
    hv = model().vertices[0].numpy()
    groups = hand_link_groups(len(hv))
    assert len(groups) == 16 and all(len(g) > 0 for g in groups)
    assert np.array_equal(np.sort(np.concatenate(groups)), np.arange(len(hv)))
    assert hand_link_groups(len(hv) + 1) is None
    tip = hv[groups[15]]  # the thumb's distal link (MANO order: thumb joints 13-15)
    near_tip = trimesh.creation.box((0.01, 0.01, 0.01))
    near_tip.apply_translation(tip.mean(axis=0) + [0.0, 0.0, 0.02])
    dec = ObjectDecomposition(near_tip.vertices, near_tip.faces, tmp_path)
    reach = links_in_reach(hv, dec)
    assert 1 <= len(reach) < 16 and any(np.array_equal(r, tip) for r in reach)
    assert "links" in strict_hand(hv, model().faces.numpy(), dec)
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    assert "pieces" in strict_hand(box.vertices, box.faces, dec)


def test_dvq_grid_is_the_release_float32_accumulation():
    from graspkit.metrics.penetration import release_grid

    lo, hi, res = np.array([-0.0125, 0.0031, 0.0095]), np.array([0.0125, 0.0113, 0.0125]), 0.001
    g = release_grid(lo, hi, res)
    for k in range(3):  # the release's loop: each coordinate is the previous one plus the float32 step
        n = int((hi[k] + res - (lo[k] - res)) / res) + 1
        x = [np.float32(lo[k] - res)]
        for _ in range(n - 1):
            x.append(np.float32(x[-1] + np.float32(res)))
        assert np.array_equal(np.unique(g[:, k]), np.unique(np.array(x, dtype=np.float32)))


def test_dvq_counts_grid_points_strictly_inside_both():
    from graspkit.metrics.penetration import release_grid, release_volume_cm3

    cube = trimesh.creation.box((0.025, 0.025, 0.025))
    slab = trimesh.creation.box((0.01, 0.01, 0.01))
    slab.apply_translation([0, 0, 0.0125 + 0.005 - 0.003])  # pressed 3 mm into the top face
    vol = release_volume_cm3(np.asarray(slab.vertices), np.asarray(slab.faces), np.asarray(cube.vertices), np.asarray(cube.faces))
    lo = np.maximum(slab.bounds[0], cube.bounds[0])
    hi = np.minimum(slab.bounds[1], cube.bounds[1])
    p = release_grid(lo, hi, 0.001).astype(np.float64)
    strictly = lambda b: ((p > b.bounds[0]) & (p < b.bounds[1])).all(1)  # noqa: E731 - analytic inside of an axis-aligned box
    assert vol == pytest.approx((strictly(slab) & strictly(cube)).sum() * 1e-3)
    near = lambda b: ((p > b.bounds[0] - 1e-7) & (p < b.bounds[1] + 1e-7)).all(1)  # noqa: E731 - on the faces too, to float32's drift
    assert vol < (near(slab) & near(cube)).sum() * 1e-3  # the points on (a float32 hair outside) the faces do not count


def test_dvq_follows_the_release_on_a_flat_hand_pressed_into_a_cube():
    """The release's rule on faces aligned with its grid: about half the true volume (docs/metrics.md)."""
    from graspkit.geometry.solid import Solid
    from graspkit.metrics.penetration import _grid_volume, penetration

    model = HandModel(dtype=torch.float64)
    out = model(hand_pose=torch.zeros(1, 45))
    hv, hf = out.vertices[0].numpy().copy(), out.faces.numpy()
    palm = model.asset.parts == 0
    hv -= [hv[palm, 0].mean(), hv[palm, 1].mean(), 0]
    foot = (np.abs(hv[:, 0]) < 0.0125) & (np.abs(hv[:, 1]) < 0.0125)
    hv[:, 2] += 0.0125 - 0.003 - hv[foot, 2].min()  # the palm 3 mm into the top of a 2.5 cm cube
    cube = trimesh.creation.box((0.025, 0.025, 0.025))
    cv, cf = np.asarray(cube.vertices), np.asarray(cube.faces)
    exact = penetration(hv, hf, cv, cf, "exact").volume_cm3
    dvq = penetration(hv, hf, cv, cf, "dvq").volume_cm3
    parity = _grid_volume(Solid(hv, hf), Solid(cv, cf), 0.001)  # graspkit's ray-parity grid counts the face planes
    assert 0.35 * exact < dvq < 0.7 * exact < exact < parity


def test_pybullet_import_prints_no_banner():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", "from graspkit.metrics.simulate import _pybullet; print(_pybullet().__name__)"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "pybullet" and "build time" not in r.stderr
