from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from conftest import SAMPLES, run_cli
from scipy.spatial.transform import Rotation

from graspkit.deform.arap import deform_arap
from graspkit.deform.graph import GraphConfig, deform_graph
from graspkit.deform.targets import contact_targets


def test_deformation_graph_reproduces_a_rigid_motion():
    s = trimesh.creation.icosphere(3, 0.05)
    R, t = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix(), np.array([0.01, -0.02, 0.005])
    moved = s.vertices @ R.T + t
    idx = np.arange(0, len(s.vertices), 7)
    out = deform_graph(s.vertices, idx, moved[idx], GraphConfig(n_nodes=60, w_anchor=0.0, iterations=8))
    assert np.abs(out - moved).max() < 1e-6


def test_targets_lie_on_the_hand_and_arap_meets_them():
    toy = trimesh.load(SAMPLES / "toy.obj", process=False)
    hand = trimesh.load(SAMPLES / "hand.ply", process=False)
    ct = contact_targets(toy.vertices, toy.faces, hand.vertices, hand.faces)
    assert len(ct.indices) > 100
    dist = np.abs(trimesh.proximity.signed_distance(hand, ct.targets))
    assert np.percentile(dist, 95) < 1e-3  # the ray hits lie on the hand surface
    out = deform_arap(toy.vertices, toy.faces, ct.indices, ct.targets)
    assert np.abs(out[ct.indices] - ct.targets).max() < 1e-9
    far = np.linalg.norm(toy.vertices - ct.targets.mean(0), axis=1) > 0.15
    assert np.linalg.norm(out[far] - toy.vertices[far], axis=1).max() < 1e-3  # the far side stays put
    # the press pushes the belly in (towards +y, away from the hand), by up to the contact depth
    d = out[ct.indices] - toy.vertices[ct.indices]
    assert (d[:, 1] > 0).mean() > 0.9 and np.linalg.norm(d, axis=1).max() < 0.03


