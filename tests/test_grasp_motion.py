"""graspkit.grasp.motion and export --animate: the reach-and-close of a grasp (no frame deeper than the grasp, the
last frame the grasp), written as glTF animations (read back by the tests' own reader and the Khronos validator)
and USD time samples (read back and skinned by pxr), and imported by Blender as one action per grasp."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
import torch
from conftest import ROOT, SAMPLES, run_cli
from gltf_skin import accessor, read_glb

from graspkit.geometry.meshio import load_closed_mesh
from graspkit.geometry.solid import Solid
from graspkit.grasp.learned.config import SampleConfig
from graspkit.grasp.learned.sampler import sample_grasps
from graspkit.grasp.motion import MotionConfig, reach_and_close
from graspkit.hand import HandModel
from graspkit.hand.params import HAND_POSE, TRANSL

VALIDATOR = ROOT / "js" / "validate_gltf.js"


@pytest.fixture(scope="module")
def mug_grasps(tmp_path_factory):
    mesh = load_closed_mesh(SAMPLES / "mug.obj").mesh
    g = sample_grasps(mesh, SampleConfig(n=3, seed=0)).grasps
    path = tmp_path_factory.mktemp("grasps") / "mug.grasps.json"
    g.save(path)
    return mesh, g, path


def _depth_mm(hand, frames, mesh) -> np.ndarray:
    with torch.no_grad():
        hv = hand.pose_grasps(torch.as_tensor(frames)).vertices.numpy()
    sd = Solid(np.asarray(mesh.vertices), np.asarray(mesh.faces)).signed_distance(hv.reshape(-1, 3)).reshape(hv.shape[:2])
    return np.maximum(-sd.min(1), 0) * 1000


@pytest.mark.parametrize("side", ["right", "left"])
def test_reach_and_close_starts_open_and_back_and_ends_on_the_grasp(mug_grasps, side):
    mesh, g, _ = mug_grasps
    hand = HandModel(side=side, dtype=torch.float64)
    params = g.params if side == "right" else sample_grasps(mesh, SampleConfig(n=2, seed=0, side="left")).grasps.params
    for p in params[:2]:
        m = reach_and_close(hand, p, mesh, MotionConfig(frames=16))
        assert m.frames.shape == (16, 61) and np.array_equal(m.frames[-1], p)
        assert m.times[-1] == pytest.approx(15 / 24)
        # the first frame is 10 cm back along the way the palm faces, and its fingers opened to 15 % of the bend
        assert np.linalg.norm(m.frames[0, TRANSL] - p[TRANSL]) == pytest.approx(0.10, abs=1e-9)
        assert np.allclose(m.frames[0, HAND_POSE], 0.15 * p[HAND_POSE])
        d = _depth_mm(hand, m.frames, mesh)  # exact distances, independent of the motion's own check
        assert d.max() <= d[-1] + 0.1 + 1e-9, d
        progress = ((m.frames[:, TRANSL] - p[TRANSL]) @ m.approach)  # negative: still back along the approach
        assert (np.diff(progress) >= -1e-12).all()  # it only ever moves in


def test_motion_config_refuses_nonsense():
    from graspkit.errors import InputError

    for kw in ({"frames": 1}, {"fps": 0}, {"open_fraction": 2}, {"reach_share": 1.0}):
        with pytest.raises(InputError):
            MotionConfig(**kw)


def test_export_animate_writes_one_animated_glb_per_grasp_and_time_sampled_usd(mug_grasps, tmp_path):
    mesh, g, path = mug_grasps
    out = tmp_path / "out"
    r = run_cli(["export", SAMPLES / "mug.obj", "--grasps", path, "--animate", "--frames", "10", "-o", out, "-q"])
    assert r.exit_code == 0, r.output
    names = sorted(p.name for p in out.iterdir() if not p.name.endswith(".json"))
    assert names == ["mug.anim.usda", "mug.grasp_000.anim.glb", "mug.grasp_001.anim.glb", "mug.grasp_002.anim.glb"]
    hand = HandModel(dtype=torch.float64)
    with torch.no_grad():
        want = hand.pose_grasps(torch.as_tensor(g.params)).vertices.numpy()
    for i in range(3):
        doc, blob = read_glb(out / f"mug.grasp_{i:03d}.anim.glb")
        assert len(doc["scenes"]) == 1 and len(doc["skins"]) == 1 and len(doc["animations"]) == 1
        anim = doc["animations"][0]
        assert anim["name"] == f"grasp_{i:03d}"
        times = accessor(doc, blob, anim["samplers"][0]["input"])[:, 0]
        assert len(times) == 10 and times[0] == 0 and times[-1] == pytest.approx(9 / 24)
        paths = {c["target"]["path"] for c in anim["channels"]}
        assert paths == {"rotation", "translation"}
        # the root's last translation key is where the grasp's wrist is (the node's own value, the static pose)
        root = next(c for c in anim["channels"] if c["target"]["path"] == "translation")
        last = accessor(doc, blob, anim["samplers"][root["sampler"]]["output"])[-1]
        assert np.allclose(last, doc["nodes"][root["target"]["node"]]["translation"], atol=1e-6)
        if shutil.which("node") and VALIDATOR.is_file() and (ROOT / "js" / "node_modules" / "gltf-validator").is_dir():
            rep = json.loads(subprocess.run(["node", str(VALIDATOR), str(out / f"mug.grasp_{i:03d}.anim.glb")], capture_output=True, text=True,
                                            timeout=60).stdout)
            assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"]
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(out / "mug.anim.usda"))
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == 9 and stage.GetTimeCodesPerSecond() == 24
    vset = stage.GetPrimAtPath("/World/Grasps").GetVariantSets().GetVariantSet("grasp")
    assert vset.GetVariantNames() == ["grasp_000", "grasp_001", "grasp_002"]
    for i, name in enumerate(vset.GetVariantNames()):
        vset.SetVariantSelection(name)
        cache = UsdSkel.Cache()  # a fresh one: the selection changed the skeleton
        anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Grasps/Hand/Pose"))
        assert anim.GetRotationsAttr().GetNumTimeSamples() == 10 and anim.GetTranslationsAttr().GetNumTimeSamples() == 10
        root = UsdSkel.Root(stage.GetPrimAtPath("/World/Grasps/Hand"))
        cache.Populate(root, Usd.TraverseInstanceProxies())
        skinning = cache.GetSkinningQuery(stage.GetPrimAtPath("/World/Grasps/Hand/Mesh"))
        skel = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Grasps/Hand/Skeleton")))
        from pxr import UsdGeom, Vt

        points = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Grasps/Hand/Mesh")).GetPointsAttr().Get()
        for frame, expect_last in ((9.0, True), (0.0, False)):
            xf = skel.ComputeSkinningTransforms(frame)
            pts = Vt.Vec3fArray(points)
            assert skinning.ComputeSkinnedPoints(xf, pts, frame)
            got = np.asarray(pts, dtype=np.float64)
            err = np.abs(got - want[i]).max()
            assert (err < 1e-4) if expect_last else (err > 0.05), (name, frame, err)  # the last frame is the grasp; the first 10 cm back


def test_export_names_rigged_plain_and_animated_outputs_apart(mug_grasps, tmp_path):
    _, _, path = mug_grasps
    out = tmp_path / "o"
    for extra in ([], ["--rig"], ["--animate", "--frames", "4"]):
        r = run_cli(["export", SAMPLES / "mug.obj", "--grasps", path, *extra, "-o", out, "-q"])
        assert r.exit_code == 0, r.output
    names = sorted(p.name for p in out.iterdir() if not p.name.endswith(".json"))
    assert names == ["mug.anim.usda", "mug.glb", "mug.grasp_000.anim.glb", "mug.grasp_000.rig.glb", "mug.grasp_001.anim.glb", "mug.grasp_001.rig.glb",
                     "mug.grasp_002.anim.glb", "mug.grasp_002.rig.glb", "mug.rig.usda", "mug.usda"]
    from pxr import Usd

    for name in ("mug.usda", "mug.rig.usda", "mug.anim.usda"):  # the same variant names, plain and rigged
        stage = Usd.Stage.Open(str(out / name))
        assert stage.GetPrimAtPath("/World/Grasps").GetVariantSets().GetVariantSet("grasp").GetVariantNames() == ["grasp_000", "grasp_001", "grasp_002"]
    r = run_cli(["export", SAMPLES / "mug.obj", "--animate", "-o", tmp_path / "bad"])
    assert r.exit_code == 2 and "--grasps" in r.output


BLENDER_SCRIPT = r"""
import json, sys
import numpy
if not hasattr(numpy, "bool"):  # Debian's Blender 3.4 glTF add-on still uses numpy.bool
    numpy.bool = bool
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[sys.argv.index("--") + 1])
arm = [o for o in bpy.data.objects if o.type == "ARMATURE"]
mesh = [o for o in bpy.data.objects if o.type == "MESH" and o.find_armature() is not None]
actions = [{"name": a.name, "keys": max((len(fc.keyframe_points) for fc in a.fcurves), default=0),
            "range": list(a.frame_range)} for a in bpy.data.actions]
