"""graspkit.grasp.region and sample's --near/--region/--part/--approach: regions built from each kind of input, the
fit of a grasp to a region, and the sampler's grasps in the region the user gave (checked by exact distances)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import trimesh
from conftest import SAMPLES, YCB, requires_shared, run_cli

from graspkit.errors import InputError, ResultError
from graspkit.geometry.meshio import load_closed_mesh
from graspkit.geometry.solid import Solid
from graspkit.grasp.learned.config import SampleConfig
from graspkit.grasp.learned.sampler import sample_grasps
from graspkit.grasp.patterns import contact_points, palm_normals
from graspkit.grasp.region import approach_direction, approach_ok, index_region, near_region, parse_near, part_names, part_region, region_fit
from graspkit.hand import HandModel
from graspkit.metrics.simulate import ObjectDecomposition, strict_test

#: The sample mug's handle: faces whose centre is in this box (metres; the body is a cylinder of radius 4 cm).
HANDLE = (np.array([0.042, -0.016, 0.012]), np.array([0.076, 0.016, 0.088]))


@pytest.fixture(scope="module")
def mug():
    return load_closed_mesh(SAMPLES / "mug.obj").mesh


def _handle_faces(mesh) -> np.ndarray:
    c = np.asarray(mesh.triangles).mean(1)
    return np.flatnonzero(((c >= HANDLE[0]) & (c <= HANDLE[1])).all(1))


def _split_obj(mesh, faces: np.ndarray, path, scale: float = 1.0):
    """The mug as an OBJ with the given faces in group "handle" (with a material) and the rest in "body"."""
    lines = [f"v {x * scale:.9g} {y * scale:.9g} {z * scale:.9g}" for x, y, z in np.asarray(mesh.vertices)]
    on = np.zeros(len(mesh.faces), bool)
    on[faces] = True
    for name, sel in (("body", ~on), ("handle", on)):
        lines += [f"g {name}", f"usemtl {name}_mat"] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces)[sel]]
    path.write_text("\n".join(lines) + "\n")
    return path


def _hands(params):
    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        out = hand.pose_grasps(torch.as_tensor(params))
    return out.vertices.numpy(), out.keypoints.numpy(), np.asarray(hand.asset.weights)


def test_near_region_is_the_surface_within_the_radius(mug):
    reg = near_region(mug, [0.072, 0.0, 0.05], 0.02)  # the handle's outer side
    assert (np.linalg.norm(reg.points - [0.072, 0, 0.05], axis=1) <= 0.02 + 1e-9).all()
    assert reg.contains(np.array([[0.072, 0.0, 0.05], [-0.04, 0.0, 0.05]])).tolist() == [True, False]
    assert 0 < reg.area_m2 < np.pi * 0.02 ** 2 * 2
    with pytest.raises(InputError, match="no surface of the object lies within"):
        near_region(mug, [0.3, 0.3, 0.3], 0.05)
    assert parse_near("0.06,0,0.05")[1] == 0.03 and parse_near("0.06,0,0.05:0.01")[1] == 0.01
    for bad in ("0.06,0", "a,b,c", "0,0,0:-1", "0,0,0:nan"):
        with pytest.raises(InputError, match="--near"):
            parse_near(bad)


def test_index_and_part_regions_name_the_same_faces_in_file_order(mug, tmp_path):
    faces = _handle_faces(mug)
    obj = _split_obj(mug, faces, tmp_path / "mug_parts.obj", scale=100.0)  # centimetres: the region is scaled like the mesh
    by_part = part_region(obj, "HANDLE", 0.01)
    by_mat = part_region(obj, "handle_mat", 0.01)
    # the split file's faces are body first, then handle: its face indices of the handle are the last ones
    idx = tmp_path / "handle.faces.txt"
    idx.write_text("# the handle\n" + ",".join(str(i) for i in range(len(mug.faces) - len(faces), len(mug.faces))) + "\n")
    by_index = index_region(idx, obj, 0.01)
    verts = np.unique(np.asarray(mug.faces)[faces])
    np.save(tmp_path / "handle.npy", verts)
    by_verts = index_region(tmp_path / "handle.npy", obj, 0.01)
    for reg in (by_part, by_mat, by_index, by_verts):
        assert reg.contains(np.array([[0.072, 0.0, 0.05]]))[0]  # on the handle, metres
        assert not reg.contains(np.array([[-0.04, 0.0, 0.05], [0.0, 0.04, 0.05]])).any()  # on the body
        assert reg.area_m2 == pytest.approx(by_part.area_m2, rel=0.35)
    assert {"body", "handle", "handle_mat"} <= set(part_names(obj))
    with pytest.raises(InputError, match="its parts are: .*handle"):
        part_region(obj, "spout", 0.01)
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 x\n")
    with pytest.raises(InputError, match="'x' is not an index"):
        index_region(bad, obj, 0.01)
    bad.write_text(f"{10 ** 6}\n")
    with pytest.raises(InputError, match="past the"):
        index_region(bad, obj, 0.01)


def test_part_region_of_a_glb_node_in_its_scene_frame(mug, tmp_path):
    faces = _handle_faces(mug)
    rest = np.setdiff1d(np.arange(len(mug.faces)), faces)
    scene = trimesh.Scene()
    shift = np.eye(4)
    shift[:3, 3] = [0.0, 0.0, 0.1]  # both parts moved up 10 cm by their nodes
    scene.add_geometry(mug.submesh([rest], append=True), node_name="body", geom_name="body", transform=shift)
    scene.add_geometry(mug.submesh([faces], append=True), node_name="handle", geom_name="handle_mesh", transform=shift)
    path = tmp_path / "mug.glb"
    scene.export(path)
    for name in ("handle", "handle_mesh"):
        reg = part_region(path, name, 1.0)
        assert reg.contains(np.array([[0.072, 0.0, 0.15]]))[0] and not reg.contains(np.array([[0.072, 0.0, 0.05]]))[0]


def test_region_fit_needs_thumb_finger_and_most_contacts(mug):
    hv, _, w = _hands(np.zeros((1, 61)))
    touch = np.ones(hv.shape[:2], bool)
    everywhere = near_region(mug, [0, 0, 0.05], 1.0)
    everywhere.points = hv[0]  # every hand vertex on the "region"
    f = region_fit(hv, touch, w, everywhere)
    assert f.ok.all() and f.share[0] == pytest.approx(1.0)
    from graspkit.hand.asset import FINGER_JOINTS

    link = w.argmax(1)
    thumbless = everywhere.__class__(hv[0][~np.isin(link, FINGER_JOINTS["thumb"])], 1e-6, "no thumb", 1.0)
    f = region_fit(hv, touch, w, thumbless)
    assert not f.thumb[0] and f.finger[0] and not f.ok[0] and f.share[0] > 0.8


def test_sampled_grasps_hold_the_handle_they_were_asked_for(mug):
    reg = near_region(mug, [0.062, 0.0, 0.048], 0.03)
    # one round of the hold test at a seed where fewer than 6 of its ranked grasps in the region hold (all of them
    # tested): those that held first, then those that dropped
    res = sample_grasps(mug, SampleConfig(n=6, seed=1, region_hold_rounds=1), region=reg)
    g, counts = res.grasps, res.model["hold_test"]
    k = counts["held"]
    assert len(g) == 6 and g.metrics["in_region"].all() and counts["rounds"] == 1 and 0 < k < 6
    assert g.metrics["holds[strict]"].tolist() == [1] * k + [0] * (6 - k)
    dec = ObjectDecomposition(np.asarray(mug.vertices), np.asarray(mug.faces))
    hv64, _, _ = _hands(g.params)
    faces = HandModel(dtype=torch.float64).faces.numpy()
    # real pybullet: the full test for those that held, the test stopping early (the sampler's) for the others
    assert [strict_test(v, faces, dec, stop_early=i >= k).holds for i, v in enumerate(hv64)] == [True] * k + [False] * (6 - k)
    hv, _, w = _hands(g.params)
    f = region_fit(hv, contact_points(hv, Solid(np.asarray(mug.vertices), np.asarray(mug.faces))), w, reg)  # exact distances
    assert f.ok.mean() >= 5 / 6 and (f.thumb & f.finger).all()
    body = near_region(mug, [-0.04, 0.0, 0.048], 0.02)  # the far side of the body
    assert region_fit(hv, contact_points(hv, Solid(np.asarray(mug.vertices), np.asarray(mug.faces))), w, body).share.max() < 0.2
    with pytest.raises(InputError, match="refined grasps only"):
        sample_grasps(mug, SampleConfig(n=2, refine=False), region=reg)
    plain = sample_grasps(mug, SampleConfig(n=3, seed=1, region_hold_rounds=0), region=reg).grasps  # the ranking alone
    assert "holds[strict]" not in plain.metrics and plain.metrics["in_region"].sum() >= 2


def test_left_hands_in_a_region_hold_as_their_mirror_images_did(mug):
    # the left hands are tested as themselves on the mug (a mirrored mug's convex decomposition differs)
    reg = near_region(mug, [0.062, 0.0, 0.048], 0.03)
    g = sample_grasps(mug, SampleConfig(n=3, seed=0, side="left", region_hold_rounds=1), region=reg).grasps
    held = g.metrics["holds[strict]"]
    assert g.hand_model["side"] == "left" and held[0] == 1 and np.isin(held, [0, 1]).all()
    hand = HandModel(side="left", dtype=torch.float64)
    with torch.no_grad():
        hv = hand.pose_grasps(torch.as_tensor(g.params)).vertices.numpy()
    dec = ObjectDecomposition(np.asarray(mug.vertices), np.asarray(mug.faces))
    # those that held hold in the full test; those dropped were dropped by the test stopping early (a displacement past
    # 2 cm at a check ends it, where the full second can end back under 2 cm)
    assert [strict_test(v, hand.faces.numpy(), dec, stop_early=h == 0).holds for v, h in zip(hv, held)] == (held == 1).tolist()
    solid = Solid(np.asarray(mug.vertices), np.asarray(mug.faces))
    assert region_fit(hv, contact_points(hv, solid), np.asarray(hand.asset.weights), reg).ok.all()


def test_approach_keeps_palms_within_the_cone(mug):
    d, side = approach_direction("top", "z")
    assert d.tolist() == [0, 0, -1] and not side
    assert approach_direction("1,1,0")[0] == pytest.approx([2 ** -0.5, 2 ** -0.5, 0])
    assert approach_ok(np.array([[0, 0, -1.0], [1, 0, 0], [0, 0.6, -0.8]]), "top", "z").tolist() == [True, False, True]
    assert approach_ok(np.array([[0, 0, -1.0], [1, 0, 0]]), "side", "z").tolist() == [False, True]
    with pytest.raises(InputError, match="--approach"):
        approach_direction("sideways")
    for way, up in (("top", "z"), ("+x", "none")):
        g = sample_grasps(mug, SampleConfig(n=5, seed=1, approach=way, up=up)).grasps
        _, kp, _ = _hands(g.params)
        assert len(g) == 5 and approach_ok(palm_normals(kp), way, up).all()
    left = sample_grasps(mug, SampleConfig(n=3, seed=1, approach="+x", side="left")).grasps
    hand = HandModel(side="left", dtype=torch.float64)
    with torch.no_grad():
        kp = hand.pose_grasps(torch.as_tensor(left.params)).keypoints.numpy()
    assert approach_ok(palm_normals(kp, "left"), "+x").all()


def test_a_type_that_cannot_fit_is_refused_with_the_reason():
    with pytest.raises(ResultError, match="tripod.*narrowest side is 20.0 cm"):
        sample_grasps(trimesh.creation.box([0.2, 0.2, 0.2]), SampleConfig(n=2, grasp_type="tripod"))


def test_cli_near_writes_grasps_in_the_region_and_refuses_bad_requests(tmp_path):
    out = tmp_path / "o"
    res = run_cli(["sample", SAMPLES / "mug.obj", "-n", "3", "--near", "0.062,0,0.048:0.03", "--max-rounds", "1", "-o", out, "-q"])
    assert res.exit_code == 0, res.output
    g = json.loads((out / "mug.grasps.json").read_text())
    assert sum(r["metrics"]["in_region"] for r in g["grasps"]) >= 2
    summary = json.loads((out / "summary.json").read_text())["items"][0]["metrics"]
    assert summary["held"] == sum(r["metrics"]["holds[strict]"] == 1 for r in g["grasps"]) and summary["rounds"] == 1
    prov = json.loads((out / "mug.grasps.json.prov.json").read_text())
    assert prov["region"]["label"].startswith("--near 0.062,0,0.048:0.03")
    for args, msg in ((["--near", "1,2"], "--near"), (["--near", "0,0,0", "--part", "handle"], "give one region"),
                      (["--approach", "up-ish"], "--approach"), (["--near", "0,0,0", "--no-refine"], "drop --no-refine"),
                      (["--region", tmp_path / "none.txt"], "no such file"), (["--near", "0,0,0", "--method", "close"], "learned"),
                      (["--validate", "--max-rounds", "0"], "--max-rounds 0")):
        r = run_cli(["sample", SAMPLES / "mug.obj", *args, "-o", tmp_path / "x"])
        assert r.exit_code == 2 and msg in r.output, (args, r.output)
    r = run_cli(["sample", SAMPLES / "mug.obj", "--near", "0.5,0.5,0.5:0.01", "-o", tmp_path / "y", "-q"])
    assert r.exit_code != 0 and "no surface of the object" in r.output
    r = run_cli(["sample", SAMPLES / "mug.obj", "--part", "handle", "-o", tmp_path / "z", "-q"])
    assert r.exit_code != 0 and "has no part of that name" in r.output


BAD_REGION_FILES = {
    "empty.txt": (b"", "holds no index"), "words.txt": (b"handle please\n", "'handle' is not an index"),
    "floats.txt": (b"1.5 2\n", "'1.5' is not an index"), "huge.txt": (b"99999999999999999999999\n", "too large to be an index"),
    "binary.txt": (bytes(range(256)) * 4, "is not an index"), "garbage.npy": (b"\x93NUMPY garbage", "not a readable .npy"),
    "x.csv": (b"1,2,3", "takes a .txt or .npy"), "noext": (b"1 2 3", "without an extension"),
}


@pytest.mark.parametrize("name", sorted(BAD_REGION_FILES))
def test_a_bad_region_file_is_refused_before_any_work(tmp_path, name):
    from graspkit.grasp.region import read_indices

    data, msg = BAD_REGION_FILES[name]
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(InputError, match=msg):
        read_indices(path)
    r = run_cli(["sample", SAMPLES / "mug.obj", "--region", path, "-o", tmp_path / "o", "-q"])
    assert r.exit_code == 2 and msg.split("'")[0] in r.output and "internal error" not in r.output, r.output


def test_npy_region_files_of_other_kinds(tmp_path, mug):
    from graspkit.grasp.region import read_indices

    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    np.save(tmp_path / "fracs.npy", np.array([1.5, 2.0]))
    np.save(tmp_path / "strings.npy", np.array(["a"]))
    for name, msg in (("objects.npy", "not a readable"), ("fracs.npy", "float64 values"), ("strings.npy", "<U1 values")):
        with pytest.raises(InputError, match=msg):
            read_indices(tmp_path / name)
    np.save(tmp_path / "whole.npy", np.array([[3.0, 4.0]]))  # whole numbers as floats, any shape: indices
    assert read_indices(tmp_path / "whole.npy").tolist() == [3, 4]
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\ng part\nf 1 2 9\n")
    from graspkit.errors import MeshError

    with pytest.raises(MeshError, match="corrupt"):
        part_region(bad, "part", 1.0)
    with pytest.raises(InputError, match="no named parts"):
        part_region(SAMPLES / "hand.ply", "palm", 1.0)


#: #43's region targets: (object, box lo, box hi), metres, the region the faces whose centre is inside the box; "broad:"
#: objects are built by graspkit.metrics.heldout (their handle annotation). The cases of benchmarks/bench_region.py.
HOLD_CASES = {"mug handle": ("mug", HANDLE[0], HANDLE[1]),
              "drill grip": ("powerdrill", np.array([-0.046, -0.024, 0.03]), np.array([0.036, 0.04, 0.13])),
              "hammer handle": ("broad:hammer", None, None)}


@pytest.mark.slow
@requires_shared()
@pytest.mark.parametrize("case", sorted(HOLD_CASES))
def test_twenty_grasps_in_a_handle_region_mostly_hold(case, tmp_path):
    """Of 20 default grasps in the region, >= 90 % in it (thumb, a finger, >= 80 % of contacts, exact distances) and
    >= 60 % holding in the full strict test (about 25-60 s a case)."""
    from graspkit.geometry.meshio import save_mesh
    from graspkit.metrics.heldout import broad_annotations, build_broad

    name, lo, hi = HOLD_CASES[case]
    if name.startswith("broad:"):
        mesh = build_broad(name[6:])
        lo, hi = (np.asarray(b) for b in broad_annotations(name[6:])["handle"])
    else:
        mesh = load_closed_mesh(SAMPLES / "mug.obj" if name == "mug" else YCB / f"{name}.obj").mesh
    centres = np.asarray(mesh.triangles).mean(1)
    np.save(tmp_path / "m.faces.npy", np.flatnonzero(((centres >= lo) & (centres <= hi)).all(1)))
    save_mesh(mesh, tmp_path / "m.obj")
    reg = index_region(tmp_path / "m.faces.npy", tmp_path / "m.obj", 1.0)
    g = sample_grasps(mesh, SampleConfig(n=20, seed=0), region=reg).grasps
    hv, _, w = _hands(g.params)
    solid = Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    assert len(g) == 20 and region_fit(hv, contact_points(hv, solid), w, reg).ok.mean() >= 0.9
    dec = ObjectDecomposition(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    faces = HandModel(dtype=torch.float64).faces.numpy()
    assert np.mean([strict_test(v, faces, dec).holds for v in hv]) >= 0.6