def test_deform_command_each_method(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    for method in ("fem", "graph", "arap"):
        res = run_cli(["deform", SAMPLES / "toy.obj", SAMPLES / "hand.ply", "--method", method, "-o", tmp_path / method, "--json", "-q"])
        assert res.exit_code == 0, (method, res.output[-3000:])  # once failed under a loaded full run, not alone: say why
        out = trimesh.load(tmp_path / method / "toy.deformed.obj", process=False)
        src = trimesh.load(SAMPLES / "toy.obj", process=False)
        assert out.vertices.shape == src.vertices.shape and np.array_equal(out.faces, src.faces)
        moved = np.linalg.norm(out.vertices - src.vertices, axis=1)
        assert 0.004 < moved.max() < 0.03, method
        if method == "fem":
            # the FEM's contact active set: this press used to leave 200 vertices deeper than 0.5 mm, the deepest 5 mm
            from graspkit.geometry.solid import Solid

            hand = trimesh.load(SAMPLES / "hand.ply", process=False)
            assert -Solid(hand.vertices, hand.faces).signed_distance(out.vertices).min() < 0.5e-3
    assert run_cli(["deform", SAMPLES / "toy.obj", "-o", tmp_path]).exit_code == 2


def test_deformation_metrics_on_known_cases():
    from graspkit.metrics.deformation import deformation_metrics

    toy = trimesh.load(SAMPLES / "toy.obj", process=False)
    hand = trimesh.load(SAMPLES / "hand.ply", process=False)
    none = deformation_metrics(toy.vertices, toy.faces, toy.vertices, hand.vertices, hand.faces, gt_v=toy.vertices)
    assert none["chamfer_noncontact_mm"] == 0.0 and none["gt_error_max_mm"] == 0.0
    assert none["penetration_max_mm"] > 5.0  # undeformed: the hand is 8-10 mm inside
    ct = contact_targets(toy.vertices, toy.faces, hand.vertices, hand.faces)
    pressed = toy.vertices.copy()
    pressed[ct.indices] = ct.targets
    m = deformation_metrics(toy.vertices, toy.faces, pressed, hand.vertices, hand.faces, gt_v=toy.vertices)
    assert m["contact_distance_mm"] < 0.5 and m["contact_ratio_pct"] == 100.0
    assert m["contact_distance_mm"] < none["contact_distance_mm"]
    assert m["chamfer_noncontact_mm"] == 0.0  # only contact vertices moved
    assert m["gt_error_max_mm"] > 5.0


def test_deform_takes_a_grasp_file_as_the_hand(tmp_path):
    args = ["deform", SAMPLES / "toy.obj"]
    assert run_cli([*args, SAMPLES / "hand_press.json", "--method", "arap", "-o", tmp_path / "g", "-q"]).exit_code == 0
    assert run_cli([*args, SAMPLES / "hand.ply", "--method", "arap", "-o", tmp_path / "m", "-q"]).exit_code == 0
    a = trimesh.load(tmp_path / "g" / "toy.deformed.obj", process=False).vertices
    b = trimesh.load(tmp_path / "m" / "toy.deformed.obj", process=False).vertices
    assert np.abs(a - b).max() < 1e-5  # hand.ply is the hand of hand_press.json (PLY float32 rounding)
    assert run_cli([*args, SAMPLES / "hand_press.json", "--grasp", "3", "-o", tmp_path / "x", "-q"]).exit_code == 1


def test_deform_material_option_is_validated_and_recorded(tmp_path, monkeypatch):
    import json

    from graspkit.samples import make_toy

    monkeypatch.setenv("GRASPKIT_CACHE_DIR", str(tmp_path / "cache"))
    make_toy(0.012).export(tmp_path / "toy.obj")  # the sample toy's shape, coarse: the FEM solve takes seconds
    args = ["deform", tmp_path / "toy.obj", SAMPLES / "hand.ply", "--method", "fem", "-o", tmp_path / "out"]
    assert run_cli([*args, "--material", "1,0.7"]).exit_code == 2
    assert run_cli([*args, "--material", "nonsense"]).exit_code == 2
    assert run_cli([*args, "--material", "20e3,0.45", "-q"]).exit_code == 0
    prov = json.loads((tmp_path / "out" / "toy.deformed.obj.prov.json").read_text())
    assert prov["config"]["method_options"]["poisson"] == 0.45 and prov["config"]["method_options"]["young"] == 20e3


def test_fem_contact_loop_stops_when_a_resolve_gets_no_closer():
    # the active-set loop re-solves unreached targets; once a re-solve leaves them as far as before (an element held
    # at the line search's volume floor), it stops instead of repeating identical solves
    from graspkit.deform.api import DeformConfig, _fem_active_set
    from graspkit.geometry.solid import Solid

    obj = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    hand = trimesh.creation.box((0.04, 0.04, 0.04))  # far from the object: nothing is inside it
    hand.apply_translation((0.0, 0.0, 0.2))
    v, f = np.asarray(obj.vertices), np.asarray(obj.faces)
    calls, left = [], [1.0, 1.0, 1.0, 1.0, 1.0]  # boundary_left_mm after each solve (1.5 before): progress once, then none
    info = {"boundary_left_mm": 1.5}

    def solve(idx, tgt):
        info["boundary_left_mm"] = left[len(calls)]
        calls.append(len(idx))
        return v.copy()

    idx, tgt = np.array([0, 1]), v[[0, 1]]
    _fem_active_set(v, f, v.copy(), idx, tgt, Solid(hand.vertices, hand.faces), hand.vertices, hand.faces, solve, info,
                    DeformConfig(method="fem"))
    assert len(calls) == 2 and info["contact_stalled"] and info["contact_rounds"] == 3
    calls.clear()
    left[:] = [0.0]  # reached at once and nothing inside: one solve, not stalled
    _fem_active_set(v, f, v.copy(), idx, tgt, Solid(hand.vertices, hand.faces), hand.vertices, hand.faces, solve, info,
                    DeformConfig(method="fem"))
    assert len(calls) == 1 and not info["contact_stalled"]


def test_an_unconverged_fem_press_names_each_failed_criterion():
    """fem_unconverged: a vertex left 2 mm inside the hand, targets missed by 2 mm and an inverted element are each
    named; a converged press gives none."""
    from graspkit.deform.api import DeformResult, fem_unconverged

    hand = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    inside = np.array([[0.0, 0.0, 0.008], [0.05, 0.0, 0.0]])  # 2 mm below the box's top face, and far outside
    bad = DeformResult(inside, 10, 2.0, 5.0, 0.1, {"min_j": -0.2})
    why = fem_unconverged(bad, hand.vertices, hand.faces)
    assert len(why) == 3 and "2.00 mm inside the hand" in why[0] and "missed by 2.00 mm" in why[1] and "inverted" in why[2]
    good = DeformResult(np.array([[0.05, 0.0, 0.0]]), 10, 0.1, 5.0, 0.1, {"min_j": 0.3})
    assert fem_unconverged(good, hand.vertices, hand.faces) == []


def test_deform_fails_an_unconverged_fem_press_unless_asked_to_write_it(tmp_path, monkeypatch):
    """The FEM's verdict decides the item: a press it did not converge (made so here) fails with the reason, or is
    written marked with --accept-unconverged. A 3 cm ball pressed 3 mm by a box, to keep the FEM small."""
    pytest.importorskip("tetgen")
    import graspkit.deform.api as api

    ball, box = tmp_path / "ball.obj", tmp_path / "box.ply"
    trimesh.creation.icosphere(2, 0.03).export(ball)
    trimesh.creation.box(extents=(0.02, 0.02, 0.02)).apply_translation([0, 0, 0.037]).export(box)
    monkeypatch.setattr(api, "fem_unconverged", lambda res, hv, hf: ["contact targets missed by 2.00 mm (at most 0.5)"])
    res = run_cli(["deform", ball, box, "--method", "fem", "-o", tmp_path / "a", "--json", "-q"])
    item = json.loads((tmp_path / "a" / "summary.json").read_text())["items"][0]
    assert res.exit_code == 1 and item["status"] == "failed" and "did not converge: contact targets missed" in item["message"], item
    res = run_cli(["deform", ball, box, "--method", "fem", "--accept-unconverged", "-o", tmp_path / "b", "-q"])
    item = json.loads((tmp_path / "b" / "summary.json").read_text())["items"][0]
    assert res.exit_code == 0 and "missed" in item["metrics"]["unconverged"] and (tmp_path / "b" / "ball.deformed.obj").is_file()