scene = bpy.context.scene
act = bpy.data.actions[0]
last = int(round(act.frame_range[1]))
scene.frame_set(last)
dg = bpy.context.evaluated_depsgraph_get()
ev = mesh[0].evaluated_get(dg)
m = ev.to_mesh()
verts = [list(ev.matrix_world @ v.co) for v in m.vertices]
json.dump({"armatures": len(arm), "hand_meshes": len(mesh), "actions": actions, "last": last, "vertices": verts}, open(sys.argv[-1], "w"))
"""


@pytest.mark.blender
def test_blender_imports_each_animated_glb_as_one_hand_with_one_action(mug_grasps, tmp_path):
    """Blender (Debian's package) imports an animated GLB as one armature and one hand with one action of the grasp's
    frames; at the action's last frame the evaluated mesh is the grasp's hand within 0.1 mm."""
    blender = shutil.which("blender")
    assert blender, "install Blender (apt-get install blender) to run the blender tests"
    _, g, path = mug_grasps
    out = tmp_path / "o"
    assert run_cli(["export", SAMPLES / "mug.obj", "--grasps", path, "--animate", "--frames", "12", "-f", "glb", "-o", out, "-q"]).exit_code == 0
    (tmp_path / "check.py").write_text(BLENDER_SCRIPT)
    with torch.no_grad():
        want = HandModel(dtype=torch.float64).pose_grasps(torch.as_tensor(g.params)).vertices.numpy()
    from scipy.spatial import cKDTree

    for i in range(2):
        res = tmp_path / f"b{i}.json"
        proc = subprocess.run([blender, "-b", "--factory-startup", "--python", str(tmp_path / "check.py"), "--",
                               str(out / f"mug.grasp_{i:03d}.anim.glb"), str(res)], capture_output=True, text=True, timeout=300)
        assert res.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
        rec = json.loads(res.read_text())
        assert rec["armatures"] == 1 and rec["hand_meshes"] == 1
        assert len(rec["actions"]) == 1 and rec["actions"][0]["keys"] >= 2, rec["actions"]
        got = np.asarray(rec["vertices"])
        d1, _ = cKDTree(got).query(want[i])
        d2, _ = cKDTree(want[i]).query(got)
        print(f"blender grasp {i}: action {rec['actions'][0]}, last frame within {max(d1.max(), d2.max()) * 1000:.4f} mm of the grasp")
        assert max(d1.max(), d2.max()) < 1e-4, (d1.max(), d2.max())


def test_export_soft_deforms_the_object_along_the_frames(tmp_path):
    """--soft: the toy pressed by the sample hand deforms over the frames (glTF morph targets and a weights
    animation, USD time-sampled points); at rest before the hand reaches it, the learned dent of the grasp at the end."""
    from graspkit.deform.api import DeformConfig, deform_object
    from graspkit.geometry.meshio import load_mesh
    from graspkit.hand.params import GraspSet

    out = tmp_path / "o"
    r = run_cli(["export", SAMPLES / "toy.obj", "--grasps", SAMPLES / "hand_press.json", "--animate", "--soft", "--frames", "8", "-o", out, "-q"])
    assert r.exit_code == 0, r.output
    toy = load_mesh(SAMPLES / "toy.obj").require_mesh()
    rest = np.asarray(toy.vertices)
    hand = HandModel(dtype=torch.float64)
    g = GraspSet.load(SAMPLES / "hand_press.json")
    with torch.no_grad():
        hv = hand.pose_grasps(torch.as_tensor(g.params[:1])).vertices.numpy()[0]
    dent = deform_object(rest, np.asarray(toy.faces), hv, hand.faces.numpy(), DeformConfig()).vertices
    doc, blob = read_glb(out / "toy.grasp_000.anim.glb")
    mesh = next(m for m in doc["meshes"] if m["name"] == "toy")
    targets = mesh["primitives"][0]["targets"]
    assert len(targets) == 8 and mesh["weights"] == [0.0] * 7 + [1.0]
    first, last = (accessor(doc, blob, targets[k]["POSITION"]) for k in (0, 7))
    assert np.abs(first).max() == 0  # the hand has not reached the toy
    assert np.abs(rest + last - dent).max() < 1e-5  # the last frame is the grasp's own dent
    anim = doc["animations"][0]
    assert "weights" in {c["target"]["path"] for c in anim["channels"]}
    if shutil.which("node") and VALIDATOR.is_file() and (ROOT / "js" / "node_modules" / "gltf-validator").is_dir():
        rep = json.loads(subprocess.run(["node", str(VALIDATOR), str(out / "toy.grasp_000.anim.glb")], capture_output=True, text=True, timeout=60).stdout)
        assert rep["errors"] == 0 and rep["warnings"] == 0, rep["messages"]
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out / "toy.anim.usda"))
    assert not stage.GetPrimAtPath("/World/toy")  # the soft object lives in each grasp's variant
    pts = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Grasps/toy")).GetPointsAttr()
    assert pts.GetNumTimeSamples() == 8
    assert np.abs(np.asarray(pts.Get(7.0)) - dent).max() < 1e-5 and np.abs(np.asarray(pts.Get(0.0)) - rest).max() < 1e-6
    r = run_cli(["export", SAMPLES / "toy.obj", "--grasps", SAMPLES / "hand_press.json", "--soft", "-o", tmp_path / "bad"])
    assert r.exit_code == 2 and "--animate" in r.output
